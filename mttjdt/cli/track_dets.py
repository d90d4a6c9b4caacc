"""``mttjdt track-dets``: run the tracker on detections from any detector (files in, VisDrone results out).

Detections: one text file per sequence, lines ``frame,-1,x,y,w,h,score[,category[,px,py,pw,ph]]`` (7, 8 or 12
columns; ``px,py,pw,ph`` = the paired box in the previous frame, ``x,y,w,h``). ``--dets`` is such a file or a folder
of them (``*.txt``); ``--out`` is then a result file or a folder (one ``<sequence>.txt`` each). The tracker runs
every frame from 1 to the last frame (``--num-frames`` or the last frame with a detection): frames without
detections still advance it. Results: ``frame,id,x,y,w,h,score,category,-1,-1`` (category from
``--default-category`` when the detections have none).
"""

from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "track-dets", help="track detections from any detector (VisDrone-style files) into VisDrone results",
        description=__doc__.split("\n\n", 1)[1] if __doc__ else None)
    p.add_argument("--dets", required=True, help="detection file, or folder of per-sequence .txt files")
    p.add_argument("--out", required=True, help="result file (or folder, when --dets is a folder)")
    p.add_argument("--preset", default="mttjdt", choices=("mttjdt", "bytetrack"), help="tracker preset (mttjdt)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a tracker setting, e.g. --set chain_mode=mean (repeatable)")
    p.add_argument("--frame-rate", type=float, default=30.0, help="frames per second (scales the lost buffer)")
    p.add_argument("--num-frames", type=int, default=None,
                   help="frames in the sequence (default: the last frame with a detection)")
    p.add_argument("--gmc", default=None,
                   help="camera motion: a GMC file (lines 'index a11 a12 tx a21 a22 ty', index 0-based) or a "
                        "folder of GMC-<sequence>.txt files; applied to the Kalman states")
    p.add_argument("--default-category", type=int, default=1,
                   help="category written for detections without one (VisDrone id 1..10; default 1)")
    p.add_argument("--events", action="store_true", help="also write <result>.events.csv (tracker events)")
    p.set_defaults(run=run)


def _read_dets(path: Path):
    """Validated detections of one file: ``(frames (M,), boxes_xyxy (M, 4), scores (M,), classes (M,),
    prev_xyxy (M, 4) NaN where absent, has_category, has_pairs)``."""
    import numpy as np

    from mttjdt.data.visdrone import parse_rows, read_text_lines
    from mttjdt.errors import InputError
    from mttjdt.geometry import xywh_to_xyxy

    lines = read_text_lines(path)
    counts, line_no = [], []
    for k, raw in enumerate(lines, start=1):
        text = raw.strip()
        if not text:
            continue
        n = len(text.rstrip(",").split(","))
        if n not in (7, 8, 12):
            raise InputError(
                f"expected 7, 8 or 12 comma-separated columns (frame,-1,x,y,w,h,score[,category[,px,py,pw,ph]]), "
                f"got {n}: {text!r}", path, k)
        counts.append(n)
        line_no.append(k)
    rows = parse_rows(lines, path, min_columns=7, max_columns=12)  # (M, 12)
    counts = np.asarray(counts, dtype=np.int64)
    paired = counts == 12
    if np.any(paired):
        bad = np.flatnonzero(paired & ((rows[:, 10] <= 0) | (rows[:, 11] <= 0)))
        if len(bad):
            i = int(bad[0])
            raise InputError(f"expected paired-box width and height > 0, got pw={rows[i, 10]:g} ph={rows[i, 11]:g}",
                             path, line_no[i])
    frames = rows[:, 0].astype(np.int64)
    boxes = xywh_to_xyxy(rows[:, 2:6])
    prev = np.full((len(rows), 4), np.nan)
    if np.any(paired):
        prev[paired] = xywh_to_xyxy(rows[paired, 8:12])
    has_cat = bool(np.any(counts >= 8))
    classes = np.where(counts >= 8, rows[:, 7], -1).astype(np.int64)  # -1: no category column
    return frames, boxes, rows[:, 6].copy(), classes, prev, has_cat, bool(np.any(paired)), line_no


def _read_gmc(path: Path, num_frames: int):
    """Per-frame 2x3 affines ``(num_frames, 2, 3)`` (identity where the file has no line)."""
    import math

    import numpy as np

    from mttjdt.data.visdrone import read_text_lines
    from mttjdt.errors import InputError

    out = np.tile(np.array([[1.0, 0, 0], [0, 1.0, 0]]), (num_frames, 1, 1))  # (F, 2, 3)
    for k, raw in enumerate(read_text_lines(path), start=1):
        parts = raw.split()
        if not parts:
            continue
        if len(parts) != 7:
            raise InputError(f"expected 7 values 'index a11 a12 tx a21 a22 ty', got {len(parts)}", path, k)
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise InputError(f"expected numbers, got {raw.strip()!r}", path, k) from None
        if not all(math.isfinite(v) for v in vals) or vals[0] < 0 or vals[0] != int(vals[0]):
            raise InputError(f"expected a frame index >= 0 and finite values, got {raw.strip()!r}", path, k)
        idx = int(vals[0])
        if idx < num_frames:
            out[idx] = np.asarray(vals[1:]).reshape(2, 3)  # (2, 3)
    return out


def track_file(dets_path: Path, out_path: Path, cfg, frame_rate: float, num_frames: int | None,
               gmc_path: Path | None, events: bool, default_category: int = 1) -> tuple[int, int, int]:
    """Track one sequence file; returns (frames, detections, tracks)."""
    import numpy as np

    from mttjdt.data.visdrone import write_results
    from mttjdt.errors import InputError
    from mttjdt.fileio import atomic_write
    from mttjdt.tracking import ChainingXTracker, events_to_frame

    frames, boxes, scores, classes, prev, has_cat, has_pairs, line_no = _read_dets(dets_path)
    last = int(frames.max()) if len(frames) else 0
    if num_frames is not None:
        if num_frames < 1:
            raise InputError(f"--num-frames: expected >= 1, got {num_frames}")
        over = np.flatnonzero(frames > num_frames)
        if len(over):
            raise InputError(f"frame {frames[over[0]]} is beyond --num-frames {num_frames}", dets_path,
                             line_no[int(over[0])])
        last = num_frames
    affines = _read_gmc(gmc_path, last + 1) if gmc_path is not None else None
    order = np.argsort(frames, kind="stable")
    frames, boxes, scores, classes, prev = frames[order], boxes[order], scores[order], classes[order], prev[order]
    bounds = np.searchsorted(frames, np.arange(1, last + 2))  # rows of frame t: bounds[t-1]:bounds[t]
    tracker = ChainingXTracker(cfg, frame_rate=frame_rate, record_events=events)
    res_f, res_id, res_box, res_s, res_c, all_events = [], [], [], [], [], []
    for t in range(1, last + 1):
        sl = slice(bounds[t - 1], bounds[t])
        out = tracker.update(boxes[sl], scores[sl], classes[sl], prev[sl] if has_pairs else None,
                             camera_affine=None if affines is None else affines[t - 1])
        res_f.append(np.full(len(out), t, np.int64))
        res_id.append(out.ids)
        res_box.append(out.boxes_xyxy)
        res_s.append(out.scores)
        res_c.append(np.where(out.classes >= 0, out.classes, default_category))
        all_events.extend(out.events)
    cat = (lambda xs, shape: np.concatenate(xs) if xs else np.zeros(shape))
    write_results(out_path, cat(res_f, 0), cat(res_id, 0), cat(res_box, (0, 4)), cat(res_s, 0), cat(res_c, 0))
    if events:
        with atomic_write(out_path.with_name(out_path.stem + ".events.csv")) as fh:
            events_to_frame(all_events).to_csv(fh, index=False)
    return last, len(frames), len(np.unique(np.concatenate(res_id))) if res_id else 0


def run(args) -> int:
    from mttjdt.config import apply_overrides
    from mttjdt.errors import InputError
    from mttjdt.tracking import preset

    cfg = apply_overrides(preset(args.preset), args.set)
    if not 1 <= args.default_category <= 10:
        raise InputError(f"--default-category: expected a VisDrone category 1..10, got {args.default_category}")
    if not args.frame_rate > 0:
        raise InputError(f"--frame-rate: expected > 0, got {args.frame_rate}")
    dets = Path(args.dets)
    out = Path(args.out)
    gmc = Path(args.gmc) if args.gmc else None
    if gmc is not None and not gmc.exists():
        raise InputError("camera-motion file or folder not found", gmc)
    if dets.is_dir():
        files = sorted(p for p in dets.iterdir() if p.is_file() and p.suffix == ".txt")
        if not files:
            raise InputError("no detection files (*.txt) in this folder", dets)
        if out.exists() and not out.is_dir():
            raise InputError("--dets is a folder, so --out must be a folder", out)
        jobs = [(f, out / f.name) for f in files]
    elif dets.is_file():
        jobs = [(dets, out / dets.name if out.is_dir() else out)]
    else:
        raise InputError("detection file or folder not found", dets)
    for src, dst in jobs:
        g = gmc
        if gmc is not None and gmc.is_dir():
            g = gmc / f"GMC-{src.stem}.txt"
            if not g.is_file():
                raise InputError(f"no camera-motion file GMC-{src.stem}.txt for sequence {src.stem}", gmc)
        n_frames, n_dets, n_tracks = track_file(src, dst, cfg, args.frame_rate, args.num_frames, g, args.events,
                                                args.default_category)
        print(f"{src.stem}: {n_frames} frames, {n_dets} detections, {n_tracks} tracks -> {dst}")
    return 0

"""``mttjdt track-dets``: run the tracker on detections from any detector (files in, result files out).

Detections (``--dets``): a file, a folder of per-sequence ``<sequence>.txt`` files, a MOTChallenge sequence folder
(``<seq>/det/det.txt`` with ``<seq>/seqinfo.ini``) or a folder of them. Formats (``--format``, default ``auto``:
told by content): ``mttjdt`` ``frame,-1,x,y,w,h,score[,category[,px,py,pw,ph]]`` (7, 8 or 12 columns; ``px,py,pw,ph``
= the paired box in the previous frame), ``mot`` (MOTChallenge ``det.txt``: ``frame,-1,x,y,w,h,score,-1,-1,-1``)
and ``visdrone`` (a VisDrone result file: ``frame,id,x,y,w,h,score,category,-1,-1``). A 10-column file that could be
either of the last two asks for ``--format``. ``seqinfo.ini`` gives the frame rate and the number of frames.

The tracker runs every frame from 1 to the last frame (``--num-frames``, ``seqLength``, or the last frame with a
detection): frames without detections still advance it. Results (``--out``, a file, or a folder with one
``<sequence>.txt`` each): VisDrone ``frame,id,x,y,w,h,score,category,-1,-1`` (category from
``--default-category`` when the detections have none), or MOTChallenge ``frame,id,x,y,w,h,score,-1,-1,-1``
(``--out-format``; default: MOTChallenge for ``mot`` input, VisDrone otherwise). A bad line stops with
``error: FILE:LINE: ...``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "track-dets", help="track detections from any detector (MOTChallenge det.txt, VisDrone or mttjdt files)",
        description=__doc__.split("\n\n", 1)[1] if __doc__ else None)
    p.add_argument("--dets", required=True,
                   help="detection file, folder of per-sequence .txt files, MOTChallenge sequence folder "
                        "(det/det.txt, seqinfo.ini) or folder of them")
    p.add_argument("--out", required=True, help="result file (or folder, for several sequences)")
    p.add_argument("--format", default="auto", choices=("auto", "mot", "visdrone", "mttjdt"),
                   help="detection format (auto: by content)")
    p.add_argument("--out-format", default="auto", choices=("auto", "visdrone", "mot"),
                   help="result format (auto: mot for MOTChallenge input, visdrone otherwise)")
    p.add_argument("--preset", default="mttjdt", choices=("mttjdt", "bytetrack"), help="tracker preset (mttjdt)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a tracker setting, e.g. --set chain_mode=mean (repeatable)")
    p.add_argument("--frame-rate", type=float, default=None,
                   help="frames per second, scales the lost buffer (default: seqinfo.ini's frameRate, else 30)")
    p.add_argument("--num-frames", type=int, default=None,
                   help="frames in the sequence (default: seqinfo.ini's seqLength, else the last frame with a "
                        "detection)")
    p.add_argument("--gmc", default=None,
                   help="camera motion: a GMC file (lines 'index a11 a12 tx a21 a22 ty', index 0-based) or a "
                        "folder of GMC-<sequence>.txt files; applied to the Kalman states")
    p.add_argument("--default-category", type=int, default=1,
                   help="category written for detections without one (VisDrone id 1..10; default 1)")
    p.add_argument("--events", action="store_true", help="also write <result>.events.csv (tracker events)")
    p.set_defaults(run=run)


@dataclass(frozen=True)
class SequenceJob:
    """One sequence to track: where its detections are, where its results go, what its seqinfo.ini says."""

    name: str
    dets: Path
    out: Path
    seqinfo: Path | None = None  # MOTChallenge seqinfo.ini, when there is one


def _read_gmc(path: Path, num_frames: int):
    """Per-frame 2x3 affines ``(num_frames, 2, 3)`` (identity where the file has no line)."""
    import math

    import numpy as np

    from mttjdt.data.textrows import read_text_lines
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
               gmc_path: Path | None, events: bool, default_category: int = 1, fmt: str = "auto",
               out_format: str = "auto", limit_name: str = "--num-frames") -> tuple[int, int, int, str]:
    """Track one sequence file; returns (frames, detections, tracks, detection format).

    ``num_frames``: frames to track (None: up to the last detection); a detection beyond it is an error that
    names its line and ``limit_name`` (the option or file the limit came from).
    """
    import numpy as np

    from mttjdt.data.detections import read_detections
    from mttjdt.errors import InputError
    from mttjdt.tracking import ChainingXTracker

    d = read_detections(dets_path, fmt)
    frames = d.frames
    last = int(frames.max()) if len(frames) else 0
    if num_frames is not None:
        if num_frames < 1:
            raise InputError(f"{limit_name}: expected >= 1, got {num_frames}")
        over = np.flatnonzero(frames > num_frames)
        if len(over):
            raise InputError(f"frame {frames[over[0]]} is beyond {limit_name} {num_frames}", dets_path,
                             d.line_of(int(over[0])))
        last = num_frames
    affines = _read_gmc(gmc_path, last + 1) if gmc_path is not None else None
    order = np.argsort(frames, kind="stable")
    frames = frames[order]
    boxes, scores, classes = d.boxes_xyxy[order], d.scores[order], d.classes[order]
    prev = d.prev_boxes_xyxy[order] if d.has_pairs else None
    bounds = np.searchsorted(frames, np.arange(1, last + 2))  # rows of frame t: bounds[t-1]:bounds[t]
    tracker = ChainingXTracker(cfg, frame_rate=frame_rate, record_events=events)
    res_f, res_id, res_box, res_s, res_c, all_events = [], [], [], [], [], []
    for t in range(1, last + 1):
        lo, hi = bounds[t - 1], bounds[t]
        out = tracker.update(boxes[lo:hi], scores[lo:hi], classes[lo:hi], None if prev is None else prev[lo:hi],
                             camera_affine=None if affines is None else affines[t - 1])
        res_f.append(np.full(len(out), t, np.int64))
        res_id.append(out.ids)
        res_box.append(out.boxes_xyxy)
        res_s.append(out.scores)
        res_c.append(out.classes)
        all_events.extend(out.events)
    cat = (lambda xs, shape: np.concatenate(xs) if xs else np.zeros(shape))
    ids = cat(res_id, 0).astype(np.int64)
    if out_format == "auto":
        out_format = "mot" if d.format == "mot" else "visdrone"
    if out_format == "mot":
        from mttjdt.data.mot import write_mot_results

        write_mot_results(out_path, cat(res_f, 0), ids, cat(res_box, (0, 4)), cat(res_s, 0))
    else:
        from mttjdt.data.visdrone import write_results

        c = cat(res_c, 0).astype(np.int64)
        write_results(out_path, cat(res_f, 0), ids, cat(res_box, (0, 4)), cat(res_s, 0),
                      np.where(c >= 0, c, default_category))
    if events:
        from mttjdt.fileio import atomic_write
        from mttjdt.tracking import events_to_frame

        with atomic_write(out_path.with_name(out_path.stem + ".events.csv")) as fh:
            events_to_frame(all_events).to_csv(fh, index=False)
    return last, len(frames), len(np.unique(ids)), d.format


def _is_mot_sequence(folder: Path) -> bool:
    return (folder / "det" / "det.txt").is_file()


def find_jobs(dets: Path, out: Path) -> list[SequenceJob]:
    """The sequences of ``--dets`` and where each one's results go (see the module doc for the layouts)."""
    from mttjdt.errors import InputError

    def seqinfo_of(folder: Path) -> Path | None:
        p = folder / "seqinfo.ini"
        return p if p.is_file() else None

    if dets.is_file():
        name, info = dets.stem, None
        if dets.name == "det.txt" and dets.parent.name == "det":  # <seq>/det/det.txt
            name, info = dets.parent.parent.name, seqinfo_of(dets.parent.parent)
        return [SequenceJob(name, dets, out / f"{name}.txt" if out.is_dir() else out, info)]
    if not dets.is_dir():
        raise InputError("detection file or folder not found", dets)
    if _is_mot_sequence(dets):
        return [SequenceJob(dets.name, dets / "det" / "det.txt", out / f"{dets.name}.txt" if out.is_dir() else out,
                            seqinfo_of(dets))]
    if out.exists() and not out.is_dir():
        raise InputError("--dets is a folder of sequences, so --out must be a folder", out)
    seqs = sorted(p for p in dets.iterdir() if p.is_dir() and _is_mot_sequence(p))
    if seqs:
        return [SequenceJob(p.name, p / "det" / "det.txt", out / f"{p.name}.txt", seqinfo_of(p)) for p in seqs]
    files = sorted(p for p in dets.iterdir() if p.is_file() and p.suffix == ".txt")
    if not files:
        raise InputError("no detection files (*.txt) or MOTChallenge sequences (<seq>/det/det.txt) in this folder",
                         dets)
    return [SequenceJob(f.stem, f, out / f.name) for f in files]


def run(args) -> int:
    from mttjdt.config import apply_overrides
    from mttjdt.errors import InputError
    from mttjdt.tracking import preset

    cfg = apply_overrides(preset(args.preset), args.set)
    if not 1 <= args.default_category <= 10:
        raise InputError(f"--default-category: expected a VisDrone category 1..10, got {args.default_category}")
    if args.frame_rate is not None and not args.frame_rate > 0:
        raise InputError(f"--frame-rate: expected > 0, got {args.frame_rate}")
    gmc = Path(args.gmc) if args.gmc else None
    if gmc is not None and not gmc.exists():
        raise InputError("camera-motion file or folder not found", gmc)
    jobs = find_jobs(Path(args.dets), Path(args.out))
    from mttjdt.fileio import check_writable

    for job in jobs:  # every output writable before any sequence is tracked
        check_writable(job.out, "file", what="--out")
    for job in jobs:
        g = gmc
        if gmc is not None and gmc.is_dir():
            g = gmc / f"GMC-{job.name}.txt"
            if not g.is_file():
                raise InputError(f"no camera-motion file GMC-{job.name}.txt for sequence {job.name}", gmc)
        frame_rate, num_frames, limit, where = args.frame_rate, args.num_frames, "--num-frames", ""
        if job.seqinfo is not None:
            from mttjdt.data.mot import read_seqinfo

            info = read_seqinfo(job.seqinfo)
            frame_rate = info.frame_rate if frame_rate is None else frame_rate
            if num_frames is None:
                num_frames, limit = info.seq_length, f"seqLength of {job.seqinfo}"
            where = f", {info.im_width}x{info.im_height} at {frame_rate:g} fps"
        n_frames, n_dets, n_tracks, fmt = track_file(
            job.dets, job.out, cfg, 30.0 if frame_rate is None else frame_rate, num_frames, g, args.events,
            args.default_category, args.format, args.out_format, limit)
        print(f"{job.name}: {n_frames} frames, {n_dets} detections, {n_tracks} tracks -> {job.out} "
              f"({fmt} detections{where})")
    return 0

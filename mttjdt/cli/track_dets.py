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
(``--out-format``; default: MOTChallenge for ``mot`` input, VisDrone otherwise), each with ``<result>.meta.json``
beside it (the detections, frame rate, preset and where the camera motion came from). A bad line stops with
``error: FILE:LINE: ...``, before any result is written.

Camera motion (``--camera-motion``, default ``auto``): a ``GMC-<sequence>.txt`` found beside the detections or in
the split's ``camera_motion/`` folder, else the detections' paired boxes, else the frames (``--frames DIR``: sparse
optical flow), else estimated from the boxes themselves (ChainingX's ``detection_motion``); the source is printed
for every sequence. ``none`` turns every compensation off.
"""

from __future__ import annotations

import argparse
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
                   help="override a tracker setting, as in mttjdt track: --set tracker.chain_mode=mean (or "
                        "chain_mode=mean; repeatable)")
    p.add_argument("--frame-rate", type=float, default=None,
                   help="frames per second, scales the lost buffer (default: seqinfo.ini's frameRate, else 30)")
    p.add_argument("--num-frames", type=int, default=None,
                   help="frames in the sequence (default: seqinfo.ini's seqLength, else the last frame with a "
                        "detection)")
    p.add_argument("--camera-motion", default="auto", metavar="auto|none|detections|frames|FILE",
                   help="where the camera's motion comes from (default auto: a GMC-<sequence>.txt found beside the "
                        "detections (or in camera_motion/ of the split), else the paired boxes, else --frames, else "
                        "estimated from the boxes); none: no compensation; detections: from the boxes alone; frames: "
                        "sparse optical flow on --frames; FILE: a GMC file ('index a11 a12 tx a21 a22 ty', 0-based "
                        "index) or a folder of GMC-<sequence>.txt files")
    p.add_argument("--gmc", default=None, help=argparse.SUPPRESS)  # the old name of --camera-motion FILE
    p.add_argument("--frames", default=None, metavar="DIR",
                   help="the sequences' images (DIR/<sequence>/, DIR/sequences/<sequence>/, or DIR itself for one "
                        "sequence): camera motion by sparse optical flow when there is no file or paired boxes")
    p.add_argument("--default-category", type=int, default=1,
                   help="category written for detections without one (VisDrone id 1..10; default 1)")
    p.add_argument("--events", action="store_true", help="also write <result>.events.csv (tracker events)")
    p.add_argument("--online-classes", action="store_true",
                   help="write each row's class as the tracker's vote had it at that frame (default: every row of a "
                        "track gets the class its whole life voted for)")
    p.set_defaults(run=run)


@dataclass(frozen=True)
class SequenceJob:
    """One sequence to track: where its detections are, where its results go, what its seqinfo.ini says."""

    name: str
    dets: Path
    out: Path
    seqinfo: Path | None = None  # MOTChallenge seqinfo.ini, when there is one


@dataclass(frozen=True)
class PreparedSequence:
    """A sequence read and checked before anything is tracked or written: its detections, the last frame tracked
    and its camera-motion plan."""

    detections: object  # mttjdt.data.detections.Detections
    last: int
    plan: object  # mttjdt.tracking.camera_sources.CameraMotionPlan


def prepare_sequence(dets_path: Path, num_frames: int | None, camera_motion: str = "auto", fmt: str = "auto",
                     limit_name: str = "--num-frames", name: str | None = None,
                     frames_dir: Path | None = None) -> PreparedSequence:
    """Read one sequence's detections and plan its camera motion (every input error raised here, before any output).

    ``num_frames``: frames to track (None: up to the last detection); a detection beyond it is an error that
    names its line and ``limit_name`` (the option or file the limit came from). ``camera_motion``: the value of
    ``--camera-motion`` (:func:`mttjdt.tracking.camera_sources.plan_camera_motion`)."""
    import numpy as np

    from mttjdt.data.detections import read_detections
    from mttjdt.errors import InputError
    from mttjdt.tracking.camera_sources import plan_camera_motion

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
    plan = plan_camera_motion(camera_motion, name or dets_path.stem, dets_path, last, num_frames is not None,
                              d.has_pairs, frames_dir)
    return PreparedSequence(d, last, plan)


def track_file(dets_path: Path, out_path: Path, cfg, frame_rate: float, num_frames: int | None,
               camera_motion: str, events: bool, default_category: int = 1, fmt: str = "auto",
               out_format: str = "auto", limit_name: str = "--num-frames", name: str | None = None,
               frames_dir: Path | None = None, announce=None,
               prepared: PreparedSequence | None = None, class_by_track: bool = True
               ) -> tuple[int, int, int, str, dict]:
    """Track one sequence file; returns (frames, detections, tracks, detection format, camera-motion metadata).

    The arguments of :func:`prepare_sequence` (or its result, ``prepared``), then the tracker's: ``announce(line)``
    is told once if the frames run out and the boxes take over the camera motion; ``class_by_track``: VisDrone rows
    get the class their track's whole life voted for (:func:`~mttjdt.tracking.relabel.relabel_by_track`).
    """
    import numpy as np

    from mttjdt.tracking import ChainingXTracker

    if prepared is None:
        prepared = prepare_sequence(dets_path, num_frames, camera_motion, fmt, limit_name, name, frames_dir)
    d, last, plan = prepared.detections, prepared.last, prepared.plan
    frames = d.frames
    meta = plan.metadata()
    cfg = plan.tracker_config(cfg)
    affines = plan.affines
    flow = None
    if plan.source == "frames":
        from mttjdt.tracking.frame_motion import SparseFlowMotion

        flow = SparseFlowMotion()
    order = np.argsort(frames, kind="stable")
    frames = frames[order]
    boxes, scores, classes = d.boxes_xyxy[order], d.scores[order], d.classes[order]
    prev = d.prev_boxes_xyxy[order] if d.has_pairs and plan.use_pairs else None
    bounds = np.searchsorted(frames, np.arange(1, last + 2))  # rows of frame t: bounds[t-1]:bounds[t]
    tracker = ChainingXTracker(cfg, frame_rate=frame_rate, record_events=events)
    res_f, res_id, res_box, res_s, res_c, all_events = [], [], [], [], [], []
    no_frame = []  # frames without an image (the boxes' estimate takes over)
    for t in range(1, last + 1):
        lo, hi = bounds[t - 1], bounds[t]
        a = None if affines is None else affines[t - 1]
        if flow is not None:
            img = _read_frame(plan.frames[t - 1]) if t <= len(plan.frames) else None
            if img is None:
                if not no_frame and announce is not None:
                    announce(f"frame {t} has no image: the camera motion is estimated from the boxes from here on "
                             f"where images are missing")
                no_frame.append(t)
                flow.reset()
            else:
                a = flow(img)
        out = tracker.update(boxes[lo:hi], scores[lo:hi], classes[lo:hi], None if prev is None else prev[lo:hi],
                             camera_affine=a)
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
        if class_by_track:
            from mttjdt.tracking.relabel import relabel_by_track

            c = relabel_by_track(ids, c, cat(res_s, 0))
        write_results(out_path, cat(res_f, 0), ids, cat(res_box, (0, 4)), cat(res_s, 0),
                      np.where(c >= 0, c, default_category))
    if events:
        from mttjdt.fileio import atomic_write
        from mttjdt.tracking import events_to_frame

        with atomic_write(out_path.with_name(out_path.stem + ".events.csv")) as fh:
            events_to_frame(all_events).to_csv(fh, index=False)
    if flow is not None:
        meta["frames_without_image"] = len(no_frame)
    return last, len(frames), len(np.unique(ids)), d.format, meta


def _read_frame(path: Path):
    import cv2

    return cv2.imread(str(path), cv2.IMREAD_COLOR)


def _is_mot_sequence(folder: Path) -> bool:
    return (folder / "det" / "det.txt").is_file()


def tracker_overrides(overrides: list[str]) -> list[str]:
    """``--set`` keys as ``mttjdt track`` takes them (``tracker.NAME=V``) or bare (``NAME=V``) -> bare tracker
    overrides; ``post.`` and ``model.`` keys belong to the detector, which track-dets does not run."""
    from mttjdt.errors import InputError

    out = []
    for o in overrides:
        head, dot, rest = o.partition(".")
        if dot and head == "tracker" and rest:
            out.append(rest)
        elif dot and head in ("post", "model") and "=" in rest:
            raise InputError(f"--set {o}: track-dets runs no detector; {head}.<name> settings are for mttjdt track "
                             "(the tracker's are tracker.<name> or <name>)")
        else:
            out.append(o)
    return out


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

    cfg = apply_overrides(preset(args.preset), tracker_overrides(args.set))
    if not 1 <= args.default_category <= 10:
        raise InputError(f"--default-category: expected a VisDrone category 1..10, got {args.default_category}")
    if args.frame_rate is not None and not args.frame_rate > 0:
        raise InputError(f"--frame-rate: expected > 0, got {args.frame_rate}")
    camera_motion = args.gmc if args.gmc else args.camera_motion
    frames_dir = Path(args.frames) if args.frames else None
    if frames_dir is not None and not frames_dir.is_dir():
        raise InputError("--frames: folder not found", frames_dir)
    jobs = find_jobs(Path(args.dets), Path(args.out))
    from mttjdt.fileio import atomic_write_text, check_writable

    for job in jobs:  # every output writable before any sequence is tracked
        check_writable(job.out, "file", what="--out")
    planned = []  # every sequence read and its camera motion planned before any is tracked (errors first)
    for job in jobs:
        frame_rate, num_frames, limit, where = args.frame_rate, args.num_frames, "--num-frames", ""
        if job.seqinfo is not None:
            from mttjdt.data.mot import read_seqinfo

            info = read_seqinfo(job.seqinfo)
            frame_rate = info.frame_rate if frame_rate is None else frame_rate
            if num_frames is None:
                num_frames, limit = info.seq_length, f"seqLength of {job.seqinfo}"
            where = f", {info.im_width}x{info.im_height} at {frame_rate:g} fps"
        prepared = prepare_sequence(job.dets, num_frames, camera_motion, args.format, limit, job.name, frames_dir)
        planned.append((job, frame_rate, num_frames, limit, where, prepared))
    for job, frame_rate, num_frames, limit, where, prepared in planned:
        n_frames, n_dets, n_tracks, fmt, meta = track_file(
            job.dets, job.out, cfg, 30.0 if frame_rate is None else frame_rate, num_frames, camera_motion,
            args.events, args.default_category, args.format, args.out_format, limit, name=job.name,
            frames_dir=frames_dir, announce=lambda line, n=job.name: print(f"{n}: {line}"), prepared=prepared,
            class_by_track=not args.online_classes)
        print(f"{job.name}: {n_frames} frames, {n_dets} detections, {n_tracks} tracks -> {job.out} "
              f"({fmt} detections{where}; camera motion: {meta['source']}, {meta['reason']})")
        import json

        atomic_write_text(job.out.with_name(job.out.stem + ".meta.json"), json.dumps(
            {"sequence": job.name, "detections": str(job.dets), "detection_format": fmt, "frames": n_frames,
             "frame_rate": 30.0 if frame_rate is None else frame_rate, "preset": args.preset,
             "overrides": list(args.set), "camera_motion": meta}, indent=2))
    return 0

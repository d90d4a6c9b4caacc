"""``mttjdt bench tracker``: per-frame update time of the tracker at 50, 100, 400, 1000 detections per frame.

Where the reference ByteTrack (ifzhang/ByteTrack's ``yolox/tracker``, with ``lap`` installed) is importable -- from
``--reference DIR`` (the folder that holds ``yolox/``), ``$MTTJDT_BYTETRACK_REF`` or the Python path -- it runs on
the same detections in the same process, its time is printed beside ours as a ratio, and the outputs are compared
(ids, boxes to 1e-6, scores) in the ``bytetrack`` preset.
"""

from __future__ import annotations

import os
import statistics
import sys
import time


def register(subparsers) -> None:
    p = subparsers.add_parser("tracker", help="tracker update time per frame (and the reference ByteTrack's)")
    p.add_argument("--sizes", default="50,100,400,1000", help="detections per frame, comma-separated")
    p.add_argument("--frames", type=int, default=60, help="frames timed per size (default 60)")
    p.add_argument("--warmup", type=int, default=10, help="frames run before timing (default 10)")
    p.add_argument("--repeat", type=int, default=3, help="timed runs per size; the median is printed (default 3)")
    p.add_argument("--preset", default="bytetrack", choices=("bytetrack", "mttjdt"), help="tracker preset")
    p.add_argument("--reference", default=None, help="folder holding the reference's yolox/ package")
    p.add_argument("--no-reference", action="store_true", help="do not look for the reference")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(run=run)


def _load_reference(path: str | None):
    """(BYTETracker, BaseTrack) of the reference, or None with the reason."""
    path = path or os.environ.get("MTTJDT_BYTETRACK_REF")
    if path:
        sys.path.insert(0, path)
    try:
        from yolox.tracker.basetrack import BaseTrack
        from yolox.tracker.byte_tracker import BYTETracker
    except Exception as exc:  # noqa: BLE001 - any import failure means "not available"
        return None, f"{type(exc).__name__}: {exc}"
    return (BYTETracker, BaseTrack), ""


def _frames(size: int, n: int, seed: int):
    from mttjdt.tracking.synth import synth_sequence

    seq = synth_sequence(num_frames=n, num_objects=max(1, round(size / 0.94)), seed=seed, size_range=(12.0, 40.0),
                         p_occlusion_start=0.002, max_occlusion=10, p_detect=0.97, fp_per_frame=0.02 * size ** 0.5,
                         p_low=0.1, p_camera_jerk=0.0, camera_jitter=0.3)
    return seq.frames


def _run_ours(cfg, frames, warmup):
    import numpy as np

    from mttjdt.tracking import ChainingXTracker

    tr = ChainingXTracker(cfg, frame_rate=30)
    times, outs = [], []
    for k, f in enumerate(frames):
        t0 = time.perf_counter()
        o = tr.update(f.boxes_xyxy, f.scores, f.classes, f.prev_boxes_xyxy)
        dt = time.perf_counter() - t0
        if k >= warmup:
            times.append(dt)
        srt = np.argsort(o.ids)
        outs.append((o.ids[srt], o.boxes_xyxy[srt], o.scores[srt]))
    return sum(times) / max(len(times), 1), outs


def _run_ref(ref, frames, warmup):
    import types

    import numpy as np

    BYTETracker, BaseTrack = ref
    BaseTrack._count = 0
    args = types.SimpleNamespace(track_thresh=0.5, track_buffer=30, match_thresh=0.8, mot20=False)
    tr = BYTETracker(args, frame_rate=30)
    times, outs = [], []
    for k, f in enumerate(frames):
        res = np.concatenate([f.boxes_xyxy, f.scores[:, None]], axis=1)  # (N, 5)
        t0 = time.perf_counter()
        online = tr.update(res, (1080, 1920), (1080, 1920))
        dt = time.perf_counter() - t0
        if k >= warmup:
            times.append(dt)
        ids = np.array([s.track_id for s in online], dtype=np.int64)
        boxes = np.array([s.tlbr for s in online], dtype=np.float64).reshape(-1, 4)  # (K, 4)
        scores = np.array([s.score for s in online], dtype=np.float64)
        srt = np.argsort(ids)
        outs.append((ids[srt], boxes[srt], scores[srt]))
    return sum(times) / max(len(times), 1), outs


def _same(a, b) -> bool:
    import numpy as np

    return all(
        np.array_equal(x[0], y[0]) and np.allclose(x[1], y[1], atol=1e-6, rtol=0) and np.array_equal(x[2], y[2])
        for x, y in zip(a, b)
    ) and len(a) == len(b)


def run(args) -> int:
    from mttjdt.errors import InputError
    from mttjdt.tracking import preset

    try:
        sizes = [int(s) for s in str(args.sizes).split(",") if s.strip()]
    except ValueError:
        raise InputError(f"--sizes: expected comma-separated integers, got {args.sizes!r}") from None
    if not sizes or min(sizes) < 1 or args.frames < 1 or args.repeat < 1 or args.warmup < 0:
        raise InputError("--sizes, --frames and --repeat must be positive, --warmup >= 0")
    cfg = preset(args.preset)
    ref, why = (None, "--no-reference") if args.no_reference else _load_reference(args.reference)
    compare = ref is not None and args.preset == "bytetrack"
    print(f"tracker benchmark: preset {args.preset}, {args.frames} timed frames after {args.warmup} warm-up, "
          f"median of {args.repeat} runs, 1920x1080 scene, boxes 12-40 px, steady camera")
    if ref is None:
        print(f"reference not available ({why})")
    elif args.preset != "bytetrack":
        print("reference found; timing it, but outputs are only compared in the bytetrack preset")
    header = f"{'dets/frame':>10} {'ours ms':>9} {'us/det':>7}"
    if ref is not None:
        header += f" {'ref ms':>9} {'speed-up':>9}" + (f" {'same output':>12}" if compare else "")
    print(header)
    for size in sizes:
        frames = _frames(size, args.frames + args.warmup, args.seed + size)
        mean_dets = sum(len(f.scores) for f in frames) / len(frames)
        ours_t, ref_t, same = [], [], True
        for _ in range(args.repeat):
            t, outs = _run_ours(cfg, frames, args.warmup)
            ours_t.append(t)
            if ref is not None:
                tr_, ref_outs = _run_ref(ref, frames, args.warmup)
                ref_t.append(tr_)
                if compare:
                    same = same and _same(outs, ref_outs)
        ours = statistics.median(ours_t) * 1e3
        line = f"{mean_dets:10.0f} {ours:9.3f} {ours * 1e3 / mean_dets:7.2f}"
        if ref is not None:
            r = statistics.median(ref_t) * 1e3
            line += f" {r:9.3f} {r / ours:8.1f}x"
            if compare:
                line += f" {'yes' if same else 'NO':>12}"
        print(line, flush=True)
    return 0

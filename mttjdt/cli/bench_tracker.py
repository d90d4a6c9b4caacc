"""``mttjdt bench tracker``: the tracker's speed per frame and as a whole process, and its accuracy under real
camera motion (``--camera-motion DIR``).

1. **Per frame**: update time at 50, 100, 400, 1000 detections per frame, in this process.
2. **Whole process** (``--whole-frames`` x ``--whole-dets``, default 300 x 400): a MOTChallenge ``det.txt`` is
   written once, then ``mttjdt track-dets --preset P`` runs on it in a fresh process -- interpreter start, imports,
   reading, tracking, writing the result file: what a user waits for -- ``--repeat`` times, interleaved with the
   reference's own whole process on the same file (a fresh interpreter that imports the reference, reads the file
   with ``np.loadtxt``, runs ``BYTETracker`` frame by frame and writes the results line by line, as its tools do).
   Medians are printed, with the ratio and whether both result files hold the same tracks.
3. **Camera motion** (``--camera-motion DIR``): see :mod:`mttjdt.bench.camera`.

Where the reference ByteTrack (ifzhang/ByteTrack's ``yolox/tracker``, with ``lap`` and ``cython_bbox``) is
importable -- from ``--reference DIR`` (the folder that holds ``yolox/``, and, if they are not installed, ``lap``
and ``cython_bbox``: ``pip install --target DIR lap cython_bbox``), ``$MTTJDT_BYTETRACK_REF`` or the Python path --
it runs on the same detections, its time is printed beside ours as a ratio, and the outputs are compared (ids,
boxes to 1e-6, scores) in the ``bytetrack`` preset.
"""

from __future__ import annotations

import argparse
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
    p.add_argument("--reference-python", default=None,
                   help="interpreter for the reference's whole process (default: this one)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--whole-frames", type=int, default=300,
                   help="frames of the whole-process run (default 300; 0 skips it)")
    p.add_argument("--whole-dets", type=int, default=400, help="detections per frame of the whole-process run")
    p.add_argument("--per-frame", dest="per_frame", action="store_true", default=True, help=argparse.SUPPRESS)
    p.add_argument("--no-per-frame", dest="per_frame", action="store_false", help="skip the per-frame table")
    p.add_argument("--camera-motion", default=None, metavar="DIR",
                   help="instead: the accuracy benchmark under real camera motion (a folder of GMC-<seq>.txt "
                        "files, e.g. ../shared/data/visdrone-camera-motion); see mttjdt.bench.camera")
    p.add_argument("--sequences", default=None, help="with --camera-motion: comma-separated sequence names")
    p.add_argument("--csv", default=None, help="with --camera-motion: write the per-sequence table here")
    p.add_argument("--peers", action="store_true",
                   help="with --camera-motion (or --detections): run boxmot's and roboflow trackers' trackers (and "
                        "the original BoT-SORT with --botsort-repo) on the same detections as ChainingX, with and "
                        "without the true camera motion given (scripts/peers_venv.sh makes their environment), and "
                        "write every tracker's IDF1, HOTA, AssA, MOTA, IDSW and ms/frame")
    p.add_argument("--detections", default=None, metavar="RESULTS",
                   help="with --peers, instead of --camera-motion: a model's own detections, the <seq>.dets.npz "
                        "caches that `mttjdt track --data SPLIT --out RESULTS` wrote (its <seq>.txt are ChainingX's "
                        "row); every tracker scored on --data SPLIT by the VisDrone protocol")
    p.add_argument("--data", default=None, metavar="SPLIT",
                   help="with --detections: the VisDrone split the detections are of (annotations/, and "
                        "camera_motion/GMC-<seq>.txt for the true-motion peers where it has them)")
    p.add_argument("--plain", action="store_true",
                   help="with --camera-motion: ChainingX on plain detections (paired boxes dropped) with the camera "
                        "motion estimated from the boxes, beside no compensation, the true motion and the paired "
                        "boxes; the estimate's error against the true motion per sequence (mttjdt.bench.plain)")
    p.add_argument("--peers-rows", default=None, metavar="CSV",
                   help="with --plain: the peers' rows of an earlier --peers run on the same sequences and seeds "
                        "(e.g. docs/peers/camera_motion_rows.csv) to compare against, per sequence")
    p.add_argument("--peers-python", default=None, metavar="PYTHON",
                   help="the peers' interpreter (default: $MTTJDT_PEERS_PYTHON or .peers-venv/bin/python)")
    p.add_argument("--scene-seeds", default="0,1", metavar="S[,S...]",
                   help="with --peers: scene seeds (each sequence is made once per seed; default 0,1)")
    p.add_argument("--peers-grid", choices=("all", "oracle", "none"), default="all",
                   help="with --peers: which peers also run at 4x their published lost-track buffer: all (default), "
                        "only the true-motion BoT-SORTs (half the time), or none")
    p.add_argument("--botsort-repo", default=None, metavar="DIR",
                   help="with --peers: also run the original BoT-SORT from this checkout of NirAharon/BoT-SORT (its "
                        "tracker/ folder; not on PyPI), at its defaults and given the true motion over 6 settings")
    p.add_argument("--peers-work", default=None, metavar="DIR",
                   help="with --peers: keep detections and peer results here (default runs/peers; reruns resume)")
    p.set_defaults(run=run)


def _reference_dir(path: str | None) -> str | None:
    return path or os.environ.get("MTTJDT_BYTETRACK_REF") or None


def _load_reference(path: str | None):
    """(BYTETracker, BaseTrack) of the reference, or None with the reason."""
    path = _reference_dir(path)
    if path and path not in sys.path:
        sys.path.insert(0, path)
    try:
        from yolox.tracker.basetrack import BaseTrack
        from yolox.tracker.byte_tracker import BYTETracker
    except Exception as exc:  # noqa: BLE001 - any import failure means "not available"
        return None, f"{type(exc).__name__}: {exc}"
    return (BYTETracker, BaseTrack), ""


def _frames(size: int, n: int, seed: int):
    from mttjdt.data.synth_detections import synth_sequence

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


#: The reference's whole process: what a ByteTrack user runs on a MOTChallenge det.txt (argv: det, out). Reading
#: with numpy's C parser and writing one formatted line per track as its evaluator's write_results does.
REFERENCE_SCRIPT = """
import sys, types
import numpy as np
from yolox.tracker.byte_tracker import BYTETracker
det_path, out_path, thresh, buffer = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
rows = np.loadtxt(det_path, delimiter=",", ndmin=2)
rows = rows[np.argsort(rows[:, 0], kind="stable")]
frames = rows[:, 0].astype(int)
last = int(frames.max()) if len(frames) else 0
bounds = np.searchsorted(frames, np.arange(1, last + 2))
tracker = BYTETracker(types.SimpleNamespace(track_thresh=thresh, track_buffer=buffer, match_thresh=0.8,
                                            mot20=False), frame_rate=30)
save_format = "{frame},{id},{x1:.2f},{y1:.2f},{w:.2f},{h:.2f},{s:.4f},-1,-1,-1\\n"
with open(out_path, "w") as f:
    for t in range(1, last + 1):
        r = rows[bounds[t - 1]:bounds[t]]
        dets = np.concatenate([r[:, 2:4], r[:, 2:4] + r[:, 4:6], r[:, 6:7]], axis=1)
        for s in tracker.update(dets, (1080, 1920), (1080, 1920)):
            x1, y1, w, h = s.tlwh
            f.write(save_format.format(frame=t, id=s.track_id, x1=x1, y1=y1, w=w, h=h, s=s.score))
"""


def _write_det_file(path, frames) -> None:
    """The synthetic frames as a MOTChallenge det.txt (10 columns)."""
    import numpy as np

    from mttjdt.data.mot import write_det

    n = [len(f.scores) for f in frames]
    write_det(path, np.repeat(np.arange(1, len(frames) + 1), n), np.concatenate([f.boxes_xyxy for f in frames]),
              np.concatenate([f.scores for f in frames]))


def _same_result_files(a, b) -> bool:
    """Both MOTChallenge result files hold the same (frame, id) rows with boxes within the printed precision."""
    import numpy as np

    from mttjdt.data.mot import read_mot_results

    ra, rb = read_mot_results(a), read_mot_results(b)
    if ra.shape != rb.shape:
        return False
    ra = ra[np.lexsort((ra[:, 1], ra[:, 0]))]
    rb = rb[np.lexsort((rb[:, 1], rb[:, 0]))]
    return bool(np.array_equal(ra[:, :2], rb[:, :2]) and np.allclose(ra[:, 2:6], rb[:, 2:6], atol=0.0101, rtol=0))


def whole_process(args, cfg_name: str, ref_dir: str | None, ref_ok: bool) -> None:
    """Print the whole-process figures (see the module doc)."""
    import subprocess
    import tempfile
    from pathlib import Path

    n_frames, size = args.whole_frames, args.whole_dets
    with tempfile.TemporaryDirectory(prefix="mttjdt-bench-") as tmp:
        tmp = Path(tmp)
        det = tmp / "det.txt"
        frames = _frames(size, n_frames, args.seed + 7 * size)
        _write_det_file(det, frames)
        n_dets = sum(len(f.scores) for f in frames)
        ours_cmd = [sys.executable, "-m", "mttjdt", "track-dets", "--dets", str(det), "--out", str(tmp / "ours.txt"),
                    "--preset", cfg_name, "--out-format", "mot"]
        ref_cmd = [args.reference_python or sys.executable, "-c", REFERENCE_SCRIPT, str(det), str(tmp / "ref.txt"),
                   "0.5", "30"]
        env = dict(os.environ)
        if ref_dir:
            env["PYTHONPATH"] = os.pathsep.join([ref_dir] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))

        def timed(cmd, **kw):
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, **kw)
            dt = time.perf_counter() - t0
            if proc.returncode != 0:
                raise RuntimeError(f"{cmd[0]} {' '.join(cmd[1:3])}... failed:\n{proc.stderr[-2000:]}")
            return dt

        ours_t, ref_t = [], []
        ref_error = ""
        for _ in range(args.repeat):  # interleaved, so that a change of machine load hits both alike
            ours_t.append(timed(ours_cmd))
            if ref_ok and not ref_error:
                try:
                    ref_t.append(timed(ref_cmd, env=env))
                except RuntimeError as exc:
                    ref_error = str(exc).splitlines()[-1]
        ours = statistics.median(ours_t)
        print(f"\nwhole process: {n_frames} frames x {n_dets / n_frames:.0f} detections ({n_dets} lines of a "
              f"MOTChallenge det.txt), fresh process each, median of {len(ours_t)}, interleaved")
        print(f"  {'ours':10} mttjdt track-dets --preset {cfg_name}: {ours:7.2f} s  "
              f"({ours * 1e3 / n_frames:.1f} ms/frame, all included)")
        if ref_t:
            ref = statistics.median(ref_t)
            print(f"  {'reference':10} ByteTrack (np.loadtxt + BYTETracker + write): {ref:7.2f} s  "
                  f"({ref * 1e3 / n_frames:.1f} ms/frame)")
            line = f"  ours / reference: {ours / ref:.3f}x"
            if cfg_name == "bytetrack":
                same = _same_result_files(tmp / "ours.txt", tmp / "ref.txt")
                line += f"   same tracks: {'yes' if same else 'NO'}"
            print(line, flush=True)
        elif ref_error:
            print(f"  reference failed: {ref_error}")


def run(args) -> int:
    from mttjdt.errors import InputError
    from mttjdt.fileio import check_writable
    from mttjdt.tracking import preset

    if args.csv:
        check_writable(args.csv, "file", what="--csv")
    if args.peers and not (args.camera_motion or args.detections):
        raise InputError("--peers needs --camera-motion DIR or --detections RESULTS --data SPLIT (what the peers "
                         "run on)")
    if (args.detections is None) != (args.data is None):
        raise InputError("--detections and --data go together (a model's detection caches and their split)")
    if args.detections and not args.peers:
        raise InputError("--detections is for --peers")
    if args.detections and args.camera_motion:
        raise InputError("--detections or --camera-motion, not both")
    if args.peers and args.detections:
        return _run_peers_on_detections(args)
    if (args.plain or args.peers_rows) and not args.camera_motion:
        raise InputError("--plain (and --peers-rows) need --camera-motion DIR")
    if args.peers_rows and not args.plain:
        raise InputError("--peers-rows is for --plain")
    if args.camera_motion and args.plain:
        return _run_plain(args)
    if args.camera_motion and args.peers:
        return _run_peers(args)
    if args.camera_motion:
        from mttjdt.bench.camera import run_cli

        args.reference_classes = None
        if not args.no_reference and _reference_dir(args.reference):
            ref, why = _load_reference(args.reference)
            if ref is None:
                raise InputError(f"--reference: cannot import the reference ByteTrack ({why})")
            args.reference_classes = ref
        return run_cli(args)
    try:
        sizes = [int(s) for s in str(args.sizes).split(",") if s.strip()]
    except ValueError:
        raise InputError(f"--sizes: expected comma-separated integers, got {args.sizes!r}") from None
    if not sizes or min(sizes) < 1 or args.frames < 1 or args.repeat < 1 or args.warmup < 0:
        raise InputError("--sizes, --frames and --repeat must be positive, --warmup >= 0")
    if args.whole_frames < 0 or args.whole_dets < 1:
        raise InputError("--whole-frames must be >= 0 and --whole-dets >= 1")
    cfg = preset(args.preset)
    ref, why = (None, "--no-reference") if args.no_reference else _load_reference(args.reference)
    compare = ref is not None and args.preset == "bytetrack"
    if ref is None:
        print(f"reference not available ({why})")
    elif args.preset != "bytetrack":
        print("reference found; timing it, but outputs are only compared in the bytetrack preset")
    if args.per_frame:
        _per_frame(args, cfg, sizes, ref, compare)
    if args.whole_frames:
        whole_process(args, args.preset, _reference_dir(args.reference), ref is not None)
    return 0


def _per_frame(args, cfg, sizes, ref, compare) -> None:
    print(f"tracker benchmark: preset {args.preset}, {args.frames} timed frames after {args.warmup} warm-up, "
          f"median of {args.repeat} runs, 1920x1080 scene, boxes 12-40 px, steady camera")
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


def _peers_setup(args):
    """What both ``--peers`` paths need from the command line, checked: ``(python, specs, progress)`` -- the peers'
    interpreter, the peer specs (grid, and the original BoT-SORT where ``--botsort-repo`` holds its
    tracker/bot_sort.py) and the stderr logger of the runner's lines. InputError for a bad checkout or no
    environment."""
    from pathlib import Path

    from mttjdt.bench.peers import ORACLE_FAMILIES, default_peers, find_peers_python
    from mttjdt.errors import InputError

    if args.botsort_repo is not None and not (Path(args.botsort_repo) / "tracker" / "bot_sort.py").is_file():
        raise InputError("--botsort-repo: expected a checkout of NirAharon/BoT-SORT (with tracker/bot_sort.py)",
                         args.botsort_repo)
    python = find_peers_python(args.peers_python)
    if python is None:
        raise InputError("--peers: no peers' environment (run scripts/peers_venv.sh, or give --peers-python)")
    grid = {"all": True, "none": False, "oracle": ORACLE_FAMILIES}[args.peers_grid]
    specs = default_peers(grid=grid, botsort=args.botsort_repo is not None)

    def progress(line: str) -> None:  # one line per finished run (the peers' own logging left out)
        if line and not line[0].isspace() and "INFO" not in line:
            print(line, file=sys.stderr, flush=True)

    return python, specs, progress


def _run_peers(args) -> int:
    """``--camera-motion DIR --peers``: the table of every tracker on the same detections."""
    from pathlib import Path

    from mttjdt.bench.peers import peer_benchmark, summarize
    from mttjdt.errors import InputError
    from mttjdt.fileio import atomic_write_text

    python, specs, progress = _peers_setup(args)
    try:
        seeds = tuple(int(s) for s in args.scene_seeds.split(",") if s.strip())
    except ValueError:
        raise InputError(f"--scene-seeds: expected integers like 0,1, got {args.scene_seeds!r}") from None
    names = [s.strip() for s in args.sequences.split(",") if s.strip()] if args.sequences else None
    work = Path(args.peers_work or "runs/peers")
    rows = peer_benchmark(args.camera_motion, work, python, names=names, scene_seeds=seeds or (0,), specs=specs,
                          log=progress, botsort_repo=args.botsort_repo)
    summary = summarize(rows)
    print(f"{'seed':>4} {'sequence':20} {'frames':>6} {'mttjdt':>7} {'oracle':>7} {'best peer':>9}  {'(which)':32}"
          f" {'vs oracle':>9}")
    for r in summary.itertuples():
        print(f"{r.seed:4d} {r.sequence:20} {r.frames:6d} {r.mttjdt_IDF1:7.4f} {r.oracle_IDF1:7.4f} "
              f"{r.best_peer_IDF1:9.4f}  {r.best_peer:32} {r.gain_vs_oracle:+9.4f}")
    print(f"mean IDF1: mttjdt {summary.mttjdt_IDF1.mean():.4f}, true-motion BoT-SORT {summary.oracle_IDF1.mean():.4f}"
          f", best peer {summary.best_peer_IDF1.mean():.4f}; gain vs the oracle {summary.gain_vs_oracle.mean():+.4f}"
          f" (worse on {int((summary.gain_vs_oracle < 0).sum())} of {len(summary)})")
    if args.csv:
        import pandas as pd

        atomic_write_text(args.csv, pd.DataFrame(rows).to_csv(index=False))
        atomic_write_text(Path(args.csv).with_suffix(".summary.csv"), summary.to_csv(index=False))
        print(f"wrote {args.csv} and {Path(args.csv).with_suffix('.summary.csv')}")
    return 0


def _run_peers_on_detections(args) -> int:
    """``--peers --detections RESULTS --data SPLIT``: every tracker on a model's own detections, VisDrone protocol."""
    from pathlib import Path

    import pandas as pd

    from mttjdt.bench.peers_dets import peers_on_detections
    from mttjdt.fileio import atomic_write_text

    python, specs, progress = _peers_setup(args)
    work = Path(args.peers_work or "runs/peers_detections")
    rows = peers_on_detections(args.data, args.detections, work, python, specs=specs, log=progress,
                               botsort_repo=args.botsort_repo)
    df = pd.DataFrame(rows)
    ok = df[df["error"].isna()] if "error" in df else df
    print(f"VisDrone protocol, all classes, {args.data} ({len(ok)} trackers; percent)")
    print(f"{'tracker':40} {'MOTA':>6} {'IDF1':>6} {'HOTA':>6} {'AssA':>6} {'IDSW':>6} {'ms/frame':>8}")
    for r in ok.sort_values("IDF1", ascending=False).itertuples():
        print(f"{r.tracker:40} {100 * r.MOTA:6.1f} {100 * r.IDF1:6.1f} {100 * r.HOTA:6.1f} {100 * r.AssA:6.1f} "
              f"{int(r.IDSW):6d} {r.ms_per_frame:8.2f}")
    for r in df[df["error"].notna()].itertuples() if "error" in df else []:
        print(f"{r.tracker:40} {r.error}")
    if args.csv:
        atomic_write_text(args.csv, df.to_csv(index=False))
        print(f"wrote {args.csv}")
    return 0


def _run_plain(args) -> int:
    """``--camera-motion DIR --plain [--peers-rows CSV] [--scene-seeds S,..] [--sequences ..] [--csv FILE]``: the rows
    of :func:`mttjdt.bench.plain.plain_rows` (to ``--csv``) and the per-sequence summary beside the peers (to
    ``<csv stem>_summary.csv``)."""
    from pathlib import Path

    import pandas as pd

    from mttjdt.bench.plain import plain_rows, plain_summary
    from mttjdt.errors import InputError
    from mttjdt.fileio import atomic_write

    try:
        seeds = tuple(int(s) for s in str(args.scene_seeds).split(",") if s.strip())
    except ValueError:
        raise InputError(f"--scene-seeds: expected comma-separated integers, got {args.scene_seeds!r}") from None
    peers = None
    if args.peers_rows:
        path = Path(args.peers_rows)
        if not path.is_file():
            raise InputError("--peers-rows: file not found", path)
        peers = pd.read_csv(path)
        missing = {"seed", "sequence", "tracker", "family", "IDF1"} - set(peers.columns)
        if missing:
            raise InputError(f"--peers-rows: expected the peers benchmark's columns, missing {sorted(missing)}", path)
    names = [s.strip() for s in args.sequences.split(",") if s.strip()] if args.sequences else None
    print("ChainingX (mttjdt preset) on plain detections: camera motion from the boxes (boxes), none, the true "
          "motion (true), and with the paired boxes (chain); IDF1 at IoU 0.5 (motmetrics); estimate error at the "
          "image centre against the true motion")

    def show(r):
        extra = (f"  err median {r['est_err_median_px']:.2f} px, p95 {r['est_err_p95_px']:.2f}, missing "
                 f"{100 * r['est_missing']:.1f}%" if "est_err_median_px" in r else "")
        print(f"seed {r['seed']} {r['sequence']:20} {r['cmc']:6} IDF1 {r['IDF1']:.4f}  {r['ms_per_frame']:.2f} ms"
              + extra, flush=True)

    rows = plain_rows(args.camera_motion, seeds, names, progress=show)
    summary = plain_summary(rows, None if peers is None else peers.to_dict("records"))
    m = summary.mean(numeric_only=True)
    print(f"mean IDF1: from the boxes {m['chainingx_plain_IDF1']:.4f}, no compensation "
          f"{m['chainingx_plain_nocmc_IDF1']:.4f}, true motion {m['chainingx_plain_truecmc_IDF1']:.4f}, paired boxes "
          f"{m['chainingx_paired_IDF1']:.4f}")
    if peers is not None:
        g = summary["gain_vs_oracle"]
        print(f"against the true-motion BoT-SORT (best of the peers' rows per run): {m['oracle_IDF1']:.4f}, gain "
              f"{g.mean():+.4f}; behind on {int((g < 0).sum())} of {len(g)} runs, by more than 0.01 on "
              f"{int((g < -0.01).sum())}")
    if args.csv:
        out = Path(args.csv)
        with atomic_write(out) as fh:
            pd.DataFrame(rows).to_csv(fh, index=False, float_format="%.6g")
        with atomic_write(out.with_name(out.stem + "_summary.csv")) as fh:
            summary.to_csv(fh, index=False, float_format="%.6g")
        print(f"written: {out}, {out.with_name(out.stem + '_summary.csv')}")
    return 0

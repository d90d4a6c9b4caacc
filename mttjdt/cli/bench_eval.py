"""``mttjdt bench eval``: evaluator speed on a synthetic VisDrone test-dev-sized set.

The set: the 17 test-dev sequences with their real frame counts (shared/data/visdrone-sequences.json, built in
below), about 300k GT lines, category-0/11 ignored regions, 10 to about 100 objects per frame, and a noisy
tracker output (misses, false positives, ID switches, category errors). Only the first jpg of each sequence is
written (the evaluator reads nothing else). The same files are then scored, in the same run, by
``mttjdt.eval`` (both protocols), by py-motmetrics' own pipeline (io.loadtxt + utils.compare_to_groundtruth +
compute_many) and by TrackEval (MotChallenge2DBox: HOTA + CLEAR + Identity, class-agnostic, on MOT-format copies
without the ignored regions); it prints the median seconds of ``--repeat`` runs each (every library imported
before the first) and the ratios.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

#: VisDrone2019-MOT test-dev sequences and their frame counts (shared/data/visdrone-sequences.json).
TEST_DEV_FRAMES = {
    "uav0000009_03358_v": 219, "uav0000073_00600_v": 328, "uav0000073_04464_v": 312, "uav0000077_00720_v": 780,
    "uav0000088_00290_v": 296, "uav0000119_02301_v": 179, "uav0000120_04775_v": 1000, "uav0000161_00000_v": 308,
    "uav0000188_00000_v": 260, "uav0000201_00000_v": 677, "uav0000249_00001_v": 360, "uav0000249_02688_v": 244,
    "uav0000297_00000_v": 146, "uav0000297_02761_v": 373, "uav0000306_00230_v": 420, "uav0000355_00001_v": 468,
    "uav0000370_00001_v": 265,
}
_SIZES = ((1360, 765), (1344, 756), (1904, 1071), (960, 540))
#: Category mix of the synthetic objects (VisDrone ids 1..10).
#: Fraction of generated boxes that stay inside the image (calibrated), to hit the requested GT line count.
_INSIDE = 0.66
_CLASS_P = (0.22, 0.08, 0.04, 0.42, 0.08, 0.04, 0.02, 0.02, 0.02, 0.06)


def register(subparsers) -> None:
    p = subparsers.add_parser("eval", help="evaluator speed vs py-motmetrics and TrackEval on a synthetic set")
    p.add_argument("--gt-lines", type=int, default=300_000, help="GT lines to generate in all (default 300000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--dir", default=None, help="write the set here (default: a temporary folder)")
    p.add_argument("--skip", default="", help="comma-separated: mot, motmetrics, trackeval (parts not to run)")
    p.add_argument("--repeat", type=int, default=3,
                   help="runs of each evaluator, the median printed (default 3); every library is imported before "
                        "the first run, so no evaluator's time holds another's imports")
    p.set_defaults(run=run)


def make_synthetic_set(root: Path, gt_lines: int = 300_000, seed: int = 0) -> dict[str, int]:
    """Write ``root/gt`` (VisDrone layout), ``root/pred`` (results) and MOT-format copies ``root/mot_gt``,
    ``root/mot_pred/t`` (no ignored regions, one class) for TrackEval and motmetrics. Returns frames per sequence.
    """
    import numpy as np
    from PIL import Image

    from mttjdt.data.visdrone import write_annotations

    rng = np.random.default_rng(seed)
    names = list(TEST_DEV_FRAMES)
    frames = np.array([TEST_DEV_FRAMES[n] for n in names])
    density = rng.uniform(10, 100, len(names))  # objects per frame (before the image-border cut, ~0.7 stay)
    density *= gt_lines / float(np.sum(density * frames)) / _INSIDE
    density = np.minimum(density, 100.0 / _INSIDE)
    for i, name in enumerate(names):
        W, H = _SIZES[i % len(_SIZES)]
        n_f = int(frames[i])
        seq_dir = root / "gt" / "sequences" / name
        seq_dir.mkdir(parents=True, exist_ok=True)
        Image.new("RGB", (W, H)).save(seq_dir / "0000001.jpg", quality=50)
        gt, res = _sequence_rows(rng, n_f, W, H, float(density[i]))
        write_annotations(root / "gt" / "annotations" / f"{name}.txt", gt)
        write_annotations(root / "pred" / f"{name}.txt", res)
        # MOT-format copies (class-agnostic, no ignored regions): frame,id,x,y,w,h,consider,class,visibility
        obj = gt[~np.isin(gt[:, 7], (0, 11))]
        mot_gt = np.column_stack([obj[:, :6], np.ones(len(obj)), np.ones(len(obj)), np.ones(len(obj))])
        (root / "mot_gt" / name / "gt").mkdir(parents=True, exist_ok=True)
        np.savetxt(root / "mot_gt" / name / "gt" / "gt.txt", mot_gt, fmt="%.6g", delimiter=",")
        mot_res = np.column_stack([res[:, :7], -np.ones((len(res), 3))])
        (root / "mot_pred" / "t").mkdir(parents=True, exist_ok=True)
        np.savetxt(root / "mot_pred" / "t" / f"{name}.txt", mot_res, fmt="%.6g", delimiter=",")
    return {n: int(f) for n, f in zip(names, frames)}


def _sequence_rows(rng, n_f: int, W: int, H: int, density: float):
    """Synthetic GT (tracks with linear motion, class changes, ignored regions) and a noisy tracker output."""
    import numpy as np

    mean_len = 120.0
    n_tracks = max(1, int(round(density * n_f / mean_len)))
    start = rng.integers(1, n_f + 1, n_tracks)
    length = np.clip(rng.exponential(mean_len, n_tracks).astype(int) + 5, 5, n_f)
    end = np.minimum(start + length - 1, n_f)
    cnt = end - start + 1
    tid = np.repeat(np.arange(1, n_tracks + 1), cnt)
    off = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    f = np.repeat(start, cnt) + off
    w = np.repeat(rng.uniform(12, 90, n_tracks), cnt)
    h = np.repeat(rng.uniform(12, 70, n_tracks), cnt)
    x = np.repeat(rng.uniform(0, W - 60, n_tracks), cnt) + np.repeat(rng.normal(0, 1.5, n_tracks), cnt) * off
    y = np.repeat(rng.uniform(0, H - 60, n_tracks), cnt) + np.repeat(rng.normal(0, 1.0, n_tracks), cnt) * off
    cls = np.repeat(rng.choice(np.arange(1, 11), n_tracks, p=_CLASS_P), cnt)
    change = rng.random(len(f)) < 0.002  # rare label changes inside a track
    cls[change] = rng.integers(1, 11, int(change.sum()))
    inside = (x > -w / 2) & (y > -h / 2) & (x < W - w / 2) & (y < H - h / 2)
    gt = np.column_stack([f, tid, np.round(x, 1), np.round(y, 1), np.round(w), np.round(h), np.ones(len(f)), cls,
                          np.zeros(len(f)), rng.integers(0, 3, len(f))])[inside]  # (M, 10)
    # Ignored regions: a few static boxes per sequence (category 0) and some "others" (11), every frame.
    n_reg = int(rng.integers(2, 6))
    rx, ry = rng.uniform(0, W - 200, n_reg), rng.uniform(0, H - 150, n_reg)
    rw, rh = rng.uniform(60, 220, n_reg), rng.uniform(40, 160, n_reg)
    rcls = np.where(np.arange(n_reg) == 0, 11, 0)
    fr = np.repeat(np.arange(1, n_f + 1), n_reg)
    ri = np.tile(np.arange(n_reg), n_f)
    regions = np.column_stack([fr, 100000 + ri, rx[ri], ry[ri], rw[ri], rh[ri], np.zeros(len(fr)), rcls[ri],
                               np.zeros(len(fr)), np.zeros(len(fr))])
    # Tracker output: 88% of GT boxes with jitter; 15% of tracks switch identity once (the rest of the track gets
    # a new id); 3% category errors; false positives as short tracks (15 frames).
    keep = rng.random(len(gt)) < 0.88
    res = gt[keep].copy()
    res[:, 2:4] += rng.normal(0, 2.0, (len(res), 2))
    res[:, 4:6] *= rng.uniform(0.85, 1.15, (len(res), 2))
    tr = res[:, 1].astype(np.int64)
    switch_at = np.where(rng.random(n_tracks + 1) < 0.15, rng.integers(1, n_f + 1, n_tracks + 1), n_f + 1)
    res[res[:, 0] >= switch_at[tr], 1] += 5000
    bad = rng.random(len(res)) < 0.03
    res[bad, 7] = rng.integers(1, 11, int(bad.sum()))
    fp_len = 15
    n_fpt = max(1, int(0.12 * len(gt) / fp_len))
    fstart = rng.integers(1, max(2, n_f - fp_len + 1), n_fpt)
    foff = np.tile(np.arange(fp_len), n_fpt)
    fi = np.repeat(np.arange(n_fpt), fp_len)
    fx = rng.uniform(0, W - 60, n_fpt)[fi] + rng.normal(0, 1.5, n_fpt)[fi] * foff
    fy = rng.uniform(0, H - 60, n_fpt)[fi] + rng.normal(0, 1.0, n_fpt)[fi] * foff
    n_fp = len(fi)
    fp = np.column_stack([fstart[fi] + foff, 900000 + fi, fx, fy, rng.uniform(10, 60, n_fpt)[fi],
                          rng.uniform(10, 60, n_fpt)[fi], np.ones(n_fp), rng.integers(1, 11, n_fpt)[fi],
                          -np.ones(n_fp), -np.ones(n_fp)])
    res = np.concatenate([res, fp])
    res[:, 6] = np.round(rng.uniform(0.3, 1.0, len(res)), 3)
    res[:, 8:] = -1
    res = res[np.lexsort((res[:, 1], res[:, 0]))]
    # Duplicate (frame, id) pairs in the tracker output are not allowed: keep the first of each.
    _, first = np.unique(res[:, 0] * 1e7 + res[:, 1], return_index=True)
    res = res[np.sort(first)]
    gt = np.concatenate([gt, regions])
    gt = gt[np.lexsort((gt[:, 0], gt[:, 1]))]  # like the real files: by id, then frame
    return gt, res


def _median_time(fn, repeat: int):
    """(median seconds of ``repeat`` runs, the last run's output)."""
    import statistics

    ts, out = [], None
    for _ in range(max(1, repeat)):
        t, out = _time(fn)
        ts.append(t)
    return statistics.median(ts), out


def _import_everything(skip) -> None:
    """Import what each evaluator needs before any is timed (scipy.optimize alone takes ~1 s cold)."""
    import importlib

    for name in ("pandas", "scipy.optimize", "scipy.sparse.csgraph", "mttjdt.eval.sequence", "mttjdt.eval.mot"):
        importlib.import_module(name)
    if "motmetrics" not in skip or "mot" not in skip:
        importlib.import_module("motmetrics")
    if "trackeval" not in skip:
        try:
            importlib.import_module("trackeval")
        except ImportError:
            pass


def _time(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def run_motmetrics_pipeline(root: Path, names):
    """py-motmetrics' own MOTChallenge pipeline on the MOT-format copies (loadtxt, compare_to_groundtruth with
    'iou', compute_many with the motchallenge metrics). ``np.asfarray`` (removed in numpy 2, still called by
    ``motmetrics.distances``) is shimmed for the call."""
    import numpy as np
    import motmetrics as mm

    shimmed = not hasattr(np, "asfarray")
    if shimmed:
        np.asfarray = lambda a, dtype=np.float64: np.asarray(a, dtype=dtype)  # numpy-2 shim for motmetrics 1.4
    try:
        accs = []
        for n in names:
            gt = mm.io.loadtxt(str(root / "mot_gt" / n / "gt" / "gt.txt"), fmt="mot15-2D", min_confidence=1)
            ts = mm.io.loadtxt(str(root / "mot_pred" / "t" / f"{n}.txt"), fmt="mot15-2D")
            accs.append(mm.utils.compare_to_groundtruth(gt, ts, "iou", distth=0.5))
        mh = mm.metrics.create()
        return mh.compute_many(accs, metrics=mm.metrics.motchallenge_metrics, names=list(names),
                               generate_overall=True)
    finally:
        if shimmed:
            del np.asfarray


def run(args) -> int:
    from mttjdt.eval import evaluate
    from mttjdt.eval.reference import trackeval_mot

    skip = {s.strip() for s in args.skip.split(",") if s.strip()}
    with tempfile.TemporaryDirectory(prefix="mttjdt-bench-eval-") as tmp:
        root = Path(args.dir) if args.dir else Path(tmp)
        t_gen, lengths = _time(lambda: make_synthetic_set(root, args.gt_lines, args.seed))
        n_lines = sum(1 for p in (root / "gt" / "annotations").glob("*.txt") for _ in open(p))
        n_res = sum(1 for p in (root / "pred").glob("*.txt") for _ in open(p))
        print(f"synthetic set: {len(lengths)} sequences, {sum(lengths.values())} frames, {n_lines} GT lines"
              f" (incl. ignored regions), {n_res} result lines; generated in {t_gen:.1f} s")
        times = {}
        _import_everything(skip)
        rep = args.repeat
        times["mttjdt visdrone (all rules, HOTA)"], r_vd = _median_time(
            lambda: evaluate(root / "gt", root / "pred", "visdrone", "all"), rep)
        print(f"  mttjdt visdrone: {times['mttjdt visdrone (all rules, HOTA)']:.2f} s"
              f"  (MOTA {r_vd.overall['MOTA']:.4f}, IDF1 {r_vd.overall['IDF1']:.4f}, HOTA {r_vd.overall['HOTA']:.4f})")
        if "mot" not in skip:
            times["mttjdt mot (motmetrics accumulators, HOTA)"], r_mot = _median_time(
                lambda: evaluate(root / "mot_gt", root / "mot_pred" / "t", "mot"), rep)
            print(f"  mttjdt mot: {times['mttjdt mot (motmetrics accumulators, HOTA)']:.2f} s"
                  f"  (MOTA {r_mot.overall['MOTA']:.4f}, IDF1 {r_mot.overall['IDF1']:.4f},"
                  f" HOTA {r_mot.overall['HOTA']:.4f})")
        if "motmetrics" not in skip:
            times["py-motmetrics pipeline"], summ = _median_time(
                lambda: run_motmetrics_pipeline(root, list(lengths)), rep)
            print(f"  py-motmetrics: {times['py-motmetrics pipeline']:.2f} s"
                  f"  (MOTA {float(summ.loc['OVERALL', 'mota']):.4f})")
        if "trackeval" not in skip:
            try:
                times["TrackEval HOTA+CLEAR+Identity"], te = _median_time(
                    lambda: trackeval_mot(root / "mot_gt", root / "mot_pred" / "t", lengths, benchmark="MOT17"), rep)
                print(f"  TrackEval: {times['TrackEval HOTA+CLEAR+Identity']:.2f} s"
                      f"  (MOTA {te['COMBINED_SEQ']['MOTA']:.4f}, HOTA {te['COMBINED_SEQ']['HOTA']:.4f})")
            except ImportError:
                print("  TrackEval: not installed (pip install --no-deps trackeval)")
        base = times["mttjdt visdrone (all rules, HOTA)"]
        print(f"\nmedian seconds of {rep} run(s), imports done before   ratio to mttjdt visdrone")
        for k, v in times.items():
            print(f"{v:8.2f}   {v / base:6.2f}x   {k}")
    return 0

"""Protocol ``mot``: MOTChallenge scoring as py-motmetrics computes it, with TrackEval's MOT17 distractor handling.

Matching and CLEAR/ID metrics come from motmetrics' own ``MOTAccumulator`` and ``metrics.create()``; only the
distance matrices are ours (``1 - IoU``, NaN above ``1 - iou_threshold``), because ``motmetrics.distances``
calls ``np.asfarray``, which numpy 2 removed.

Ground truth semantics:
- MOTChallenge files (``<seq>/gt/gt.txt``: frame, id, x, y, w, h, consider, class, visibility): MOT15 files
  (no class ids in column 8, see :func:`has_mot17_classes`): every GT row with consider != 0 is scored. Otherwise (MOT16/17/20) result boxes matched
  (IoU >= 0.5, optimal assignment against all GT boxes of the frame) to a distractor class are removed first, then
  only pedestrians (class 1) with consider != 0 are scored, as TrackEval's ``MotChallenge2DBox`` does.
- VisDrone files: each category of the class set is scored separately (matching within a category), GT rows with
  score 0 are dropped; no ignored regions, no other VisDrone rule.
HOTA on the same preprocessed boxes follows TrackEval's definition (``mttjdt.eval.scores.hota_sums``).

Shapes: G = GT boxes, R = result boxes.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from mttjdt.eval.config import EvalConfig
from mttjdt.eval.matching import frame_bounds, frame_pairs, iou_block
from mttjdt.eval.metrics import Counts
from mttjdt.eval.sequence import hota_class_arrays
from mttjdt.eval.visdrone import Prepared, make_prepared

__all__ = ["has_mot17_classes", "prepare_mot", "remove_distractor_matches", "accumulate", "mot_class_counts", "MOT_CLASS"]

#: The single class of MOTChallenge ground truth after preprocessing (pedestrian).
MOT_CLASS = 1
_EPS = np.finfo("float").eps


def _xyxy_area(rows: np.ndarray):
    xyxy = rows[:, 2:6].copy()  # (N, 4) xywh -> xyxy below
    xyxy[:, 2:] = rows[:, 2:4] + rows[:, 4:6]
    return xyxy, rows[:, 4] * rows[:, 5]


def has_mot17_classes(gt: np.ndarray) -> bool:
    """True for MOT16/17/20 ground truth: column 8 holds integer class ids 1..13 and column 9 a visibility in
    [0, 1]. MOT15 files hold -1 or world coordinates there (e.g. TUD-Stadtmitte), so they are scored unfiltered."""
    if len(gt) == 0:
        return False
    c, v = gt[:, 7], gt[:, 8]
    return bool(np.all((c == np.floor(c)) & (c >= 1) & (c <= 13)) and np.all((v >= 0) & (v <= 1)))


def remove_distractor_matches(gt: np.ndarray, res: np.ndarray, config: EvalConfig) -> np.ndarray:
    """Keep-mask ``(R,)`` of result rows: False for those TrackEval removes as matched to a distractor GT box."""
    keep = np.ones(len(res), dtype=bool)
    if len(gt) == 0 or len(res) == 0:
        return keep
    n_f = int(max(gt[:, 0].max(), res[:, 0].max()))
    go = np.argsort(gt[:, 0], kind="stable")
    ro = np.argsort(res[:, 0], kind="stable")
    g, r = gt[go], res[ro]
    gx, ga = _xyxy_area(g)
    rx, ra = _xyxy_area(r)
    gb = frame_bounds(g[:, 0], n_f)
    rb = frame_bounds(r[:, 0], n_f)
    distractor = np.isin(g[:, 7], config.mot_distractor_classes)
    for t in range(n_f):
        g0, g1, r0, r1 = gb[t], gb[t + 1], rb[t], rb[t + 1]
        if g0 == g1 or r0 == r1 or not distractor[g0:g1].any():
            continue
        s = iou_block(gx[g0:g1], ga[g0:g1], rx[r0:r1], ra[r0:r1])  # (n_g, n_r)
        s[s < config.mot_distractor_iou - _EPS] = 0.0
        a, b = linear_sum_assignment(-s)
        m = s[a, b] > _EPS
        a, b = a[m], b[m]
        drop = b[distractor[g0:g1][a]]
        keep[ro[r0 + drop]] = False
    return keep


def prepare_mot(gt_raw: np.ndarray, res_raw: np.ndarray, classes, gt_format: str, config: EvalConfig) -> Prepared:
    """The boxes the ``mot`` protocol scores (see the module docstring), as a :class:`Prepared`."""
    gt = np.asarray(gt_raw, dtype=np.float64).reshape(-1, 10).copy()  # (M, 10)
    res = np.asarray(res_raw, dtype=np.float64).reshape(-1, 10).copy()  # (R, 10)
    if gt_format == "motchallenge":
        if has_mot17_classes(gt):
            res = res[remove_distractor_matches(gt, res, config)]
            gt = gt[(gt[:, 6] != 0) & (gt[:, 7] == config.mot_pedestrian_class)]
        else:
            gt = gt[gt[:, 6] != 0]
        gt[:, 7] = MOT_CLASS
        res[:, 7] = MOT_CLASS
        eval_classes = (MOT_CLASS,)
    else:
        gt = gt[(gt[:, 6] != 0) & np.isin(gt[:, 7], classes)]
        res = res[np.isin(res[:, 7], classes)]
        eval_classes = tuple(classes)
    return make_prepared(gt, res, gt[:, 1].copy(), eval_classes, require_gt=False)


def accumulate(p: Prepared, cls: int, config: EvalConfig):
    """A motmetrics ``MOTAccumulator`` of one class: one ``update`` per frame where that class has a GT or a
    result box, with distances ``1 - IoU`` and NaN where ``1 - IoU > 1 - iou_threshold`` (motmetrics' max_iou)."""
    import motmetrics as mm

    acc = mm.MOTAccumulator(auto_id=False)
    gsel = np.flatnonzero(p.g_class == cls)
    rsel = np.flatnonzero(p.r_class == cls)
    gf, rf = p.g_frames[gsel], p.r_frames[rsel]
    frames = np.union1d(gf, rf)
    if len(frames) == 0:
        return acc
    n_f = int(frames.max())
    gb = frame_bounds(gf, n_f)
    rb = frame_bounds(rf, n_f)
    max_dist = 1.0 - config.iou_threshold
    for t in frames:
        g = gsel[gb[t - 1]:gb[t]]
        r = rsel[rb[t - 1]:rb[t]]
        d = 1.0 - iou_block(p.g_xyxy[g], p.g_area[g], p.r_xyxy[r], p.r_area[r])  # (n_g, n_r)
        d[d > max_dist] = np.nan
        acc.update(p.g_id[g], p.r_id[r], d, frameid=int(t))
    return acc


_MM_METRICS = [
    "num_objects", "num_predictions", "num_matches", "num_switches", "num_false_positives", "num_misses",
    "num_unique_objects", "mostly_tracked", "partially_tracked", "mostly_lost", "num_fragmentations",
    "idtp", "idfp", "idfn",
]


def mot_class_counts(p: Prepared, config: EvalConfig, keep_accumulators: bool = False):
    """One :class:`Counts` per class of ``p``: CLEAR and ID values from motmetrics, HOTA from TrackEval's rules.

    Returns ``(counts, accumulators)``; accumulators is a dict class -> MOTAccumulator when ``keep_accumulators``.
    """
    import motmetrics as mm

    mh = mm.metrics.create()
    gi, ri, iou = frame_pairs(p.g_frames, p.g_xyxy, p.g_area, p.g_class, p.r_frames, p.r_xyxy, p.r_area,
                              p.r_class, p.num_frames)
    hota = hota_class_arrays(p, gi, ri, iou, config)
    out, accs = {}, {}
    for c in p.classes:
        acc = accumulate(p, c, config)
        if keep_accumulators:
            accs[c] = acc
        n_g = int(np.count_nonzero(p.g_class == c))
        n_r = int(np.count_nonzero(p.r_class == c))
        if len(acc._indices["FrameId"]) == 0:
            v = {k: 0 for k in _MM_METRICS}
            dist_sum = 0.0
        else:
            v = mh.compute(acc, metrics=_MM_METRICS, return_dataframe=False)
            ev = acc.mot_events
            det = ev[ev["Type"].isin(["MATCH", "SWITCH"])]
            dist_sum = float(det["D"].sum())
        tp, fn, fp, assa_w, loca_w = hota[c]
        out[c] = Counts(
            num_objects=int(v["num_objects"]) if n_g else 0,
            num_predictions=int(v["num_predictions"]) if n_r else 0,
            matches=int(v["num_matches"]) + int(v["num_switches"]),
            fp=int(v["num_false_positives"]),
            fn=int(v["num_misses"]),
            idsw=int(v["num_switches"]),
            dist_sum=dist_sum,
            gt_tracks=int(v["num_unique_objects"]),
            mt=int(v["mostly_tracked"]),
            pt=int(v["partially_tracked"]),
            ml=int(v["mostly_lost"]),
            fm=int(v["num_fragmentations"]),
            idtp=int(round(float(v["idtp"]))),
            idfp=int(round(float(v["idfp"]))),
            idfn=int(round(float(v["idfn"]))),
            hota_tp=np.asarray(tp, dtype=float),
            hota_fn=np.asarray(fn, dtype=float),
            hota_fp=np.asarray(fp, dtype=float),
            hota_assa_w=assa_w,
            hota_loca_w=loca_w,
        )
    return out, accs

"""The official VisDrone2019-MOT Task 4b protocol, rule for rule (see ``shared/VISDRONE_EVAL_RULES.md``).

Pipeline of one sequence (``evaluateTrackB.m``):
1. :func:`drop_objects` on the GT (regions from the GT itself) and on the results (regions from the raw GT):
   category 0/11 rows dropped; a box is dropped when the ignored regions of its frame cover at least
   ``ignore_coverage`` of its rounded area. The coverage is computed on a local window per box (exactly the
   pixels the toolkit's full-image integral image would sum), not on a full-image mask.
2. Result rows beyond the last frame of the cleaned GT are removed.
3. :func:`break_gts`: GT ids renumbered densely, a track whose category changes split into one id per category.
4. Per category of the class set that has GT in the sequence: CLEAR-MOT matching (:func:`clear_mot`), ID
   measures and HOTA. Result boxes of a category without GT in the sequence are ignored (not FP).

Shapes: G = GT boxes, R = result boxes, K = ignored regions.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from mttjdt.data.categories import IGNORED_CATEGORY, OTHERS_CATEGORY
from mttjdt.eval.config import EvalConfig
from mttjdt.eval.matching import frame_bounds, iou_block

__all__ = [
    "matlab_round",
    "ignore_coverage_keep",
    "drop_objects",
    "break_gts",
    "Prepared",
    "prepare_visdrone",
    "ClearResult",
    "clear_mot",
]

_IGNORE = (IGNORED_CATEGORY, OTHERS_CATEGORY)


def matlab_round(x) -> np.ndarray:
    """MATLAB's ``round``: halves away from zero (exact for every double, unlike ``floor(x + 0.5)``)."""
    x = np.asarray(x, dtype=np.float64)
    a = np.abs(x)
    f = np.floor(a)
    r = f + ((a - f) >= 0.5)
    return np.copysign(r, x)


def _rounded_boxes(xywh: np.ndarray) -> np.ndarray:
    """``max(1, round(x, y, w, h))`` of the toolkit: ``(N, 4)`` integer-valued floats."""
    return np.maximum(1.0, matlab_round(xywh))


def ignore_coverage_keep(
    det_frames: np.ndarray,
    det_xywh: np.ndarray,
    region_frames: np.ndarray,
    region_xywh: np.ndarray,
    width: int,
    height: int,
    ignore_coverage: float,
) -> np.ndarray:
    """Which boxes survive the ignore mask: ``(N,)`` bool (``dropObjects.m``).

    Mask of frame t: each region (x, y, w, h) = max(1, round(.)) sets the 1-based pixels
    rows y..min(H, y+h), cols x..min(W, x+w). A box with p = max(1, round(.)), x = min(W, p_x), y = min(H, p_y)
    covers rows (y, min(H, y+h)] and cols (x, min(W, x+w)] (what the toolkit's integral image sums); it is kept
    iff covered pixels / (w h) < ``ignore_coverage``. Overlapping regions are counted once (a union).
    """
    n = len(det_frames)
    keep = np.ones(n, dtype=bool)
    if n == 0 or len(region_frames) == 0:
        return keep
    p = _rounded_boxes(det_xywh)  # (N, 4)
    x = np.minimum(float(width), p[:, 0])
    y = np.minimum(float(height), p[:, 1])
    xe = np.minimum(float(width), x + p[:, 2])
    ye = np.maximum(1.0, np.minimum(float(height), y + p[:, 3]))
    q = _rounded_boxes(region_xywh)  # (K, 4)
    order = np.argsort(region_frames, kind="stable")
    rf = region_frames[order]
    q = q[order]
    # Regions as half-open pixel intervals (x0, x1] x (y0, y1], matching the box windows.
    qx0, qy0 = q[:, 0] - 1.0, q[:, 1] - 1.0
    qx1 = np.minimum(float(width), q[:, 0] + q[:, 2])
    qy1 = np.minimum(float(height), q[:, 1] + q[:, 3])
    lo = np.searchsorted(rf, det_frames, side="left")
    hi = np.searchsorted(rf, det_frames, side="right")
    cnt = hi - lo  # (N,) regions in the box's frame
    det_idx = np.repeat(np.arange(n), cnt)  # (P,)
    if len(det_idx) == 0:
        return keep
    starts = np.repeat(lo - np.concatenate([[0], np.cumsum(cnt)[:-1]]), cnt)
    reg_idx = starts + np.arange(len(det_idx))  # (P,)
    ow = np.maximum(0.0, np.minimum(xe[det_idx], qx1[reg_idx]) - np.maximum(x[det_idx], qx0[reg_idx]))
    oh = np.maximum(0.0, np.minimum(ye[det_idx], qy1[reg_idx]) - np.maximum(y[det_idx], qy0[reg_idx]))
    inter = ow * oh  # (P,)
    hit = inter > 0
    n_hit = np.bincount(det_idx[hit], minlength=n)
    covered = np.bincount(det_idx, weights=inter, minlength=n)  # exact when at most one region overlaps
    for i in np.flatnonzero(n_hit > 1):  # several regions overlap this box: a union on its local window
        regs = reg_idx[(det_idx == i) & hit]
        x0, y0 = int(x[i]), int(y[i])
        win = np.zeros((int(ye[i]) - y0, int(xe[i]) - x0), dtype=bool)  # (rows, cols) of the window
        for k in regs:
            c0, c1 = int(max(qx0[k], x0)) - x0, int(min(qx1[k], xe[i])) - x0
            r0, r1 = int(max(qy0[k], y0)) - y0, int(min(qy1[k], ye[i])) - y0
            win[r0:r1, c0:c1] = True
        covered[i] = float(np.count_nonzero(win))
    area = p[:, 2] * p[:, 3]
    keep = covered / area < ignore_coverage
    return keep


def drop_objects(rows: np.ndarray, gt_raw: np.ndarray, width: int, height: int, config: EvalConfig) -> np.ndarray:
    """``dropObjects(rows, gt_raw)``: the rows (M, 10) without categories 0/11 and without boxes in ignored regions
    (regions = the rows of ``gt_raw`` with category 0 or 11 in the same frame)."""
    rows = np.asarray(rows, dtype=np.float64).reshape(-1, 10)  # (M, 10)
    gt_raw = np.asarray(gt_raw, dtype=np.float64).reshape(-1, 10)  # (M', 10)
    obj = ~np.isin(rows[:, 7], _IGNORE)
    rows = rows[obj]
    reg = gt_raw[np.isin(gt_raw[:, 7], _IGNORE)]
    keep = ignore_coverage_keep(
        rows[:, 0], rows[:, 2:6], reg[:, 0], reg[:, 2:6], width, height, config.ignore_coverage
    )
    return rows[keep]


def break_gts(ids: np.ndarray, classes: np.ndarray) -> np.ndarray:
    """``breakGts.m``: GT ids renumbered 1..n (by sorted id); for a track with several categories the smallest
    category keeps the id and each further one (in category order, tracks in id order) gets n+1, n+2, ..."""
    ids = np.asarray(ids)
    classes = np.asarray(classes)
    if len(ids) == 0:
        return np.zeros(0, dtype=np.int64)
    _, ic = np.unique(ids, return_inverse=True)
    ic = ic.astype(np.int64) + 1
    n = int(ic.max())
    _, firsts, inv = np.unique(_pair_codes(ic, classes), return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    track = ic[firsts]  # (P,) the track of each (track, class) pair, in (track, class) order
    first = np.ones(len(track), dtype=bool)
    first[1:] = track[1:] != track[:-1]
    new_ids = track.copy()
    extra = np.flatnonzero(~first)
    new_ids[extra] = n + 1 + np.arange(len(extra))
    return new_ids[inv]


def _dedupe_last(frames: np.ndarray, keys: np.ndarray, what: str) -> np.ndarray:
    """Indices keeping the last row of each (frame, key) (the toolkit's map overwrites earlier rows)."""
    code = frames.astype(np.int64) * (int(keys.max()) + 1 if len(keys) else 1) + keys
    rev = code[::-1]
    _, first_rev = np.unique(rev, return_index=True)
    keep = np.sort(len(code) - 1 - first_rev)
    if len(keep) != len(code):
        warnings.warn(f"{what}: {len(code) - len(keep)} duplicate (frame, id) rows; the last one of each is used"
                      " (as the toolkit does)", stacklevel=3)
    return keep


@dataclass(frozen=True)
class Prepared:
    """One sequence after a protocol's preprocessing, ready for matching.

    GT rows sorted by (frame, key), result rows by (frame, key). Keys are dense per sequence and unique per
    class: ``g_key`` of a GT row = its (class, class-split id) track; ``r_key`` = its (class, tracker id).
    """

    g_frames: np.ndarray  # (G,) int64
    g_key: np.ndarray  # (G,) int64
    g_class: np.ndarray  # (G,) int64 category
    g_xyxy: np.ndarray  # (G, 4)
    g_area: np.ndarray  # (G,) w * h from the file
    g_id: np.ndarray  # (G,) the GT id in the file (before splitting)
    r_frames: np.ndarray  # (R,)
    r_key: np.ndarray  # (R,)
    r_class: np.ndarray  # (R,)
    r_xyxy: np.ndarray  # (R, 4)
    r_area: np.ndarray  # (R,)
    r_id: np.ndarray  # (R,) tracker id in the file
    classes: tuple[int, ...]  # the classes evaluated in this sequence (they have GT)
    n_g_keys: int
    n_r_keys: int
    g_key_class: np.ndarray  # (KG,) class of each GT key
    r_key_class: np.ndarray  # (KR,) class of each result key

    @property
    def num_frames(self) -> int:
        last_g = int(self.g_frames[-1]) if len(self.g_frames) else 0
        last_r = int(self.r_frames.max()) if len(self.r_frames) else 0
        return max(last_g, last_r)


def _pair_codes(classes: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """One int64 per (class, id) whose order is the lexicographic (class, id) order."""
    ids = ids.astype(np.int64)
    lo = int(ids.min()) if len(ids) else 0
    span = (int(ids.max()) - lo + 1) if len(ids) else 1
    return classes.astype(np.int64) * span + (ids - lo)


def _keys(classes: np.ndarray, ids: np.ndarray):
    """Dense keys of (class, id) in sorted order: ``(key (N,), class of key (K,), n_keys)``."""
    if len(ids) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), 0
    codes, first, inv = np.unique(_pair_codes(classes, ids), return_index=True, return_inverse=True)
    return inv.reshape(-1).astype(np.int64), classes[first].astype(np.int64), len(codes)


def make_prepared(gt: np.ndarray, res: np.ndarray, gt_ids: np.ndarray, eval_classes, require_gt: bool = True
                  ) -> Prepared:
    """Build a :class:`Prepared` from cleaned GT rows (M, 10) with their (split) ids and result rows (R, 10).

    ``require_gt``: keep only the classes of ``eval_classes`` that have GT (the VisDrone rule: results of other
    classes are dropped); False keeps every class of ``eval_classes`` with GT or results (MOTChallenge: results of
    a class without GT are false positives)."""
    have = np.unique(gt[:, 7]) if require_gt else np.union1d(gt[:, 7], res[:, 7])
    present = tuple(int(c) for c in have if int(c) in set(eval_classes))
    gsel = np.isin(gt[:, 7], present)
    gt, gt_ids = gt[gsel], gt_ids[gsel]
    res = res[np.isin(res[:, 7], present)]
    g_key, g_key_class, n_g = _keys(gt[:, 7], gt_ids)
    r_key, r_key_class, n_r = _keys(res[:, 7], res[:, 1])
    gk = _dedupe_last(gt[:, 0], g_key, "ground truth")
    rk = _dedupe_last(res[:, 0], r_key, "results")
    gt, gt_ids, g_key = gt[gk], gt_ids[gk], g_key[gk]
    res, r_key = res[rk], r_key[rk]
    go = np.lexsort((g_key, gt[:, 0]))
    ro = np.lexsort((r_key, res[:, 0]))
    gt, gt_ids, g_key = gt[go], gt_ids[go], g_key[go]
    res, r_key = res[ro], r_key[ro]

    def boxes(rows):
        xyxy = rows[:, 2:6].copy()  # (N, 4) xywh -> xyxy below
        xyxy[:, 2:] = rows[:, 2:4] + rows[:, 4:6]
        return xyxy, rows[:, 4] * rows[:, 5]

    gx, ga = boxes(gt)
    rx, ra = boxes(res)
    return Prepared(
        g_frames=gt[:, 0].astype(np.int64), g_key=g_key, g_class=gt[:, 7].astype(np.int64), g_xyxy=gx, g_area=ga,
        g_id=gt[:, 1].astype(np.int64),
        r_frames=res[:, 0].astype(np.int64), r_key=r_key, r_class=res[:, 7].astype(np.int64), r_xyxy=rx,
        r_area=ra, r_id=res[:, 1].astype(np.int64),
        classes=present, n_g_keys=n_g, n_r_keys=n_r, g_key_class=g_key_class, r_key_class=r_key_class,
    )


def prepare_visdrone(gt_raw: np.ndarray, res_raw: np.ndarray, width: int, height: int, classes,
                     config: EvalConfig) -> Prepared:
    """Steps 1-3 of the protocol and the per-class split (see the module docstring)."""
    gt_raw = np.asarray(gt_raw, dtype=np.float64).reshape(-1, 10)  # (M, 10)
    res_raw = np.asarray(res_raw, dtype=np.float64).reshape(-1, 10)  # (R, 10)
    gt = drop_objects(gt_raw, gt_raw, width, height, config)
    res = drop_objects(res_raw, gt_raw, width, height, config)
    last_gt_frame = gt[:, 0].max() if len(gt) else 0.0
    res = res[res[:, 0] <= last_gt_frame]
    split_ids = break_gts(gt[:, 1], gt[:, 7])
    return make_prepared(gt, res, split_ids, classes)


@dataclass(frozen=True)
class ClearResult:
    """CLEAR-MOT matching of one prepared sequence: the matched pairs (one entry per match, frame order)."""

    match_g: np.ndarray  # (K,) GT row
    match_r: np.ndarray  # (K,) result row
    match_iou: np.ndarray  # (K,)
    switch: np.ndarray  # (K,) bool: this match is an ID switch
    prev_r_key: np.ndarray  # (K,) the GT's previously matched result key (-1: none)


def previous_frame_present(frames: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """For each GT row: does the same track have a row in the previous frame? ``(G,)`` bool."""
    out = np.zeros(len(frames), dtype=bool)
    if len(frames) < 2:
        return out
    order = np.lexsort((frames, keys))
    k, f = keys[order], frames[order]
    prev = np.zeros(len(order), dtype=bool)
    prev[1:] = (k[1:] == k[:-1]) & (f[1:] == f[:-1] + 1)
    out[order] = prev
    return out


def clear_mot(p: Prepared, config: EvalConfig, pairs=None) -> ClearResult:
    """``clearMOTMex``: per frame, each GT keeps its previous-frame track if both are present and 1 - IoU <=
    threshold; the rest are matched by a min-cost assignment (cost 1 - IoU, ``tie_break * k`` added to the k-th
    admissible pair in row-major (GT key, result key) order, as many pairs as possible). A match is an ID switch
    iff the GT was present in the previous frame and its track differs from the one it was last matched to.

    ``pairs``: ``frame_pairs`` of ``p`` (computed when None). All classes are matched in one pass: pairs across
    classes are never admissible, so the assignment splits into the toolkit's per-class problems (a constant
    shift of the tie-break per class changes no optimum).
    """
    from mttjdt.eval.matching import frame_pairs

    thr = config.iou_threshold
    if pairs is None:
        pairs = frame_pairs(p.g_frames, p.g_xyxy, p.g_area, p.g_class, p.r_frames, p.r_xyxy, p.r_area, p.r_class,
                            p.num_frames)
    gi, ri, iou = pairs
    dist_all = 1.0 - iou
    adm = dist_all <= thr
    gi, ri, iou, dist_all = gi[adm], ri[adm], iou[adm], dist_all[adm]  # (E,) admissible, frame/row-major order
    z = np.zeros(0, dtype=np.int64)
    if len(gi) == 0:
        return ClearResult(z, z.copy(), np.zeros(0), np.zeros(0, dtype=bool), z.copy())
    e_frame = p.g_frames[gi]
    e_gk = p.g_key[gi]
    e_rk = p.r_key[ri]
    present_before = previous_frame_present(p.g_frames, p.g_key)
    frames_with = np.unique(e_frame)
    eb = np.searchsorted(e_frame, np.append(frames_with, frames_with[-1] + 1))
    last_track = np.full(p.n_g_keys, -1, dtype=np.int64)
    last_frame = np.zeros(p.n_g_keys, dtype=np.int64)
    row_used = np.zeros(len(p.g_frames), dtype=bool)
    col_used = np.zeros(len(p.r_frames), dtype=bool)
    out_e, out_sw, out_prev = [], [], []
    for k, t in enumerate(frames_with):
        e0, e1 = eb[k], eb[k + 1]
        gk, rk = e_gk[e0:e1], e_rk[e0:e1]
        kept = (last_frame[gk] == t - 1) & (last_track[gk] == rk)
        sel = np.flatnonzero(kept)
        if len(sel):
            row_used[gi[e0:e1][sel]] = True
            col_used[ri[e0:e1][sel]] = True
            free = np.flatnonzero(~(row_used[gi[e0:e1]] | col_used[ri[e0:e1]]))
            row_used[gi[e0:e1][sel]] = False
            col_used[ri[e0:e1][sel]] = False
        else:
            free = np.arange(e1 - e0)
        if len(free):
            fg, fr = gi[e0:e1][free], ri[e0:e1][free]
            if (len(free) == 1 or (np.all(fg[1:] != fg[:-1]) and len(np.unique(fr)) == len(fr))):
                new = free
            else:
                ur, li = np.unique(fg, return_inverse=True)
                uc, lj = np.unique(fr, return_inverse=True)
                big = float(min(len(ur), len(uc)) + 1)
                cost = np.full((len(ur), len(uc)), big)  # (GT rows with a candidate, result rows with one)
                cost[li, lj] = dist_all[e0:e1][free] + config.tie_break * np.arange(len(free))
                edge = np.full((len(ur), len(uc)), -1, dtype=np.int64)
                edge[li, lj] = free
                a, b = linear_sum_assignment(cost)
                good = cost[a, b] < big
                new = edge[a[good], b[good]]
            sel = np.concatenate([sel, new]) if len(sel) else new
        e = e0 + sel
        mg, mr = e_gk[e], e_rk[e]
        prev = last_track[mg]
        sw = present_before[gi[e]] & (last_frame[mg] > 0) & (prev != mr)
        out_e.append(e)
        out_sw.append(sw)
        out_prev.append(prev)
        last_track[mg] = mr
        last_frame[mg] = t
    e = np.concatenate(out_e)
    order = np.argsort(e, kind="stable")
    e = e[order]
    return ClearResult(gi[e], ri[e], iou[e], np.concatenate(out_sw)[order], np.concatenate(out_prev)[order])

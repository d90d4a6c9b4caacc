"""The camera's motion between two frames read off the boxes alone: for any detector, without paired boxes or pixels.

Why: a UAV camera pans, jerks and zooms, so a track's Kalman prediction (its last position plus its own velocity)
lands where the object *would* be had the camera not moved. The shift between prediction and detection is then the
same for every object of the frame -- the camera's motion -- while a wrong pairing gives a random shift. So the
frame's motion is found by letting every nearby (prediction, detection) pair vote for its shift: the true pairs pile
up at one shift, the wrong ones spread out. This is the motion-free first association the chain does with paired
boxes (:mod:`mttjdt.tracking.chain_motion`), done with the geometry of the scene instead.

How (:func:`estimate_box_motion`, per frame, before the association):

1. Candidate pairs: each predicted box of a track matched in the previous frame against each confident detection
   whose centre is within ``radius`` px on both axes (a band search on the sorted x, so a dense frame stays cheap),
   of a similar size
   (``size_ratio``) and, where both carry one, the same class.
2. Vote: each pair's centre shift into a 2-D histogram of ``tolerance / 2`` px bins, summed over 3 x 3 bins; the
   fullest window's mean shift is the first estimate.
3. Fit: pairs within ``tolerance`` of it, one per track and one per detection (the closest), give point pairs; a
   similarity (zoom, roll, pan) is fitted to them by least squares, trimmed once of the pairs beyond ``outlier``
   robust standard deviations and fitted again; the pairs are re-selected under that similarity (which reaches the
   far corners of a zooming frame) and fitted again, until they stop changing (at most three fits). A fitted zoom
   beyond ``max_scale_change`` is not believed (None).
4. Fewer than ``min_agree`` agreeing pairs (a sparse or empty frame, the first frames): None, the caller moves
   nothing (the identity).

Pure numpy; no torch. Shape legend: T predicted tracks, N detections, P candidate pairs, K agreeing pairs.
"""

from __future__ import annotations

import numpy as np

from mttjdt.tracking.chain_motion import fit_similarity

__all__ = ["estimate_box_motion", "candidate_pairs"]

#: Rounds of "re-select the agreeing pairs under the fitted similarity, fit again" after the vote.
_REFIT_ROUNDS = 2


def _centres_sizes(xyxy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = 0.5 * (xyxy[:, :2] + xyxy[:, 2:])  # (M, 2)
    wh = np.clip(xyxy[:, 2:] - xyxy[:, :2], 1e-6, None)  # (M, 2)
    return c, np.sqrt(wh[:, 0] * wh[:, 1])


def candidate_pairs(pred_xyxy: np.ndarray, det_xyxy: np.ndarray, radius: float, size_ratio: float,
                    pred_cls: np.ndarray | None = None, det_cls: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``(track (P,), detection (P,))`` of every pair whose centres are within ``radius`` px on both axes, whose
    sizes (square roots of the areas) differ by at most the factor ``size_ratio`` and whose classes agree where both
    are >= 0."""
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64))
    if len(pred_xyxy) == 0 or len(det_xyxy) == 0:
        return empty
    (cp, sp), (cd, sd) = _centres_sizes(pred_xyxy), _centres_sizes(det_xyxy)
    return _pairs(cp, sp, cd, sd, radius, size_ratio, pred_cls, det_cls)


def _pairs(cp, sp, cd, sd, radius, size_ratio, pred_cls, det_cls) -> tuple[np.ndarray, np.ndarray]:
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64))
    # a band search: detections sorted by x, each track's [x - r, x + r] band by two binary searches, then |dy| <= r
    order = np.argsort(cd[:, 0], kind="stable")
    xs = cd[order, 0]
    lo = np.searchsorted(xs, cp[:, 0] - radius, side="left")  # (T,)
    hi = np.searchsorted(xs, cp[:, 0] + radius, side="right")
    counts = hi - lo
    if counts.sum() == 0:
        return empty
    ti = np.repeat(np.arange(len(cp)), counts)  # (B,) every (track, detection in its band)
    offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    dj = order[np.repeat(lo, counts) + offsets]
    near = np.abs(cd[dj, 1] - cp[ti, 1]) <= radius
    ti, dj = ti[near], dj[near]
    if len(ti) == 0:
        return empty
    ratio = sp[ti] / sd[dj]
    keep = (ratio <= size_ratio) & (ratio >= 1.0 / size_ratio)
    if pred_cls is not None and det_cls is not None:
        a, b = np.asarray(pred_cls)[ti], np.asarray(det_cls)[dj]
        keep &= (a < 0) | (b < 0) | (a == b)
    return ti[keep], dj[keep]


def _firsts(keys: np.ndarray) -> np.ndarray:
    """(M,) bool: True where a sorted ``keys`` starts a new run."""
    first = np.ones(len(keys), bool)
    first[1:] = keys[1:] != keys[:-1]
    return first


def _one_to_one(ti: np.ndarray, dj: np.ndarray, res: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Of the pairs (ti, dj) with residuals ``res``, the closest one per track, then per detection."""
    order = np.lexsort((res, ti))  # by track, closest first
    ti, dj, res = ti[order], dj[order], res[order]
    first = _firsts(ti)
    ti, dj, res = ti[first], dj[first], res[first]
    order = np.lexsort((res, dj))
    ti, dj = ti[order], dj[order]
    first = _firsts(dj)
    return ti[first], dj[first]


def estimate_box_motion(pred_xyxy: np.ndarray, det_xyxy: np.ndarray, *, radius: float, tolerance: float,
                        min_agree: int, outlier: float, max_scale_change: float, size_ratio: float = 1.6,
                        pred_cls: np.ndarray | None = None, det_cls: np.ndarray | None = None) -> np.ndarray | None:
    """The (2, 3) similarity that moves the predicted boxes ``pred_xyxy`` (T, 4) onto the detections ``det_xyxy``
    (N, 4) they are, found by voting (module doc), or None when fewer than ``min_agree`` pairs agree.

    ``radius`` (px): the largest shift per axis looked for (a camera faster than that is not found);
    ``tolerance`` (px): how far a pair may miss the frame's shift and still agree (detection noise plus the error of
    a Kalman prediction); ``outlier`` (robust standard deviations) and ``max_scale_change`` (relative zoom per frame)
    as :func:`~mttjdt.tracking.chain_motion.chain_correction`.
    """
    pred = np.asarray(pred_xyxy, dtype=np.float64).reshape(-1, 4)  # (T, 4)
    det = np.asarray(det_xyxy, dtype=np.float64).reshape(-1, 4)  # (N, 4)
    if min_agree < 1 or not radius > 0 or not tolerance > 0:
        raise ValueError(f"estimate_box_motion: expected min_agree >= 1, radius > 0, tolerance > 0; got "
                         f"{min_agree}, {radius}, {tolerance}")
    if len(pred) < min_agree or len(det) < min_agree:
        return None
    (cp, sp), (cd, sd) = _centres_sizes(pred), _centres_sizes(det)
    ti, dj = _pairs(cp, sp, cd, sd, radius, size_ratio, pred_cls, det_cls)
    if len(ti) < min_agree:
        return None
    shift = cd[dj] - cp[ti]  # (P, 2)
    # 2. the vote: bins of tolerance / 2, windows of 3 x 3 bins (1.5 tolerance wide)
    step = 0.5 * tolerance
    nb = int(np.ceil(2 * radius / step)) + 3
    q = np.clip(np.floor((shift + radius) / step).astype(np.int64) + 1, 0, nb - 1)  # (P, 2) bin of each shift
    hist = np.bincount(q[:, 0] * nb + q[:, 1], minlength=nb * nb).reshape(nb, nb)  # (nb, nb)
    win = np.zeros((nb + 2, nb + 2), np.int64)
    for dx in (0, 1, 2):
        for dy in (0, 1, 2):
            win[dx:dx + nb, dy:dy + nb] += hist
    bx, by = np.unravel_index(int(np.argmax(win[1:-1, 1:-1])), (nb, nb))  # centre bin of the fullest window
    inside = (np.abs(q[:, 0] - bx) <= 1) & (np.abs(q[:, 1] - by) <= 1)
    mode = shift[inside].mean(axis=0)  # (2,)
    # 3. agreeing pairs, one to one, fitted; re-selected under the fit and fitted again
    res = np.hypot(*(shift - mode).T)  # (P,)
    a, last = None, None
    for _ in range(1 + _REFIT_ROUNDS):
        ok = np.flatnonzero(res <= tolerance)
        if len(ok) < min_agree:
            break
        ki, kj = _one_to_one(ti[ok], dj[ok], res[ok])
        if len(ki) < min_agree:
            break
        if last is not None and np.array_equal(ki, last[0]) and np.array_equal(kj, last[1]):
            break  # the same pairs agree: the fit would not change
        last = (ki, kj)
        src, dst = cp[ki], cd[kj]  # (K, 2)
        fit = fit_similarity(src, dst)
        # one robust trim: pairs missing the fit by more than `outlier` robust standard deviations
        r = np.hypot(*(dst - (src @ fit[:, :2].T + fit[:, 2])).T)  # (K,)
        keep = r <= outlier * (1.4826 * float(np.median(r)) + 0.5)
        if min_agree <= keep.sum() < len(r):
            fit = fit_similarity(src[keep], dst[keep])
        a = fit
        moved = cp[ti] @ a[:, :2].T + a[:, 2]  # (P, 2): each candidate's prediction under the fit
        res = np.hypot(*(cd[dj] - moved).T)
    if a is not None and abs(float(np.hypot(a[0, 0], a[1, 0])) - 1.0) > max_scale_change:
        return None  # an implausible zoom is not believed
    return a

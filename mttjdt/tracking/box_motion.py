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
   similarity (zoom, roll, pan) is fitted to them robustly (:func:`~mttjdt.tracking.chain_motion.chain_correction`),
   the pairs are re-selected under that similarity (which reaches the far corners of a zooming frame) and fitted
   again.
4. Fewer than ``min_agree`` agreeing pairs (a sparse or empty frame, the first frames): None, the caller moves
   nothing (the identity).

Pure numpy; no torch. Shape legend: T predicted tracks, N detections, P candidate pairs, K agreeing pairs.
"""

from __future__ import annotations

import numpy as np

from mttjdt.tracking.chain_motion import chain_correction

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
    cp, sp = _centres_sizes(pred_xyxy)
    cd, sd = _centres_sizes(det_xyxy)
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


def _one_to_one(ti: np.ndarray, dj: np.ndarray, res: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Of the pairs (ti, dj) with residuals ``res``, the closest one per track, then per detection."""
    order = np.lexsort((res, ti))  # by track, closest first
    ti, dj, res = ti[order], dj[order], res[order]
    first = np.r_[True, ti[1:] != ti[:-1]]
    ti, dj, res = ti[first], dj[first], res[first]
    order = np.lexsort((res, dj))
    ti, dj = ti[order], dj[order]
    first = np.r_[True, dj[1:] != dj[:-1]]
    return ti[first], dj[first]


def estimate_box_motion(pred_xyxy: np.ndarray, det_xyxy: np.ndarray, *, radius: float, tolerance: float,
                        min_agree: int, outlier: float, max_scale_change: float, size_ratio: float = 1.6,
                        pred_cls: np.ndarray | None = None, det_cls: np.ndarray | None = None) -> np.ndarray | None:
    """The (2, 3) similarity that moves the predicted boxes ``pred_xyxy`` (T, 4) onto the detections ``det_xyxy``
    (N, 4) they are, found by voting (module doc), or None when fewer than ``min_agree`` pairs agree.

    ``radius`` (px): the largest shift per axis looked for (a camera faster than that is not found);
    ``tolerance`` (px): how far a pair may miss the frame's shift and still agree (detection noise plus the error of
    a Kalman prediction); ``outlier`` and ``max_scale_change`` as :func:`~mttjdt.tracking.chain_motion.chain_correction`.
    """
    pred = np.asarray(pred_xyxy, dtype=np.float64).reshape(-1, 4)  # (T, 4)
    det = np.asarray(det_xyxy, dtype=np.float64).reshape(-1, 4)  # (N, 4)
    if min_agree < 1 or not radius > 0 or not tolerance > 0:
        raise ValueError(f"estimate_box_motion: expected min_agree >= 1, radius > 0, tolerance > 0; got "
                         f"{min_agree}, {radius}, {tolerance}")
    if len(pred) < min_agree or len(det) < min_agree:
        return None
    ti, dj = candidate_pairs(pred, det, radius, size_ratio, pred_cls, det_cls)
    if len(ti) < min_agree:
        return None
    cp, _ = _centres_sizes(pred)
    cd, _ = _centres_sizes(det)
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
    a = None
    for _ in range(1 + _REFIT_ROUNDS):
        ok = res <= tolerance
        if int(ok.sum()) < min_agree:
            return a
        ki, kj = _one_to_one(ti[ok], dj[ok], res[ok])
        if len(ki) < min_agree:
            return a
        fit = chain_correction(pred[ki], det[kj], outlier, max_scale_change)
        if fit is None:
            return a
        a = fit
        moved = cp[ti] @ a[:, :2].T + a[:, 2]  # (P, 2): each candidate's prediction under the fit
        res = np.hypot(*(cd[dj] - moved).T)
    return a

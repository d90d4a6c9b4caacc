"""The camera motion of a frame, read off the chain: the Kalman cue corrected by the chain cue.

Why: the chain cue (IoU of a track's box at t-1 with a detection's paired box at t-1) finds a track's detection
whatever the camera did between t-1 and t, since both boxes are in frame t-1's pixels; the Kalman cue (IoU of the
track's predicted box with the detection at t) fails when the camera moves unlike it did before (a jerk, a start or
a stop of a pan, a zoom). Taking ``max(k, c)`` per pair lets the chain rescue single pairs, but it also lets a
noisy chain IoU override a good Kalman IoU -- in a smooth or static scene the chain then only adds wrong links
(measured: ``bench tracker --camera-motion``). Both cues are better used together: the chain's sure links say how
*every* prediction of the frame is off, so the predictions are corrected first and the association then runs on
Kalman boxes that are right again.

How (per frame, before the association): the tracks matched at t-1 (so that their t-1 box is a detection, not a
guess) are chained to the detections whose paired box overlaps their t-1 box best, both ways, with IoU >=
``chain_motion_min_iou``. Each link gives a point pair: the track's predicted centre at t and its detection's centre
at t. A similarity transform (scale, rotation, translation: a UAV camera's zoom, roll and pan) is fitted to them by
least squares, and links whose residual exceeds ``chain_motion_outlier`` robust standard deviations are dropped
and the fit repeated. Every live track's Kalman state is then moved by it (``KalmanFilter.warp``, as a known camera
motion would be applied). In a static scene the fit is the identity up to noise (averaged over all links), so the
tracker behaves as without the chain.

The same links also give the camera's own motion between t-1 and t (:func:`chain_camera_motion`: a track's box at
t-1, a detection of frame t-1, against its chained detection at t), for what needs the motion itself rather than
the correction of the predictions: trails drawn in the current frame's coordinates (``viewer``).

Shape legend: K chained links, T tracks, N detections.
"""

from __future__ import annotations

import numpy as np

from mttjdt.tracking.iou import overlapping_pairs

__all__ = ["chain_links", "fit_similarity", "chain_correction", "chain_camera_motion"]


def chain_links(trk_prev_xyxy: np.ndarray, det_prev_xyxy: np.ndarray, min_iou: float, plus_one: bool
                ) -> tuple[np.ndarray, np.ndarray]:
    """Mutual best pairs ``(track rows (K,), detection rows (K,))`` of track boxes at t-1 and paired boxes with
    IoU >= ``min_iou``; detections without a paired box (NaN rows) take no part."""
    has = np.flatnonzero(np.all(np.isfinite(det_prev_xyxy), axis=1))
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64))
    if len(trk_prev_xyxy) == 0 or len(has) == 0:
        return empty
    ti, dj, iou = overlapping_pairs(trk_prev_xyxy, det_prev_xyxy[has], plus_one)
    keep = iou >= min_iou
    ti, dj, iou = ti[keep], has[dj[keep]], iou[keep]
    if len(ti) == 0:
        return empty
    best_t = np.full(len(trk_prev_xyxy), -1.0)
    best_d = np.full(len(det_prev_xyxy), -1.0)
    np.maximum.at(best_t, ti, iou)
    np.maximum.at(best_d, dj, iou)
    mutual = (iou == best_t[ti]) & (iou == best_d[dj])
    ti, dj = ti[mutual], dj[mutual]
    # a tie can leave a track (or detection) in two pairs: keep the first of each
    _, first_t = np.unique(ti, return_index=True)
    ti, dj = ti[first_t], dj[first_t]
    _, first_d = np.unique(dj, return_index=True)
    return ti[first_d], dj[first_d]


def fit_similarity(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Least-squares similarity ``dst ~ s R src + t`` of point pairs (K, 2) each (K >= 1; K = 1: translation):
    the (2, 3) affine ``[[a, -b, tx], [b, a, ty]]``."""
    src = np.asarray(src, dtype=np.float64).reshape(-1, 2)
    dst = np.asarray(dst, dtype=np.float64).reshape(-1, 2)
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    if len(src) < 2:
        return np.array([[1.0, 0.0, md[0] - ms[0]], [0.0, 1.0, md[1] - ms[1]]])
    s, d = src - ms, dst - md
    den = float(np.sum(s * s))
    if den <= 1e-9:
        return np.array([[1.0, 0.0, md[0] - ms[0]], [0.0, 1.0, md[1] - ms[1]]])
    a = float(np.sum(s * d)) / den  # sum(sx dx + sy dy)
    b = float(np.sum(s[:, 0] * d[:, 1] - s[:, 1] * d[:, 0])) / den
    tx = md[0] - (a * ms[0] - b * ms[1])
    ty = md[1] - (b * ms[0] + a * ms[1])
    return np.array([[a, -b, tx], [b, a, ty]])


def chain_correction(pred_xyxy: np.ndarray, det_xyxy: np.ndarray, outlier: float, max_scale_change: float,
                     rounds: int = 3) -> np.ndarray | None:
    """The similarity that moves the chained tracks' predicted boxes (K, 4) onto their detections (K, 4), fitted
    robustly to the box centres; None without links or when the fit changes the scale by more than
    ``max_scale_change`` (a fit that implausible is not trusted)."""
    if len(pred_xyxy) == 0:
        return None
    src = 0.5 * (pred_xyxy[:, :2] + pred_xyxy[:, 2:])  # (K, 2)
    dst = 0.5 * (det_xyxy[:, :2] + det_xyxy[:, 2:])
    keep = np.ones(len(src), bool)
    a = fit_similarity(src, dst)
    for _ in range(rounds):
        res = np.hypot(*(dst - (src @ a[:, :2].T + a[:, 2])).T)  # (K,)
        sigma = 1.4826 * float(np.median(res[keep])) + 0.5  # robust spread, at least half a pixel
        new = res <= outlier * sigma
        if not new.any() or np.array_equal(new, keep):
            break
        keep = new
        a = fit_similarity(src[keep], dst[keep])
    scale = float(np.hypot(a[0, 0], a[1, 0]))
    if abs(scale - 1.0) > max_scale_change:
        return None
    return a


def chain_camera_motion(trk_prev_xyxy: np.ndarray, det_xyxy: np.ndarray, det_prev_xyxy: np.ndarray, min_iou: float,
                        min_links: int, outlier: float, max_scale_change: float, plus_one: bool) -> np.ndarray | None:
    """The camera's motion from frame t-1 to frame t read off the chain: the (2, 3) affine (a similarity) that maps
    frame t-1's pixels into frame t's, or None with fewer than ``min_links`` sure links (or an implausible zoom).

    ``trk_prev_xyxy`` (T, 4): the tracks' boxes at t-1 that are detections of frame t-1 (tracks matched at t-1);
    ``det_xyxy`` (N, 4) the detections at t, ``det_prev_xyxy`` (N, 4) their paired boxes (NaN rows: none). Each
    mutual-best link (:func:`chain_links`, IoU >= ``min_iou``) pairs a track's t-1 centre with its detection's t
    centre; the similarity is fitted robustly to those pairs (:func:`chain_correction`: ``outlier`` robust standard
    deviations, ``max_scale_change``). What the objects do on their own averages out over the links (the fit is the
    camera's motion plus the links' mean own displacement, a fraction of a pixel a frame in a scene of walkers and
    cars, and the outlier rejection drops the fastest). Measured on ``mttjdt bench tracker --camera-motion``'s
    sequences against the true motion: about 0.5 px median error at the image centre with ~40 objects a frame,
    about 1.2 px with ~9.
    """
    if det_prev_xyxy is None or len(trk_prev_xyxy) == 0 or len(det_xyxy) == 0:
        return None
    ti, dj = chain_links(trk_prev_xyxy, det_prev_xyxy, min_iou, plus_one)
    if len(ti) < min_links:
        return None
    return chain_correction(trk_prev_xyxy[ti], det_xyxy[dj], outlier, max_scale_change)

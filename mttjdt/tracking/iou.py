"""IoU between track boxes and detection boxes, dense or only over overlapping pairs.

Shape legend: A = boxes of the first set (tracks), B = boxes of the second (detections), P = overlapping pairs.
All boxes xyxy. The sparse form finds every pair with a positive intersection by bucketing B into horizontal
bands (as tall as its tallest box), sorting on (band, x1) and scanning, per box of A and band it can reach, the
window of x1 values that can still overlap it; its cost is O((A + B) log B + P) rather than
O(A * B), which is what keeps the tracker linear in sparse UAV scenes.
"""

from __future__ import annotations

import numpy as np

from mttjdt.geometry import iou_matrix

__all__ = ["iou_matrix", "overlapping_pairs", "pair_iou"]

#: Below this many box pairs the dense matrix is cheaper than the sorted scan.
DENSE_PAIRS = 4096


def pair_iou(a_xyxy: np.ndarray, b_xyxy: np.ndarray, plus_one: bool) -> np.ndarray:
    """IoU of ``a[i]`` with ``b[i]`` (P, 4) each; 0 where they do not overlap. Same arithmetic as
    :func:`mttjdt.geometry.iou_matrix` (area_a + area_b - inter), so both give bit-identical values."""
    one = 1.0 if plus_one else 0.0
    iw = np.minimum(a_xyxy[:, 2], b_xyxy[:, 2]) - np.maximum(a_xyxy[:, 0], b_xyxy[:, 0]) + one
    ih = np.minimum(a_xyxy[:, 3], b_xyxy[:, 3]) - np.maximum(a_xyxy[:, 1], b_xyxy[:, 1]) + one
    inter = np.clip(iw, 0, None) * np.clip(ih, 0, None)
    area_a = np.clip(a_xyxy[:, 2] - a_xyxy[:, 0] + one, 0, None) * np.clip(a_xyxy[:, 3] - a_xyxy[:, 1] + one, 0, None)
    area_b = np.clip(b_xyxy[:, 2] - b_xyxy[:, 0] + one, 0, None) * np.clip(b_xyxy[:, 3] - b_xyxy[:, 1] + one, 0, None)
    union = area_a + area_b - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def overlapping_pairs(a_xyxy: np.ndarray, b_xyxy: np.ndarray, plus_one: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pair ``(i, j)`` with a positive IoU of ``a[i]`` and ``b[j]``: ``(ia (P,), ib (P,), iou (P,))``.

    Pairs come sorted by ``i`` (and by ``j`` within an ``i`` on the dense path only). Degenerate boxes (zero or negative extent) overlap nothing unless
    ``plus_one`` gives them a pixel.
    """
    a = np.asarray(a_xyxy, dtype=np.float64).reshape(-1, 4)  # (A, 4)
    b = np.asarray(b_xyxy, dtype=np.float64).reshape(-1, 4)  # (B, 4)
    na, nb = len(a), len(b)
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    if na == 0 or nb == 0:
        return empty
    if na * nb <= DENSE_PAIRS:
        iou = iou_matrix(a, b, plus_one=plus_one)  # (A, B)
        ia, ib = np.nonzero(iou > 0)
        return ia.astype(np.int64), ib.astype(np.int64), iou[ia, ib]
    one = 1.0 if plus_one else 0.0
    # Bucket B into horizontal bands of the tallest box's height, sort by (band, x1) and give each box one
    # scalar key band * K + x1' (K larger than any x1' range): a range of keys is then an x-window inside a band.
    h_max = float(np.max(b[:, 3] - b[:, 1])) + one
    w_max = float(np.max(b[:, 2] - b[:, 0])) + one
    band_h = max(h_max, 1.0)
    x0 = min(float(b[:, 0].min()), float(a[:, 0].min())) - w_max - 2.0
    big = max(float(b[:, 0].max()), float(a[:, 2].max())) - x0 + w_max + 4.0
    band_b = np.floor(b[:, 1] / band_h)
    key_b = band_b * big + (b[:, 0] - x0)  # (B,)
    order = np.argsort(key_b, kind="stable")
    key_sorted = key_b[order]
    # b[j] can overlap a[i] only if  a.y1 - h_max < b.y1 < a.y2 + one  and  a.x1 - w_max < b.x1 < a.x2 + one.
    band_lo = np.floor((a[:, 1] - h_max) / band_h)
    band_hi = np.floor((a[:, 3] + one) / band_h)
    n_bands = (band_hi - band_lo + 1).astype(np.int64)  # (A,)
    qa = np.repeat(np.arange(na, dtype=np.int64), n_bands)  # (Q,) one query per (box of A, band)
    qband = np.repeat(band_lo, n_bands) + (np.arange(len(qa)) - np.repeat(np.cumsum(n_bands) - n_bands, n_bands))
    eps = 1e-6 * big  # keys are approximate at this scale; widen the window (the exact test follows)
    lo = np.searchsorted(key_sorted, qband * big + (a[qa, 0] - w_max - x0) - eps, side="left")
    hi = np.searchsorted(key_sorted, qband * big + (a[qa, 2] + one - x0) + eps, side="right")
    counts = np.maximum(hi - lo, 0)
    total = int(counts.sum())
    if total == 0:
        return empty
    ia = np.repeat(qa, counts)  # (P',)
    starts = np.repeat(lo - np.cumsum(counts) + counts, counts)  # offset of each window in the flat list
    ib = order[np.arange(total, dtype=np.int64) + starts].astype(np.int64)
    iou = pair_iou(a[ia], b[ib], plus_one)
    keep = iou > 0
    return ia[keep], ib[keep], iou[keep]

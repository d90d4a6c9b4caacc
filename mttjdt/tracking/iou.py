"""IoU between track boxes and detection boxes, dense or only over overlapping pairs.

Shape legend: A = boxes of the first set (tracks), B = boxes of the second (detections), P = overlapping pairs.
All boxes xyxy. The sparse form finds every pair with a positive intersection by sorting B on x1 and scanning,
per box of A, the window of x1 values that can still overlap it; its cost is O((A + B) log B + P) rather than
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

    Pairs come sorted by ``(i, j)``. Degenerate boxes (zero or negative extent) overlap nothing unless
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
    order = np.argsort(b[:, 0], kind="stable")
    bx1 = b[order, 0]
    width_max = float(np.max(b[:, 2] - b[:, 0]))
    # b[j] can overlap a[i] in x only if  a.x1 - w_max - one < b.x1 < a.x2 + one.
    lo = np.searchsorted(bx1, a[:, 0] - width_max - one, side="left")
    hi = np.searchsorted(bx1, a[:, 2] + one, side="left")
    counts = np.maximum(hi - lo, 0)
    total = int(counts.sum())
    if total == 0:
        return empty
    ia = np.repeat(np.arange(na, dtype=np.int64), counts)  # (P',)
    starts = np.repeat(lo - np.cumsum(counts) + counts, counts)  # offset of each window in the flat pair list
    pos = np.arange(total, dtype=np.int64) + starts  # (P',) positions in the sorted order
    ib = order[pos].astype(np.int64)
    iou = pair_iou(a[ia], b[ib], plus_one)
    keep = iou > 0
    ia, ib, iou = ia[keep], ib[keep], iou[keep]
    srt = np.lexsort((ib, ia))
    return ia[srt], ib[srt], iou[srt]

"""Pure-numpy box geometry: the project's one internal box format and the conversions at its edges.

Internal format: absolute-pixel ``xyxy`` float arrays of shape ``(N, 4)`` = ``(x1, y1, x2, y2)`` with continuous
coordinates (``x2 = x + w``, no +1). Paired boxes are ``(N, 2, 4)`` with axis 1 = (t-1, t).
Edges: VisDrone/MOT files use ``xywh`` (top-left, width, height); motmetrics wants ``xywh``; the Kalman filter uses
``xyah`` (centre x, centre y, aspect w/h, height); some heads use ``cxcywh``.

Every function takes array-likes, never modifies its input, returns float64 unless it says otherwise, and
accepts ``N = 0``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "as_boxes",
    "xywh_to_xyxy",
    "xyxy_to_xywh",
    "xyxy_to_cxcywh",
    "cxcywh_to_xyxy",
    "xyxy_to_xyah",
    "xyah_to_xyxy",
    "box_area",
    "iou_matrix",
    "iou_pairwise",
    "clip_boxes",
    "box_centers",
]


def as_boxes(boxes, name: str = "boxes") -> np.ndarray:
    """Return ``boxes`` as a float64 ``(N, 4)`` array; raise ``ValueError`` naming ``name`` for any other shape."""
    arr = np.asarray(boxes, dtype=np.float64)
    if arr.size == 0:
        return arr.reshape(0, 4)  # (0, 4)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"{name}: expected an array of shape (N, 4), got shape {arr.shape}")
    return arr


def xywh_to_xyxy(boxes_xywh) -> np.ndarray:
    """``(x, y, w, h)`` -> ``(x1, y1, x2, y2)`` with ``x2 = x + w`` (continuous, no +1)."""
    b = as_boxes(boxes_xywh, "boxes_xywh")
    out = b.copy()
    out[:, 2:] = b[:, :2] + b[:, 2:]
    return out


def xyxy_to_xywh(boxes_xyxy) -> np.ndarray:
    """``(x1, y1, x2, y2)`` -> ``(x, y, w, h)``."""
    b = as_boxes(boxes_xyxy, "boxes_xyxy")
    out = b.copy()
    out[:, 2:] = b[:, 2:] - b[:, :2]
    return out


def xyxy_to_cxcywh(boxes_xyxy) -> np.ndarray:
    """``(x1, y1, x2, y2)`` -> ``(cx, cy, w, h)``."""
    b = as_boxes(boxes_xyxy, "boxes_xyxy")
    wh = b[:, 2:] - b[:, :2]
    return np.concatenate([b[:, :2] + 0.5 * wh, wh], axis=1)


def cxcywh_to_xyxy(boxes_cxcywh) -> np.ndarray:
    """``(cx, cy, w, h)`` -> ``(x1, y1, x2, y2)``."""
    b = as_boxes(boxes_cxcywh, "boxes_cxcywh")
    half = 0.5 * b[:, 2:]
    return np.concatenate([b[:, :2] - half, b[:, :2] + half], axis=1)


def xyxy_to_xyah(boxes_xyxy) -> np.ndarray:
    """``(x1, y1, x2, y2)`` -> ``(cx, cy, w/h, h)``, the Kalman filter's measurement space.

    A box of zero height gets aspect 0 rather than a division by zero.
    """
    b = as_boxes(boxes_xyxy, "boxes_xyxy")
    w = b[:, 2] - b[:, 0]
    h = b[:, 3] - b[:, 1]
    a = np.divide(w, h, out=np.zeros_like(w), where=h > 0)
    return np.stack([b[:, 0] + 0.5 * w, b[:, 1] + 0.5 * h, a, h], axis=1)


def xyah_to_xyxy(boxes_xyah) -> np.ndarray:
    """``(cx, cy, w/h, h)`` -> ``(x1, y1, x2, y2)``."""
    b = as_boxes(boxes_xyah, "boxes_xyah")
    w = b[:, 2] * b[:, 3]
    h = b[:, 3]
    return np.stack([b[:, 0] - 0.5 * w, b[:, 1] - 0.5 * h, b[:, 0] + 0.5 * w, b[:, 1] + 0.5 * h], axis=1)


def box_area(boxes_xyxy, plus_one: bool = False) -> np.ndarray:
    """Area of each box, ``(N,)``; a box with negative extent has area 0.

    ``plus_one`` uses the pixel-inclusive convention ``(x2 - x1 + 1) * (y2 - y1 + 1)`` of the reference ByteTrack.
    """
    b = as_boxes(boxes_xyxy, "boxes_xyxy")
    one = 1.0 if plus_one else 0.0
    return np.clip(b[:, 2] - b[:, 0] + one, 0, None) * np.clip(b[:, 3] - b[:, 1] + one, 0, None)


def iou_matrix(boxes_a_xyxy, boxes_b_xyxy, plus_one: bool = False) -> np.ndarray:
    """IoU of every box in ``a`` (N, 4) with every box in ``b`` (M, 4): an ``(N, M)`` float64 array.

    Two degenerate boxes (union 0) have IoU 0. ``plus_one`` selects the +1 pixel convention.
    """
    a = as_boxes(boxes_a_xyxy, "boxes_a_xyxy")
    b = as_boxes(boxes_b_xyxy, "boxes_b_xyxy")
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    one = 1.0 if plus_one else 0.0
    iw = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]) + one  # (N, M)
    ih = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]) + one  # (N, M)
    inter = np.clip(iw, 0, None) * np.clip(ih, 0, None)
    union = box_area(a, plus_one)[:, None] + box_area(b, plus_one)[None, :] - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def iou_pairwise(boxes_a_xyxy, boxes_b_xyxy, plus_one: bool = False) -> np.ndarray:
    """IoU of ``a[i]`` with ``b[i]`` for equal-length ``(N, 4)`` arrays: ``(N,)``."""
    a = as_boxes(boxes_a_xyxy, "boxes_a_xyxy")
    b = as_boxes(boxes_b_xyxy, "boxes_b_xyxy")
    if a.shape != b.shape:
        raise ValueError(f"iou_pairwise: expected equal shapes, got {a.shape} and {b.shape}")
    one = 1.0 if plus_one else 0.0
    iw = np.clip(np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0]) + one, 0, None)
    ih = np.clip(np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1]) + one, 0, None)
    inter = iw * ih
    union = box_area(a, plus_one) + box_area(b, plus_one) - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def clip_boxes(boxes_xyxy, width: float, height: float) -> np.ndarray:
    """Clip boxes to the image ``[0, width] x [0, height]``."""
    b = as_boxes(boxes_xyxy, "boxes_xyxy").copy()
    b[:, 0::2] = np.clip(b[:, 0::2], 0, width)
    b[:, 1::2] = np.clip(b[:, 1::2], 0, height)
    return b


def box_centers(boxes_xyxy) -> np.ndarray:
    """Centre of each box, ``(N, 2)``."""
    b = as_boxes(boxes_xyxy, "boxes_xyxy")
    return 0.5 * (b[:, :2] + b[:, 2:])

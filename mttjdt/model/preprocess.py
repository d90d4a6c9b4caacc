"""A frame as the network reads it: normalised, resized by the input scale, padded (no torch: both engines use it).

:func:`normalize_resize_pad` does the work on the frame's own (H, W, C) layout in OpenCV -- normalise (per-channel
scalars), resize (float32 bilinear, half-pixel centres), pad with zeros (= the mean colour after normalisation) to
a multiple of the size divisor -- one pass each: ~3.5 ms for a 960x540 frame at x1.2 on this project's CPU, where
the same steps in torch on (C, H, W) took ~20 ms (the layout change of a strided uint8 view is the slow part). The
values equal torch's ``F.interpolate(normalised, mode="bilinear", align_corners=False)`` within 3e-4 (tested).
:func:`mttjdt.model.preprocess_frame` (torch) and :func:`mttjdt.deploy.onnx_backend.preprocess_frame_numpy` (ONNX
Runtime) wrap it.
"""

from __future__ import annotations

import cv2
import numpy as np

from mttjdt.model.postprocess import FrameMeta

__all__ = ["normalize_resize_pad"]


def normalize_resize_pad(image_rgb: np.ndarray, pixel_mean, pixel_std, size_divisor: int,
                         scale: float = 1.0) -> tuple[np.ndarray, FrameMeta]:
    """(H, W, 3) uint8 RGB -> ``(H', W', 3)`` float32 C-contiguous ``(pixel - mean) / std``, resized by ``scale``
    (``round(H * scale)`` x ``round(W * scale)``), zero-padded bottom/right to multiples of ``size_divisor``; and
    the :class:`FrameMeta` that maps boxes back to the frame's pixels. ValueError for anything but an
    (H, W, 3) uint8 image or a scale <= 0."""
    if not scale > 0:
        raise ValueError(f"preprocess_frame: expected a scale > 0, got {scale}")
    img = np.asarray(image_rgb)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"preprocess_frame: expected an (H, W, 3) uint8 RGB image, got {img.shape} {img.dtype}")
    h0, w0 = img.shape[:2]
    mean = tuple(float(m) for m in pixel_mean) + (0.0,)
    inv_std = tuple(1.0 / float(v) for v in pixel_std) + (0.0,)
    a = cv2.multiply(cv2.subtract(img.astype(np.float32), mean), inv_std)  # (H, W, 3) float32
    if scale != 1.0:
        nh, nw = max(1, round(h0 * scale)), max(1, round(w0 * scale))
        a = cv2.resize(a, (nw, nh), interpolation=cv2.INTER_LINEAR)  # (nh, nw, 3)
    h, w = a.shape[:2]
    ph, pw = (-h) % size_divisor, (-w) % size_divisor
    if ph or pw:
        a = cv2.copyMakeBorder(a, 0, ph, 0, pw, cv2.BORDER_CONSTANT, value=(0.0, 0.0, 0.0, 0.0))  # (h+ph, w+pw, 3)
    meta = FrameMeta(orig_height=h0, orig_width=w0, scale_x=w / w0, scale_y=h / h0, pad_bottom=ph, pad_right=pw)
    return np.ascontiguousarray(a, dtype=np.float32), meta

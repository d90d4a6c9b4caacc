"""Stable colours: one per track id, the same in every recording and every run (no state, no random numbers)."""

from __future__ import annotations

import colorsys

import numpy as np

#: Hue step between consecutive ids (the golden ratio conjugate spreads hues evenly for any number of ids).
HUE_STEP = 0.6180339887498949
TRACK_SATURATION = 0.85
TRACK_VALUE = 0.95


def id_color(track_id: int) -> tuple[int, int, int]:
    """RGB colour of a track id: hue ``(id * golden ratio) mod 1``, fixed saturation and value."""
    hue = (int(track_id) * HUE_STEP) % 1.0
    r, g, b = colorsys.hsv_to_rgb(hue, TRACK_SATURATION, TRACK_VALUE)
    return int(round(r * 255)), int(round(g * 255)), int(round(b * 255))


def id_colors(track_ids) -> np.ndarray:
    """``(N, 3)`` uint8 colours for ``(N,)`` ids."""
    ids = np.asarray(track_ids, dtype=np.int64).reshape(-1)
    if len(ids) == 0:
        return np.zeros((0, 3), dtype=np.uint8)
    return np.asarray([id_color(i) for i in ids], dtype=np.uint8)

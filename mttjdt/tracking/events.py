"""Tracker events as a table, for the viewer and the notebooks."""

from __future__ import annotations

from typing import Iterable

import numpy as np

from mttjdt.tracking.track import TrackEvent

__all__ = ["events_to_frame", "EVENT_COLUMNS"]

EVENT_COLUMNS = ("frame", "track_id", "kind", "score", "x1", "y1", "x2", "y2", "detail")


def events_to_frame(events: Iterable[TrackEvent]):
    """A ``pandas.DataFrame`` with one row per event and columns :data:`EVENT_COLUMNS` (empty events: no rows)."""
    import pandas as pd

    events = list(events)
    boxes = np.array([e.box_xyxy for e in events], dtype=np.float64).reshape(-1, 4)  # (E, 4)
    return pd.DataFrame({
        "frame": np.array([e.frame for e in events], dtype=np.int64),
        "track_id": np.array([e.track_id for e in events], dtype=np.int64),
        "kind": pd.Series([e.kind for e in events], dtype=object),
        "score": np.array([e.score for e in events], dtype=np.float64),
        "x1": boxes[:, 0], "y1": boxes[:, 1], "x2": boxes[:, 2], "y2": boxes[:, 3],
        "detail": pd.Series([e.detail for e in events], dtype=object),
    }, columns=list(EVENT_COLUMNS))

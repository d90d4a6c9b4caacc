"""Class by track, offline: every row of a track labelled with the class its whole life voted for.

Online, ChainingX's ``class_vote`` reports at each frame the class with the largest summed detection score *so far*,
so a track's first frames carry whatever its first detections said. When the whole run is written at the end (a
result file), the vote can use the track's whole life: :func:`relabel_by_track` sums each track's row scores per
class over all its rows and gives every row the winner (a tie goes to the class seen first). Numpy only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["relabel_by_track"]


def relabel_by_track(ids: np.ndarray, classes: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """The class of each row ``(M,)`` after the vote of its track (rows of one ``ids`` value): the class whose rows
    sum the largest ``scores``; a tie goes to the class that appears first among the track's rows."""
    ids = np.asarray(ids).reshape(-1)
    classes = np.asarray(classes).reshape(-1).astype(np.int64)
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    if not len(ids) == len(classes) == len(scores):
        raise ValueError(f"ids, classes, scores: expected one length, got {len(ids)}, {len(classes)}, {len(scores)}")
    if len(ids) == 0:
        return classes.copy()
    tid, t_inv = np.unique(ids, return_inverse=True)  # (T,), (M,)
    cls, c_inv = np.unique(classes, return_inverse=True)  # (C,), (M,)
    votes = np.zeros((len(tid), len(cls)))  # (T, C)
    np.add.at(votes, (t_inv, c_inv), scores)
    first = np.full((len(tid), len(cls)), len(ids))  # (T, C) the first row of each (track, class)
    np.minimum.at(first, (t_inv, c_inv), np.arange(len(ids)))
    best = votes.max(axis=1, keepdims=True)
    tied = np.where(votes == best, first, len(ids) + 1)  # among the maxima, the earliest seen
    return cls[np.argmin(tied, axis=1)][t_inv]

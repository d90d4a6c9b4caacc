"""Track states, per-frame results and events, and the per-tracker id counter.

State machine of one track (``TrackState``)::

    (new detection) --born--> TENTATIVE --matched in the confirmation stage--> TRACKED
    TENTATIVE --not matched next frame--> REMOVED
    TRACKED --matched--> TRACKED            TRACKED --no match in either stage--> LOST
    LOST --matched (first stage)--> TRACKED ("refound")
    LOST --unmatched for more than the buffer--> REMOVED
    TRACKED/LOST --duplicate of a longer track (IoU > 0.85)--> dropped (REMOVED)

On the very first frame every new track is born TRACKED (there is nothing to confirm it against), as in ByteTrack.
Quirk of the reference, kept when ``TrackerConfig.keep_removed_one_frame`` (the ``bytetrack`` preset): a lost
track that times out at frame t is still offered to the first association of frame t+1 and can be re-found there
(event "refound", detail "after removal"); if it then gets lost again it is dropped at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from typing import NamedTuple

import numpy as np

__all__ = ["TrackState", "TrackEvent", "FrameTracks", "IdCounter", "EVENT_KINDS"]


class TrackState(IntEnum):
    TENTATIVE = 0
    TRACKED = 1
    LOST = 2
    REMOVED = 3


#: Event kinds, in the order they can happen to a track within a frame.
EVENT_KINDS = ("born", "matched", "recovered_low", "chain_linked", "refound", "lost", "removed")


class TrackEvent(NamedTuple):
    """Something that happened to one track in one frame.

    ``kind``: "born" (a new id; detail "tentative" or "confirmed" on the first frame), "matched" (first-stage match
    with a high-score detection, or detail "confirmed" for a tentative track matched in the confirmation stage),
    "recovered_low" (second-stage match with a low-score detection), "chain_linked" (a first- or second-stage match
    decided by the chain: IoU of the Kalman prediction alone would not have made it, because that pair's Kalman-only
    cost is over the stage's limit or the track or the detection has a candidate with a higher Kalman IoU), "refound" (a lost track matched again), "lost", "removed".
    ``box_xyxy`` is the detection box for matches and births, the track's last state box otherwise.
    Immutable (a named tuple: cheap to build, one per track and frame).
    """

    frame: int
    track_id: int
    kind: str
    score: float
    box_xyxy: np.ndarray  # (4,)
    detail: str = ""


@dataclass(frozen=True)
class FrameTracks:
    """The output tracks of one frame (K of them): ids, Kalman posterior boxes, scores and classes, plus events."""

    frame: int
    ids: np.ndarray  # (K,) int64
    boxes_xyxy: np.ndarray  # (K, 4)
    scores: np.ndarray  # (K,) score of the detection each track was matched to this frame
    classes: np.ndarray  # (K,) int64
    events: list[TrackEvent] = field(default_factory=list)
    #: (2, 3) the camera's motion from the previous frame to this one (previous pixels -> these), as given to the
    #: tracker or read off the chain (``chain_mode="motion"`` with paired boxes: the links of the confirmed and lost
    #: tracks matched at t-1, :func:`~mttjdt.tracking.chain_motion.chain_camera_motion`'s fit); None when unknown.
    camera_affine: np.ndarray | None = None
    #: (K,) int64: for every output track, the row of this frame's input detections it was matched to or born from
    #: (-1 for none), so a caller can carry its own per-detection data (masks, embeddings, labels) to the tracks.
    det_index: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ids)


class IdCounter:
    """Hands out track ids 1, 2, 3, ... for one tracker instance (never shared between trackers)."""

    def __init__(self, start: int = 1):
        self._start = start
        self._next = start

    def take(self, n: int) -> np.ndarray:
        """``n`` fresh consecutive ids, (n,) int64."""
        ids = np.arange(self._next, self._next + n, dtype=np.int64)
        self._next += n
        return ids

    def reset(self) -> None:
        self._next = self._start

    @property
    def issued(self) -> int:
        """How many ids were handed out so far."""
        return self._next - self._start

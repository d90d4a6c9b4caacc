"""Online multi-object tracking (numpy/scipy only): ChainingX = ByteTrack's association + CTracker's chaining.

Public API::

    from mttjdt.tracking import TrackerConfig, preset, ChainingXTracker, FrameTracks, TrackEvent, events_to_frame
    tracker = ChainingXTracker(preset("mttjdt"), frame_rate=30)
    out = tracker.update(boxes_xyxy, scores, classes, prev_boxes_xyxy)   # -> FrameTracks

Modules: ``config`` (presets), ``kalman`` (vectorised filter), ``iou`` (dense/sparse IoU), ``assignment``
(cost-limited optimal assignment per connected component), ``track`` (states, events), ``chainingx`` (the tracker),
``chain_motion`` (the camera motion read off the chain, ``chain_mode="motion"``), ``events`` (events as a
DataFrame), ``synth`` (synthetic sequences for tests, benchmarks and ablations), ``bench_camera`` (ChainingX vs
ByteTrack under real camera motion, ``mttjdt bench tracker --camera-motion``).
"""

from mttjdt.tracking.assignment import assign_dense, assign_sparse
from mttjdt.tracking.chainingx import ChainingXTracker
from mttjdt.tracking.config import CHAIN_MODES, PRESETS, TrackerConfig, preset
from mttjdt.tracking.events import events_to_frame
from mttjdt.tracking.kalman import KalmanFilter
from mttjdt.tracking.track import EVENT_KINDS, FrameTracks, IdCounter, TrackEvent, TrackState

__all__ = [
    "TrackerConfig", "preset", "PRESETS", "CHAIN_MODES", "ChainingXTracker", "FrameTracks", "TrackEvent",
    "TrackState", "EVENT_KINDS", "IdCounter", "events_to_frame", "KalmanFilter", "assign_dense", "assign_sparse",
]

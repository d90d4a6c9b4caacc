"""Online multi-object tracking (numpy/scipy only): ChainingX = ByteTrack's association + CTracker's chaining.

Public API::

    from mttjdt.tracking import TrackerConfig, preset, ChainingXTracker, FrameTracks, TrackEvent, events_to_frame
    tracker = ChainingXTracker()                      # the shipped `mttjdt` preset; ChainingXTracker(preset("bytetrack"))
    out = tracker.update(boxes_xyxy, scores, classes, prev_boxes_xyxy)   # -> FrameTracks (ids, boxes, det_index, ...)

Modules: ``config`` (presets), ``kalman`` (vectorised filter), ``iou`` (dense/sparse IoU), ``assignment``
(cost-limited optimal assignment per connected component), ``track`` (states, events), ``chainingx`` (the tracker),
``chain_motion`` (the camera motion read off the chain, ``chain_mode="motion"``), ``box_motion`` (the camera motion
read off plain boxes, ``detection_motion``), ``frame_motion`` (read off the pixels: sparse optical flow),
``camera_sources`` (which of those a sequence uses, ``track-dets --camera-motion``), ``events`` (events as a
DataFrame).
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

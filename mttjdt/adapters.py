"""ChainingX behind the detectors people already run: supervision's ``Detections`` and ultralytics' ``Results``.

Duck-typed: neither package is imported or required here; an object is read by the attributes those libraries give
it (``sv.Detections``: ``xyxy`` (N, 4), ``confidence`` (N,), ``class_id`` (N,), ``tracker_id``; an ultralytics
``Results``: ``boxes.xyxy``, ``boxes.conf``, ``boxes.cls``, torch tensors or numpy arrays). Boxes are absolute-pixel
``xyxy`` in both, as ChainingX takes them.

    import supervision as sv
    from mttjdt import ChainingXTracker
    from mttjdt.adapters import track_detections

    tracker = ChainingXTracker()
    for frame in frames:
        detections = sv.Detections.from_ultralytics(model(frame)[0])
        tracked = track_detections(tracker, detections)   # an sv.Detections: the tracked rows, tracker_id set

``track_detections`` returns the same type it was given: for ``sv.Detections`` the input rows that became tracks
(indexed by the tracker's ``det_index``, so masks and any ``data`` travel with them), ``tracker_id`` set and ``xyxy``
the tracker's boxes, as supervision's own ByteTrack returns them; for an ultralytics ``Results`` the input rows with
their boxes replaced by ``(K, 7)`` rows ``x1 y1 x2 y2 id conf cls`` (``Results.update(boxes=...)``, as its own
trackers do: ``.boxes.id`` then holds the identities); anything else as plain arrays (:class:`TrackedBoxes`). The tracker's camera-motion estimate from the boxes (``detection_motion``) works on these
plain detections as on any other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mttjdt.errors import InputError

__all__ = ["boxes_of", "track_detections", "TrackedBoxes"]


def _array(x, name: str, shape_tail: tuple[int, ...] = ()) -> np.ndarray:
    """A numpy array of ``x`` (a torch tensor on any device, a list or an array)."""
    if hasattr(x, "detach"):  # torch.Tensor
        x = x.detach().cpu().numpy()
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail:
        raise InputError(f"{name}: expected shape (N{''.join(f', {s}' for s in shape_tail)}), got {a.shape}")
    return a


def boxes_of(detections) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(boxes_xyxy (N, 4), scores (N,), classes (N,) int)`` of an ``sv.Detections``, an ultralytics ``Results``
    (or its ``.boxes``), or anything with those attributes. Missing scores count 1.0, missing classes -1."""
    if hasattr(detections, "boxes") and hasattr(detections.boxes, "xyxy"):  # ultralytics Results
        detections = detections.boxes
    if hasattr(detections, "xyxy") and hasattr(detections, "conf"):  # ultralytics Boxes
        xyxy, conf, cls = detections.xyxy, detections.conf, getattr(detections, "cls", None)
    elif hasattr(detections, "xyxy"):  # supervision Detections
        xyxy, conf, cls = detections.xyxy, detections.confidence, getattr(detections, "class_id", None)
    else:
        raise InputError(f"expected an sv.Detections or an ultralytics Results (with .xyxy boxes), got "
                         f"{type(detections).__name__}")
    boxes = _array(xyxy, "xyxy", (4,)).reshape(-1, 4)  # (N, 4)
    n = len(boxes)
    scores = np.ones(n) if conf is None else _array(conf, "confidence").reshape(n)
    classes = np.full(n, -1, np.int64) if cls is None else _array(cls, "class_id").reshape(n).astype(np.int64)
    return boxes, scores, classes


@dataclass(frozen=True)
class TrackedBoxes:
    """The tracks of one frame as plain arrays (for inputs that are not an ``sv.Detections``)."""

    xyxy: np.ndarray  # (K, 4)
    confidence: np.ndarray  # (K,)
    class_id: np.ndarray  # (K,) int
    tracker_id: np.ndarray  # (K,) int
    det_index: np.ndarray  # (K,) int: the input row of each track (-1: none)

    def __len__(self) -> int:
        return len(self.tracker_id)


def track_detections(tracker, detections):
    """Advance ``tracker`` (a :class:`~mttjdt.tracking.ChainingXTracker`) by one frame of ``detections`` and return
    the tracks in the caller's type (module doc)."""
    boxes, scores, classes = boxes_of(detections)
    out = tracker.update(boxes, scores, classes)
    idx = out.det_index if out.det_index is not None else np.full(len(out), -1, np.int64)
    is_supervision = hasattr(detections, "xyxy") and hasattr(detections, "tracker_id") and hasattr(
        detections, "__getitem__")
    if is_supervision and (idx >= 0).all():
        rows = detections[idx]  # the input rows, in the tracks' order (masks and data come along)
        rows.xyxy = np.asarray(out.boxes_xyxy, dtype=np.float32).reshape(-1, 4)
        rows.tracker_id = out.ids.astype(int)
        return rows
    is_ultralytics = hasattr(detections, "boxes") and hasattr(detections, "update") and hasattr(
        getattr(detections.boxes, "data", None), "new_tensor")
    if is_ultralytics and (idx >= 0).all():
        # as ultralytics' own trackers return them: the input rows, boxes (K, 7) = x1 y1 x2 y2 id conf cls
        rows = detections[idx.tolist()]
        table = np.column_stack([out.boxes_xyxy, out.ids, out.scores, classes[idx]]).reshape(-1, 7)  # (K, 7)
        rows.update(boxes=detections.boxes.data.new_tensor(table))
        return rows
    return TrackedBoxes(xyxy=out.boxes_xyxy, confidence=out.scores, class_id=out.classes, tracker_id=out.ids,
                        det_index=idx)

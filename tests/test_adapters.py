"""Adapters for supervision's Detections and ultralytics' Results: duck-typed, tested on objects with their
attributes and, where installed, on the real supervision (``pip install --no-deps supervision pydeprecate``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from mttjdt import ChainingXTracker
from mttjdt.adapters import TrackedBoxes, boxes_of, track_detections
from mttjdt.errors import InputError


@dataclass
class FakeDetections:  # the attributes and indexing of supervision.Detections
    xyxy: np.ndarray
    confidence: np.ndarray | None = None
    class_id: np.ndarray | None = None
    tracker_id: np.ndarray | None = None
    data: dict = field(default_factory=dict)

    def __getitem__(self, idx):
        return FakeDetections(self.xyxy[idx], None if self.confidence is None else self.confidence[idx],
                              None if self.class_id is None else self.class_id[idx], None,
                              {k: v[idx] for k, v in self.data.items()})


class FakeTensor:  # what .detach().cpu().numpy() gives back
    def __init__(self, a):
        self.a = np.asarray(a)

    def detach(self):
        return self

    def cpu(self):
        return self

    def numpy(self):
        return self.a


class FakeBoxes:
    def __init__(self, xyxy, conf, cls):
        self.xyxy, self.conf, self.cls = FakeTensor(xyxy), FakeTensor(conf), FakeTensor(cls)


class FakeResults:  # ultralytics Results: .boxes
    def __init__(self, xyxy, conf, cls):
        self.boxes = FakeBoxes(xyxy, conf, cls)


class FakeData(np.ndarray):  # a torch tensor's new_tensor, on numpy
    def new_tensor(self, a):
        return np.asarray(a).view(FakeData)


class FakeUltraBoxes:
    def __init__(self, data):
        self.data = np.asarray(data, np.float64).view(FakeData)  # (N, 6): xyxy conf cls, or (N, 7) with id

    xyxy = property(lambda self: self.data[:, :4])
    conf = property(lambda self: self.data[:, -2])
    cls = property(lambda self: self.data[:, -1])
    id = property(lambda self: self.data[:, 4] if self.data.shape[1] == 7 else None)


class FakeUltraResults:  # indexing and update(boxes=...) as ultralytics.engine.results.Results has them
    def __init__(self, data):
        self.boxes = FakeUltraBoxes(data)

    def __getitem__(self, idx):
        return FakeUltraResults(np.asarray(self.boxes.data)[idx])

    def update(self, boxes=None):
        self.boxes = FakeUltraBoxes(boxes)


def _frames(n=6, k=4):
    start = np.array([[50.0 + 90 * i, 60.0 + 40 * i] for i in range(k)])
    for t in range(n):
        c = start + 5.0 * t
        yield np.concatenate([c - 12, c + 12], 1), np.linspace(0.95, 0.8, k), np.arange(k) % 3


def test_supervision_detections_in_tracked_detections_out_with_their_data():
    tracker = ChainingXTracker()
    ids = set()
    for t, (xyxy, conf, cls) in enumerate(_frames()):
        order = np.random.default_rng(t).permutation(len(xyxy))
        det = FakeDetections(xyxy[order], conf[order], cls[order], data={"name": np.array(list("abcd"))[order]})
        out = track_detections(tracker, det)
        assert isinstance(out, FakeDetections) and len(out.tracker_id) == len(out.xyxy)
        # each track keeps its own detection's data: the name of object i is "abcd"[i], class i % 3
        for name, c, box in zip(out.data["name"], out.class_id, out.xyxy):
            i = "abcd".index(name)
            assert c == i % 3
            np.testing.assert_allclose(box, xyxy[i], atol=2.0)
        ids |= set(out.tracker_id.tolist())
    assert len(ids) == 4  # four objects, four identities over the six frames


def test_ultralytics_results_in_plain_arrays_out():
    tracker = ChainingXTracker()
    for xyxy, conf, cls in _frames():
        out = track_detections(tracker, FakeResults(xyxy, conf, cls.astype(float)))
    assert isinstance(out, TrackedBoxes) and len(out) == 4
    np.testing.assert_array_equal(np.sort(out.det_index), np.arange(4))
    np.testing.assert_array_equal(out.class_id, cls[out.det_index])


def test_boxes_of_reads_both_and_rejects_anything_else():
    b, s, c = boxes_of(FakeDetections(np.zeros((0, 4))))
    assert b.shape == (0, 4) and s.shape == (0,) and c.shape == (0,)
    b, s, c = boxes_of(FakeDetections(np.array([[1.0, 2, 3, 4]])))  # no scores, no classes
    assert s.tolist() == [1.0] and c.tolist() == [-1]
    with pytest.raises(InputError, match="expected an sv.Detections"):
        boxes_of(object())
    with pytest.raises(InputError, match=r"expected shape \(N, 4\)"):
        boxes_of(FakeDetections(np.zeros((3, 5))))


def test_with_the_real_supervision_where_installed():
    sv = pytest.importorskip("supervision", reason="supervision not installed (pip install --no-deps supervision "
                                                   "pydeprecate)")
    tracker = ChainingXTracker()
    for xyxy, conf, cls in _frames():
        det = sv.Detections(xyxy=xyxy.astype(np.float32), confidence=conf, class_id=cls)
        out = track_detections(tracker, det)
    assert isinstance(out, sv.Detections) and len(out) == 4 and len(set(out.tracker_id.tolist())) == 4


def test_ultralytics_results_come_back_as_results_with_ids():
    tracker = ChainingXTracker()
    for xyxy, conf, cls in _frames():
        out = track_detections(tracker, FakeUltraResults(np.column_stack([xyxy, conf, cls])))
    assert isinstance(out, FakeUltraResults) and out.boxes.data.shape == (4, 7)
    assert len(set(out.boxes.id.tolist())) == 4
    # each row: the tracker's box of its object, with that object's class
    for row in np.asarray(out.boxes.data):
        i = int(np.argmin(np.abs(xyxy - row[:4]).sum(axis=1)))
        assert np.abs(xyxy[i] - row[:4]).max() < 2.0 and row[6] == cls[i]

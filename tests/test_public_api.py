"""The top-level API: the public names import from ``mttjdt`` itself, cheaply, and the bare tracker is the shipped
preset."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mttjdt


def test_the_public_names_import_from_the_top_level_and_are_the_same_objects():
    from mttjdt.data.detections import read_detections
    from mttjdt.eval import evaluate
    from mttjdt.model import load_checkpoint
    from mttjdt.tracking import ChainingXTracker, TrackerConfig, preset

    assert mttjdt.ChainingXTracker is ChainingXTracker and mttjdt.preset is preset
    assert mttjdt.TrackerConfig is TrackerConfig and mttjdt.evaluate is evaluate
    assert mttjdt.read_detections is read_detections and mttjdt.load_checkpoint is load_checkpoint
    for name in mttjdt.__all__:
        assert getattr(mttjdt, name) is not None, name
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        mttjdt.nope  # noqa: B018
    assert (Path(mttjdt.__file__).parent / "py.typed").is_file()


def test_import_mttjdt_pulls_in_no_heavy_library():
    code = ("import sys, mttjdt; from mttjdt import ChainingXTracker; "
            "print(sorted(m for m in ('torch', 'cv2', 'rerun', 'pandas', 'onnxruntime') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_a_bare_tracker_is_the_shipped_preset_and_tracks_like_it():
    assert mttjdt.ChainingXTracker().cfg == mttjdt.preset("mttjdt")
    rng = np.random.default_rng(0)
    boxes = rng.uniform(0, 500, (6, 2))
    boxes = np.concatenate([boxes, boxes + 30], 1)
    a, b = mttjdt.ChainingXTracker(), mttjdt.ChainingXTracker(mttjdt.preset("mttjdt"))
    for t in range(5):
        moved = boxes + 3.0 * t
        oa, ob = a.update(moved, np.full(6, 0.9), np.ones(6, np.int64)), b.update(moved, np.full(6, 0.9),
                                                                                  np.ones(6, np.int64))
        np.testing.assert_array_equal(oa.ids, ob.ids)
        np.testing.assert_array_equal(oa.boxes_xyxy, ob.boxes_xyxy)


def test_every_output_track_names_the_input_detection_it_came_from():
    """Shuffled detections of 5 walking objects, a false one in frame 3: each output track's det_index points at the
    input row that is its object's box this frame; tracks born this frame point at their birth row."""
    tr = mttjdt.ChainingXTracker()
    rng = np.random.default_rng(1)
    start = rng.uniform(50, 800, (5, 2))
    owner = {}  # track id -> object
    for t in range(1, 8):
        c = start + 4.0 * t
        boxes = np.concatenate([c - 10, c + 10], 1)  # (5, 4)
        objects = np.arange(5)
        if t == 3:
            boxes = np.concatenate([boxes, [[900.0, 900.0, 920.0, 920.0]]])
            objects = np.append(objects, -1)
        perm = rng.permutation(len(boxes))
        out = tr.update(boxes[perm], np.full(len(perm), 0.9), np.ones(len(perm), np.int64))
        assert out.det_index is not None and len(out.det_index) == len(out)
        assert (out.det_index >= 0).all()
        for tid, j in zip(out.ids.tolist(), out.det_index.tolist()):
            obj = int(objects[perm[j]])
            np.testing.assert_allclose(out.boxes_xyxy[out.ids == tid][0], boxes[perm[j]], atol=2.0)
            assert owner.setdefault(tid, obj) == obj  # one object per track id, always the same
    assert sorted(owner.values())[-5:] == [0, 1, 2, 3, 4]
    empty = tr.update(np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64))
    assert len(empty.det_index) == 0 and empty.det_index.dtype == np.int64

"""The bytetrack preset reproduces the reference ByteTrack (ifzhang/ByteTrack, yolox/tracker) frame by frame.

The fixture holds generated detections and the reference's output on them (recorded once by running the reference
outside this repository, with cython_bbox replaced by the same +1-pixel IoU in numpy): five sequences with crossings,
camera jerks, occlusions longer and shorter than the buffer, low-score detections, empty frames, NMS near-copies
(for the duplicate rule), a 15 fps one in MOT20 mode (no score fusion) and other thresholds.
"""

from pathlib import Path

import numpy as np
import pytest

from mttjdt.tracking import ChainingXTracker, preset

FIXTURE = Path(__file__).parent / "fixtures" / "bytetrack_reference.npz"
DATA = np.load(FIXTURE)
NAMES = sorted({k.split("__")[0] for k in DATA.files})


def _run(name, tracker=None):
    dets = DATA[f"{name}__dets"].astype(np.float64)  # (M, 6) frame, x1, y1, x2, y2, score
    th, buf, mt, mot20, fr, nf = DATA[f"{name}__args"]
    cfg = preset("bytetrack", high_score_thresh=float(th), new_track_thresh=float(th) + 0.1, track_buffer=int(buf),
                 match_thresh=float(mt), fuse_score=not bool(mot20))
    tracker = tracker or ChainingXTracker(cfg, frame_rate=float(fr))
    outs, events = [], []
    for t in range(1, int(nf) + 1):
        d = dets[dets[:, 0] == t]
        outs.append(tracker.update(d[:, 1:5], d[:, 5]))
        events.extend(outs[-1].events)
    return outs, events


@pytest.mark.parametrize("name", NAMES)
def test_bytetrack_preset_equals_reference_frame_by_frame(name):
    ref = DATA[f"{name}__out"]  # (Q, 7) frame, id, x1, y1, x2, y2, score
    outs, _ = _run(name)
    assert len(outs) == int(DATA[f"{name}__args"][5])
    for out in outs:
        r = ref[ref[:, 0] == out.frame]
        r = r[np.argsort(r[:, 1])]
        srt = np.argsort(out.ids)
        assert out.ids[srt].tolist() == r[:, 1].astype(int).tolist(), f"{name} frame {out.frame}: ids differ"
        np.testing.assert_allclose(out.boxes_xyxy[srt], r[:, 2:6], atol=1e-6, rtol=0)
        np.testing.assert_array_equal(out.scores[srt], r[:, 6])


def test_fixture_exercises_the_reference_quirks():
    """The sequences are non-trivial: every rule of the reference's state machine fires somewhere."""
    kinds = {}
    for name in NAMES:
        for e in _run(name)[1]:
            kinds[(e.kind, e.detail)] = kinds.get((e.kind, e.detail), 0) + 1
    for key in [("recovered_low", "stage 2"), ("refound", "was lost"), ("refound", "after removal"),
                ("removed", "tentative, not confirmed"), ("removed", "lost longer than the buffer"),
                ("removed", "duplicate of a longer track"), ("matched", "confirmed (stage 3)"), ("lost", "")]:
        assert kinds.get(key, 0) >= 1, f"fixture never triggers {key}"


def test_reset_replays_identically():
    name = NAMES[0]
    outs1, _ = _run(name)
    th, buf, mt, mot20, fr, nf = DATA[f"{name}__args"]
    cfg = preset("bytetrack", high_score_thresh=float(th), new_track_thresh=float(th) + 0.1, track_buffer=int(buf),
                 match_thresh=float(mt), fuse_score=not bool(mot20))
    tr = ChainingXTracker(cfg, frame_rate=float(fr))
    _run(name, tr)
    tr.reset()
    outs2, _ = _run(name, tr)
    for a, b in zip(outs1, outs2):
        assert a.frame == b.frame
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_array_equal(a.boxes_xyxy, b.boxes_xyxy)


def _reference():
    """The reference's BYTETracker when $MTTJDT_BYTETRACK_REF names a folder holding its yolox/ package."""
    import os
    import sys

    path = os.environ.get("MTTJDT_BYTETRACK_REF")
    if not path:
        pytest.skip("set MTTJDT_BYTETRACK_REF to a folder with the reference's yolox/tracker to run it live")
    pytest.importorskip("lap")
    sys.path.insert(0, path)
    from yolox.tracker.basetrack import BaseTrack
    from yolox.tracker.byte_tracker import BYTETracker

    return BYTETracker, BaseTrack


@pytest.mark.parametrize("seed", range(4))
def test_bytetrack_preset_equals_live_reference_on_fresh_sequences(seed):
    import types

    from mttjdt.data.synth_detections import synth_sequence

    BYTETracker, BaseTrack = _reference()
    seq = synth_sequence(num_frames=50, num_objects=25, seed=1000 + seed, p_low=0.25, fp_per_frame=2.0,
                         p_occlusion_start=0.03, crossing_pairs=5)
    BaseTrack._count = 0
    ref = BYTETracker(types.SimpleNamespace(track_thresh=0.5, track_buffer=30, match_thresh=0.8, mot20=False))
    ours = ChainingXTracker(preset("bytetrack"))
    for f in seq.frames:
        online = ref.update(np.concatenate([f.boxes_xyxy, f.scores[:, None]], 1), (1080, 1920), (1080, 1920))
        out = ours.update(f.boxes_xyxy, f.scores)
        r_ids = np.array([s.track_id for s in online], dtype=np.int64)
        r_boxes = np.array([s.tlbr for s in online]).reshape(-1, 4)  # (K, 4)
        a, b = np.argsort(out.ids), np.argsort(r_ids)
        assert out.ids[a].tolist() == r_ids[b].tolist()
        np.testing.assert_allclose(out.boxes_xyxy[a], r_boxes[b], atol=1e-6, rtol=0)

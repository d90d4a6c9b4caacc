"""Hand-built scenarios: occlusion vs buffer, low-score recovery, false positives, crossings, empty frames, scale."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mttjdt.config import apply_overrides
from mttjdt.errors import InputError
from mttjdt.tracking import (CHAIN_MODES, ChainingXTracker, FrameTracks, TrackerConfig, events_to_frame, preset)

GMC = Path("/work/shared/data/visdrone-camera-motion/GMC-uav0000249_00001_v.txt")


def box(x, y, w=30.0, h=30.0):
    return [x, y, x + w, y + h]


def run(tracker, frames):
    """frames: list of (boxes, scores) or (boxes, scores, classes, prev); returns the FrameTracks per frame."""
    outs = []
    for f in frames:
        boxes, scores = np.asarray(f[0], float).reshape(-1, 4), np.asarray(f[1], float)
        classes = f[2] if len(f) > 2 else None
        prev = f[3] if len(f) > 3 else None
        outs.append(tracker.update(boxes, scores, classes, prev))
    return outs


def walking(n, x0=100.0, v=3.0, y=100.0, score=0.9):
    return [([box(x0 + v * t, y)], [score]) for t in range(n)]


def ids_of(outs):
    return [o.ids.tolist() for o in outs]


@pytest.mark.parametrize("gap, same_id", [(3, True), (10, True), (11, False), (20, False)])
def test_occlusion_shorter_than_buffer_keeps_id_longer_gets_new(gap, same_id):
    cfg = preset("mttjdt", track_buffer=10)  # buffer 10 frames at 30 fps (the paper's)
    frames = walking(10) + [([], [])] * gap
    frames += [([box(100 + 3.0 * (10 + gap + k), 100)], [0.9]) for k in range(5)]
    outs = run(ChainingXTracker(cfg), frames)
    assert all(o.ids.tolist() == [] for o in outs[10:10 + gap])  # a lost track is not output
    after = {i for o in outs[10 + gap:] for i in o.ids.tolist()}
    assert (after == {1}) is same_id
    kinds = [e.kind for o in outs for e in o.events if e.track_id == 1]
    assert "lost" in kinds
    assert ("refound" in kinds) is same_id
    if not same_id:
        assert "removed" in kinds


def test_buffer_scales_with_frame_rate():
    frames = walking(10) + [([], [])] * 15 + [([box(100 + 3.0 * 25, 100)], [0.9])] * 3
    cfg = preset("mttjdt", track_buffer=10)
    assert {i for o in run(ChainingXTracker(cfg, frame_rate=30), frames)[25:] for i in o.ids} != {1}
    assert {i for o in run(ChainingXTracker(cfg, frame_rate=60), frames)[25:] for i in o.ids} == {1}


def test_low_score_detection_recovers_a_track_but_never_starts_one():
    cfg = preset("mttjdt")  # high > 0.3, low in (0.1, 0.3)
    frames = walking(6) + [([box(100 + 3.0 * t, 100)], [0.2]) for t in range(6, 12)]
    outs = run(ChainingXTracker(cfg), frames)
    assert ids_of(outs[6:]) == [[1]] * 6
    assert [e.kind for o in outs[6:] for e in o.events] == ["recovered_low"] * 6
    # Only low-score detections: no track, ever, and no id consumed.
    tr = ChainingXTracker(cfg)
    outs = run(tr, [([box(100 + 3.0 * t, 100)], [0.25]) for t in range(10)])
    assert all(len(o) == 0 and o.events == [] for o in outs)
    assert tr.num_live_tracks == 0
    # At or below the low threshold a detection is ignored even for recovery.
    outs = run(ChainingXTracker(cfg), walking(6) + [([box(118, 100)], [0.1])])
    assert outs[-1].ids.tolist() == []


def test_one_frame_false_positive_never_becomes_an_output_track():
    frames = walking(5)
    frames[2] = ([box(106, 100), box(500, 500)], [0.9, 0.95])  # FP in frame 3 only
    outs = run(ChainingXTracker(preset("mttjdt", report_new_min_score=None)), frames)  # births unreported
    assert {i for o in outs for i in o.ids.tolist()} == {1}
    fp = [e for o in outs for e in o.events if e.track_id == 2]
    assert [(e.frame, e.kind, e.detail) for e in fp] == [(3, "born", "tentative"),
                                                        (4, "removed", "tentative, not confirmed")]


def test_two_frame_object_is_confirmed_and_output():
    frames = [([], [])] + [([box(100 + 3.0 * t, 100)], [0.9]) for t in range(3)]
    outs = run(ChainingXTracker(preset("mttjdt", report_new_min_score=None)), frames)
    assert ids_of(outs) == [[], [], [1], [1]]  # reported from its second frame (the preset reports it at birth)


@pytest.mark.parametrize("score, reported_at_birth", [(0.9, True), (0.8, True), (0.79, False)])
def test_report_new_min_score_reports_a_confident_birth_in_its_first_frame(score, reported_at_birth):
    """Born in frame 2 (tentative): reported there only when its score reaches report_new_min_score, with the id
    it keeps once confirmed; from frame 3 on it is reported either way."""
    frames = [([], [])] + [([box(100 + 3.0 * t, 100)], [score]) for t in range(3)]
    outs = run(ChainingXTracker(preset("mttjdt", report_new_min_score=0.8)), frames)
    assert ids_of(outs) == [[], [1] if reported_at_birth else [], [1], [1]]
    if reported_at_birth:  # the box reported is the detection's (the state as initiated)
        np.testing.assert_allclose(outs[1].boxes_xyxy, [box(100, 100)])
    assert ids_of(run(ChainingXTracker(preset("mttjdt", report_new_min_score=None)), frames)) == [[], [], [1], [1]]


def test_report_new_min_score_a_false_positive_is_reported_once_then_removed():
    frames = walking(5)
    frames[2] = ([box(106, 100), box(500, 500)], [0.9, 0.95])  # FP in frame 3 only, scoring above 0.8
    outs = run(ChainingXTracker(preset("mttjdt", report_new_min_score=0.8)), frames)
    assert ids_of(outs) == [[1], [1], [1, 2], [1], [1]]
    frames[2] = ([box(106, 100), box(500, 500)], [0.9, 0.75])  # below it: never reported
    assert ids_of(run(ChainingXTracker(preset("mttjdt", report_new_min_score=0.8)), frames)) == [[1]] * 5
    with pytest.raises(ValueError, match="report_new_min_score"):
        TrackerConfig(report_new_min_score=1.5)


def _reappears(gap, shift, rate, size=20.0):
    """A still object (20 px box at x=100) detected in frames 1-5, missed for ``gap`` frames, then detected again
    ``shift`` px to the right (it moved while hidden); no paired boxes. Returns the ids reported per frame."""
    frames = [([box(100, 100, size, size)], [0.9]) for _ in range(5)] + [([], [])] * gap
    frames += [([box(100 + shift, 100, size, size)], [0.9]) for _ in range(2)]
    return ids_of(run(ChainingXTracker(preset("mttjdt", refind_buffer_rate=rate)), frames))


@pytest.mark.parametrize("gap, rate, same_id", [
    # 20 px shift of a 20 px box (+1 px convention): plain IoU 0.02 (cost 1 - IoU x 0.9 > 0.8): a new id
    (13, 0.0, False),
    # 13 frames missed: e = min(0.3, 0.05 x 13) = 0.3, boxes 33 px, IoU 13*33 / (2*33*33 - 13*33) = 0.245: re-found
    (13, 0.05, True),
    # 3 frames missed: e = 0.05 x 3 = 0.15, boxes 27 px, IoU 7*27 / (2*27*27 - 7*27) = 0.149 (cost 0.87): a new id
    (3, 0.05, False),
])
def test_refind_buffer_re_finds_a_lost_track_that_moved_while_hidden(gap, rate, same_id):
    ids = _reappears(gap, 20.0, rate)
    assert ids[:5] == [[1]] * 5 and ids[5:5 + gap] == [[]] * gap
    assert ids[-1] == ([1] if same_id else [2])


def test_refind_buffer_takes_only_detections_no_track_wanted():
    """A, tracked throughout, and B beside it, lost after frame 5; when only A's detection is left, A keeps it (the
    buffered stage runs after the first one) and B is not re-found on it."""
    a, b = box(100, 100, 20, 20), box(125, 100, 20, 20)
    frames = [([a, b], [0.9, 0.9])] * 5 + [([a], [0.9])] * 12
    outs = run(ChainingXTracker(preset("mttjdt", refind_buffer_rate=0.05, refind_buffer_max=1.0)), frames)
    assert ids_of(outs)[-1] == [1]
    assert not [e for o in outs for e in o.events if e.track_id == 2 and e.kind == "refound"]
    for bad in ({"refind_buffer_rate": -0.1}, {"refind_buffer_max": -1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            TrackerConfig(**bad)


def test_first_frame_tracks_are_confirmed_at_once():
    outs = run(ChainingXTracker(preset("bytetrack")), [([box(0, 0), box(100, 0)], [0.9, 0.7])])
    assert outs[0].ids.tolist() == [1, 2]


def bounce(n=20, meet=10, v=6.0, size=20.0, d_meet=6.0):
    """Two objects approach on one line, overlap at frame ``meet`` and bounce back: the Kalman prediction of each
    then lies on the other one. Paired boxes are the exact previous boxes (what the joint detector predicts)."""
    frames, prev = [], None
    xa = 100.0
    xb = xa + d_meet + 2 * v * (meet - 1)
    for t in range(1, n + 1):
        if t > 1:
            s = 1 if t <= meet else -1
            xa += s * v
            xb -= s * v
        boxes = np.array([box(xa, 50, size, size), box(xb, 50, size, size)])
        frames.append((boxes, [0.9, 0.9], None, prev))
        prev = boxes.copy()
    return frames


def _id_per_object(outs, frames):
    res = []
    for o, f in zip(outs, frames):
        res.append([int(o.ids[np.argmin(np.abs(o.boxes_xyxy[:, 0] - b[0]))]) for b in f[0]])
    return res


def test_crossing_objects_keep_ids_when_the_chain_says_so():
    frames = bounce()
    plain = _id_per_object(run(ChainingXTracker(preset("mttjdt", chain_mode="none")), frames), frames)
    assert plain[9] == [1, 2] and plain[-1] == [2, 1]  # IoU alone swaps the two ids at the bounce
    for mode in CHAIN_MODES[1:]:
        outs = run(ChainingXTracker(preset("mttjdt", chain_mode=mode)), frames)
        assert _id_per_object(outs, frames) == [[1, 2]] * len(frames), mode
        linked = [(e.frame, e.track_id) for o in outs for e in o.events if e.kind == "chain_linked"]
        assert (11, 1) in linked and (11, 2) in linked, mode


def test_chain_mode_none_ignores_paired_boxes():
    frames = bounce()
    cfg = preset("mttjdt", chain_mode="none")
    with_prev = run(ChainingXTracker(cfg), frames)
    without = run(ChainingXTracker(cfg), [f[:2] for f in frames])
    for a, b in zip(with_prev, without):
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_array_equal(a.boxes_xyxy, b.boxes_xyxy)


def test_chain_links_through_a_camera_jerk_where_kalman_iou_is_zero():
    """All objects shift by 40 px at once: no predicted box overlaps; the paired boxes still chain every track."""
    base = [box(100 + 80 * k, 100) for k in range(5)]
    frames, prev = [], None
    for t in range(8):
        shift = 40.0 if t >= 4 else 0.0
        b = np.array(base) + [shift, 0, shift, 0]
        frames.append((b, [0.9] * 5, None, prev))
        prev = b.copy()
    none = run(ChainingXTracker(preset("mttjdt", chain_mode="none")), frames)
    chained = run(ChainingXTracker(preset("mttjdt", chain_mode="max")), frames)
    assert {i for o in none[4:] for i in o.ids.tolist()}.isdisjoint({1, 2, 3, 4, 5})
    assert ids_of(chained) == [[1, 2, 3, 4, 5]] * 8


def test_detections_without_paired_box_fall_back_to_kalman_iou():
    frames = bounce()
    nan_prev = [(f[0], f[1], None, None if f[3] is None else np.full((2, 4), np.nan)) for f in frames]
    a = run(ChainingXTracker(preset("mttjdt", chain_mode="chain_only")), nan_prev)
    b = run(ChainingXTracker(preset("mttjdt", chain_mode="none")), frames)
    assert ids_of(a) == ids_of(b)


def test_class_aware_matching():
    frames = [([box(100, 100)], [0.9], [1])] * 3 + [([box(100, 100)], [0.9], [2])] * 2
    agnostic = run(ChainingXTracker(preset("mttjdt", class_vote=False)), frames)
    aware = run(ChainingXTracker(preset("mttjdt", class_aware=True, class_vote=False)), frames)
    assert ids_of(agnostic) == [[1]] * 5
    assert agnostic[-1].classes.tolist() == [2]
    assert ids_of(aware)[:3] == [[1]] * 3 and ids_of(aware)[4] == [2]


def test_class_vote_reports_the_score_weighted_majority():
    # one object; its detections' classes and scores per frame (class ids as VisDrone's, up to 10)
    seq = [(4, 0.9), (4, 0.8), (5, 0.95), (4, 0.6), (5, 0.95), (5, 0.95), (10, 0.99)]
    frames = [([box(100 + 2 * i, 100)], [s], [c]) for i, (c, s) in enumerate(seq)]
    latest = run(ChainingXTracker(preset("mttjdt", class_vote=False)), frames)
    voted = run(ChainingXTracker(preset("mttjdt")), frames)
    assert ids_of(voted) == ids_of(latest) == [[1]] * len(seq)
    assert [int(o.classes[0]) for o in latest] == [4, 4, 5, 4, 5, 5, 10]
    # hand-summed votes: class 4 = 0.9, 1.7, 1.7, 2.3, 2.3, 2.3, 2.3; class 5 = 0, 0, 0.95, 0.95, 1.9, 2.85, 2.85
    assert [int(o.classes[0]) for o in voted] == [4, 4, 4, 4, 4, 5, 5]
    # any integer ids (MOT files use -1); a tie goes to the class seen first
    tie = run(ChainingXTracker(preset("mttjdt")), [([box(0, 0)], [0.5], [-1]), ([box(1, 0)], [0.5], [7])])
    assert [int(o.classes[0]) for o in tie] == [-1, -1]


def test_empty_frames_everywhere():
    tr = ChainingXTracker(preset("mttjdt"))
    for boxes in (np.zeros((0, 4)), [], np.zeros((0,))):
        out = tr.update(boxes, [], None, None)
        assert isinstance(out, FrameTracks) and out.ids.shape == (0,) and out.boxes_xyxy.shape == (0, 4)
        assert out.ids.dtype == np.int64
    out = tr.update(np.zeros((0, 4)), np.zeros(0), np.zeros(0, int), np.zeros((0, 4)))
    assert out.frame == 4 and len(out) == 0
    outs = run(tr, walking(3) + [([], [])] * 2 + walking(2))
    assert ids_of(outs)[1:3] == [[1], [1]] and ids_of(outs)[3:5] == [[], []]


def test_bad_inputs_are_rejected():
    tr = ChainingXTracker(preset("mttjdt"))
    with pytest.raises(ValueError, match="scores"):
        tr.update([box(0, 0)], [0.9, 0.8])
    with pytest.raises(ValueError, match="boxes_xyxy"):
        tr.update([[0, 0, 1]], [0.9])
    with pytest.raises(ValueError, match="prev_boxes_xyxy"):
        tr.update([box(0, 0)], [0.9], None, np.zeros((2, 4)))
    with pytest.raises(ValueError, match="finite"):
        tr.update([[0, 0, np.nan, 1]], [0.9])
    assert tr.frame == 0  # a rejected call does not advance the tracker


def test_thousands_of_detections():
    rng = np.random.default_rng(1)
    n = 3000
    c = rng.uniform(0, 4000, (n, 2))
    v = rng.normal(0, 1.5, (n, 2))
    wh = rng.uniform(10, 30, (n, 2))
    tr = ChainingXTracker(preset("bytetrack"))
    for t in range(4):
        cc = c + v * t
        out = tr.update(np.concatenate([cc - wh / 2, cc + wh / 2], 1), np.full(n, 0.9))
    assert len(set(out.ids.tolist())) == len(out.ids)
    assert len(out) >= 0.97 * n  # nearly every object keeps one id
    assert out.ids.max() <= 1.03 * n


def test_ids_are_per_instance_and_reset_restarts_them():
    a, b = ChainingXTracker(preset("mttjdt")), ChainingXTracker(preset("mttjdt"))
    run(a, walking(3))
    assert run(b, walking(2, y=400))[-1].ids.tolist() == [1]
    a.reset()
    assert a.frame == 0 and a.num_live_tracks == 0
    assert run(a, walking(1, y=700))[0].ids.tolist() == [1]


def _camera_scene(n_frames=80, n=40, seed=0):
    affines = np.loadtxt(GMC)[:, 1:].reshape(-1, 2, 3)  # (F, 2, 3) previous frame -> current frame
    rng = np.random.default_rng(seed)
    c = np.column_stack([rng.uniform(300, 1100, n), rng.uniform(200, 600, n)])
    wh = rng.uniform(20, 40, (n, 2))
    frames = []
    for t in range(n_frames):
        if t > 0:
            m = affines[t]
            c = c @ m[:2, :2].T + m[:, 2]
            wh = wh * np.sqrt(abs(np.linalg.det(m[:2, :2])))
        boxes = np.concatenate([c - wh / 2, c + wh / 2], 1) + rng.normal(0, 0.5, (n, 4))
        frames.append((boxes, affines[t]))
    return frames


@pytest.mark.skipif(not GMC.exists(), reason="real camera-motion data not present")
def test_camera_motion_compensation_with_real_uav_motion():
    """Static objects seen by a real UAV camera (VisDrone uav0000249_00001_v, ~10 px/frame, up to 42): with the
    affine applied to the Kalman states every object keeps one id; without it ids fragment."""
    frames = _camera_scene()
    counts = {}
    for use, estimate in ((False, False), (True, False), (False, True)):
        tr = ChainingXTracker(preset("mttjdt", chain_mode="none", detection_motion=estimate))
        seen = set()
        for boxes, aff in frames:
            out = tr.update(boxes, np.full(len(boxes), 0.9), camera_affine=aff if use else None)
            seen |= set(out.ids.tolist())
        counts[use, estimate] = len(seen)
    assert counts[True, False] == 40
    assert counts[False, False] > 50
    assert counts[False, True] == 40  # the motion estimated from the boxes alone does as well as the true one


def test_events_to_frame():
    outs = run(ChainingXTracker(preset("mttjdt", track_buffer=10)), walking(3) + [([], [])] * 12)
    df = events_to_frame([e for o in outs for e in o.events])
    assert list(df.columns) == ["frame", "track_id", "kind", "score", "x1", "y1", "x2", "y2", "detail"]
    assert df["kind"].tolist() == ["born", "matched", "matched", "lost", "removed"]
    assert df.loc[0, ["x1", "y1", "x2", "y2"]].tolist() == box(100, 100)
    empty = events_to_frame([])
    assert len(empty) == 0 and list(empty.columns) == list(df.columns)


def test_config_is_frozen_and_overridable():
    cfg = preset("mttjdt")
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.track_buffer = 3
    assert (cfg.high_score_thresh, cfg.new_track_thresh, cfg.track_buffer) == (0.3, 0.3, 30)
    assert TrackerConfig().track_buffer == 10  # the paper's value stays the field default
    assert (cfg.match_thresh, cfg.second_match_thresh, cfg.confirm_match_thresh) == (0.8, 0.5, 0.65)
    bt = preset("bytetrack")
    assert (bt.high_score_thresh, bt.new_track_thresh, bt.track_buffer, bt.confirm_match_thresh) == (0.5, 0.6, 30, 0.7)
    assert bt.chain_mode == "none"
    new = apply_overrides(cfg, ["chain_mode=mean", "track_buffer=5", "class_aware=true"])
    assert (new.chain_mode, new.track_buffer, new.class_aware) == ("mean", 5, True)
    with pytest.raises(InputError):
        apply_overrides(cfg, ["chain_mode=sum"])
    with pytest.raises(InputError):
        apply_overrides(cfg, ["chain_weight=2"])
    with pytest.raises(ValueError):
        preset("sort")
    with pytest.raises(ValueError):
        TrackerConfig(low_score_thresh=0.5, high_score_thresh=0.3)


def test_reference_quirk_removed_track_refound_one_frame_late():
    """bytetrack (keep_removed_one_frame): a gap of buffer + 1 frames is still bridged; mttjdt: it is not."""
    frames = walking(10) + [([], [])] * 11 + [([box(100 + 3.0 * 21, 100)], [0.9])] * 3
    bt = run(ChainingXTracker(preset("bytetrack", track_buffer=10)), frames)
    assert {i for o in bt[21:] for i in o.ids.tolist()} == {1}
    assert [e.detail for o in bt for e in o.events if e.kind == "refound"] == ["after removal"]
    mt = run(ChainingXTracker(preset("mttjdt", track_buffer=10)), frames)
    assert 1 not in {i for o in mt[21:] for i in o.ids.tolist()}


@pytest.mark.parametrize("recenter", [True, False])
def test_chain_recenter_keeps_the_output_box_on_the_object_after_a_jerk(recenter):
    base = [box(100 + 80 * k, 100) for k in range(3)]
    frames, prev = [], None
    for t in range(8):
        shift = 40.0 if t >= 4 else 0.0
        b = np.array(base) + [shift, 0, shift, 0]
        frames.append((b, [0.9] * 3, None, prev))
        prev = b.copy()
    outs = run(ChainingXTracker(preset("mttjdt", chain_mode="max", chain_recenter=recenter)), frames)
    assert ids_of(outs) == [[1, 2, 3]] * 8
    err = np.abs(outs[4].boxes_xyxy - frames[4][0]).max()
    assert (err < 1.0) if recenter else (err > 10.0)


def test_state_machine_is_visible_through_live_tracks():
    from mttjdt.tracking import TrackState

    tr = ChainingXTracker(preset("mttjdt", track_buffer=10))
    tr.update([box(100, 100)], [0.9])
    assert tr.live_tracks()["states"].tolist() == [TrackState.TRACKED]  # frame 1: confirmed at once
    tr.update([box(103, 100), box(400, 400)], [0.9, 0.9])
    live = tr.live_tracks()
    assert live["ids"].tolist() == [1, 2] and live["states"].tolist() == [TrackState.TRACKED, TrackState.TENTATIVE]
    tr.update([box(406, 400)], [0.9])  # track 1 unseen -> lost; track 2 confirmed
    live = tr.live_tracks()
    assert dict(zip(live["ids"].tolist(), live["states"].tolist())) == {1: TrackState.LOST, 2: TrackState.TRACKED}
    assert live["last_frame"].tolist() == [2, 3] and live["start_frame"].tolist() == [1, 2]
    for _ in range(11):
        tr.update([], [])
    assert tr.live_tracks()["ids"].tolist() == []  # both past the buffer: removed and forgotten

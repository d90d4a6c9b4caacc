"""detection_motion: the camera's motion read off plain boxes (no paired boxes, no pixels) by voting."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mttjdt.tracking import ChainingXTracker, preset
from mttjdt.tracking.box_motion import candidate_pairs, estimate_box_motion

KW = dict(radius=100.0, tolerance=12.0, min_agree=4, outlier=3.0, max_scale_change=0.1)


def _similarity(scale, angle_deg, tx, ty):
    c, s = scale * np.cos(np.radians(angle_deg)), scale * np.sin(np.radians(angle_deg))
    return np.array([[c, -s, tx], [s, c, ty]])


def _boxes(centres, wh):
    return np.concatenate([centres - wh / 2, centres + wh / 2], axis=1)  # (N, 4)


def _moved(a, centres, wh, rng, noise):
    c = centres @ a[:, :2].T + a[:, 2] + rng.normal(0, noise, centres.shape)
    return _boxes(c, wh * np.hypot(a[0, 0], a[1, 0]))


def _scene(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng, rng.uniform(60, 1280, (n, 2)), rng.uniform(10, 50, (n, 2))


@pytest.mark.parametrize("scale, angle, tx, ty", [(1.0, 0.0, 0.0, 0.0), (1.0, 0.0, -37.5, 12.0),
                                                  (1.02, 0.3, 8.0, -3.0), (0.985, -0.5, 0.0, 60.0)])
def test_a_known_camera_motion_is_recovered_from_noisy_boxes(scale, angle, tx, ty):
    rng, c, wh = _scene(40)
    truth = _similarity(scale, angle, tx, ty)
    a = estimate_box_motion(_boxes(c, wh), _moved(truth, c, wh, rng, 0.8), **KW)
    assert a is not None
    # the image's centre and corners land within a pixel of where the true motion puts them
    probe = np.array([[672.0, 378.0], [0.0, 0.0], [1344.0, 756.0]])
    err = np.hypot(*((probe @ a[:, :2].T + a[:, 2]) - (probe @ truth[:, :2].T + truth[:, 2])).T)
    assert err.max() < 1.0, err


def test_wrong_neighbours_false_boxes_and_missing_objects_do_not_move_the_estimate():
    """A dense frame (every prediction has several other detections within the radius), a quarter of the objects
    undetected and 15 false detections: the shift voted is still the camera's."""
    rng, c, wh = _scene(120, seed=3)
    truth = _similarity(1.0, 0.0, 23.0, -9.0)
    det = _moved(truth, c, wh, rng, 1.0)[rng.random(120) > 0.25]
    fp = _boxes(rng.uniform(60, 1280, (15, 2)), rng.uniform(10, 50, (15, 2)))
    a = estimate_box_motion(_boxes(c, wh), np.concatenate([det, fp]), **KW)
    assert a is not None
    np.testing.assert_allclose(a[:, 2], [23.0, -9.0], atol=0.6)
    assert abs(np.hypot(a[0, 0], a[1, 0]) - 1.0) < 0.003


def test_too_few_agreeing_pairs_or_empty_inputs_give_none():
    rng, c, wh = _scene(3)
    truth = _similarity(1.0, 0.0, 5.0, 5.0)
    assert estimate_box_motion(_boxes(c, wh), _moved(truth, c, wh, rng, 0.5), **KW) is None  # 3 < min_agree
    assert estimate_box_motion(np.zeros((0, 4)), np.zeros((0, 4)), **KW) is None
    # the detections are all farther than the radius from every prediction: nothing to vote with
    _, c, wh = _scene(10)
    far = _boxes(c + 400.0, wh)
    assert estimate_box_motion(_boxes(c, wh), far, **KW) is None
    with pytest.raises(ValueError, match="min_agree"):
        estimate_box_motion(_boxes(c, wh), far, **{**KW, "min_agree": 0})


def test_candidate_pairs_respect_radius_size_and_class():
    pred = _boxes(np.array([[100.0, 100.0], [500.0, 500.0]]), np.array([[20.0, 20.0], [20.0, 20.0]]))
    det = _boxes(np.array([[150.0, 100.0], [100.0, 260.0], [520.0, 500.0], [500.0, 480.0]]),
                 np.array([[20.0, 20.0], [20.0, 20.0], [60.0, 60.0], [22.0, 22.0]]))
    ti, dj = candidate_pairs(pred, det, radius=100.0, size_ratio=1.6)
    # (0, 0): 50 px away, same size; (0, 1): 160 px away; (1, 2): 3x the size; (1, 3): near and alike
    assert sorted(zip(ti.tolist(), dj.tolist())) == [(0, 0), (1, 3)]
    ti, dj = candidate_pairs(pred, det, radius=100.0, size_ratio=1.6, pred_cls=np.array([1, 4]),
                             det_cls=np.array([2, 0, 4, 4]))
    assert sorted(zip(ti.tolist(), dj.tolist())) == [(1, 3)]  # classes 1 vs 2 differ
    assert [len(x) for x in candidate_pairs(pred, np.zeros((0, 4)), 100.0, 1.6)] == [0, 0]


def _pan_sequence(n_frames=40, pan=(-14.0, 3.0), seed=5):
    """Static objects under a camera panning by ``pan`` px a frame, plus a jerk: per frame (boxes, true affine)."""
    rng, c, wh = _scene(30, seed)
    frames, pos = [], c.copy()
    for t in range(n_frames):
        shift = np.array(pan) * (3.0 if 20 <= t < 24 else 1.0)  # a jerk: three times as fast for four frames
        a = _similarity(1.0, 0.0, *shift) if t else _similarity(1.0, 0.0, 0.0, 0.0)
        pos = pos @ a[:, :2].T + a[:, 2]
        frames.append((_boxes(pos + rng.normal(0, 0.7, pos.shape), wh), a))
    return frames


def _track(cfg, frames, given=False):
    tr = ChainingXTracker(cfg)
    ids, est = [], []
    for boxes, a in frames:
        out = tr.update(boxes, np.full(len(boxes), 0.9), np.ones(len(boxes), np.int64),
                        camera_affine=a if given else None)
        ids.append(set(out.ids.tolist()))
        est.append(tr.last_camera_motion)
    return ids, est


def test_chainingx_on_plain_detections_keeps_every_identity_under_a_fast_pan_and_a_jerk():
    """Objects 10-50 px under a 14 px/frame pan with a 42 px/frame jerk: without the estimate the predictions miss
    (new identities); with it, as with the true motion given, the 30 identities of frame 3 are the last frame's."""
    frames = _pan_sequence()
    cfg = preset("mttjdt")
    assert cfg.detection_motion
    ids, est = _track(cfg, frames)
    assert len(ids[3]) == 30 and ids[-1] == ids[3]
    for (_, a), e in zip(frames[3:], est[3:]):
        assert e is not None and np.allclose(e[:, 2], a[:, 2], atol=1.5)
    true_ids, _ = _track(cfg, frames, given=True)
    assert true_ids[-1] == true_ids[3]
    off_ids, _ = _track(dataclasses.replace(cfg, detection_motion=False), frames)
    assert off_ids[-1] != off_ids[3]  # the same detections without the estimate lose identities


def test_the_last_estimate_is_held_for_detection_motion_hold_frames():
    frames = _pan_sequence(n_frames=12, pan=(-10.0, 0.0))
    cfg = dataclasses.replace(preset("mttjdt"), detection_motion_hold=2)
    tr = ChainingXTracker(cfg)
    for boxes, _ in frames[:8]:
        tr.update(boxes, np.full(len(boxes), 0.9), np.ones(len(boxes), np.int64))
    held = tr.last_camera_motion.copy()
    for k in range(3):  # empty frames: nothing agrees; the motion is held twice, then none
        tr.update(np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64))
        if k < 2:
            np.testing.assert_array_equal(tr.last_camera_motion, held)
        else:
            assert tr.last_camera_motion is None


def test_paired_boxes_or_a_given_motion_switch_the_estimate_off():
    frames = _pan_sequence(n_frames=6)
    tr = ChainingXTracker(preset("mttjdt"))
    for boxes, a in frames:
        tr.update(boxes, np.full(len(boxes), 0.9), np.ones(len(boxes), np.int64), camera_affine=a)
        np.testing.assert_array_equal(tr.last_camera_motion, a)  # the given motion, not an estimate
    with pytest.raises(ValueError, match="detection_motion_min_agree"):
        dataclasses.replace(preset("mttjdt"), detection_motion_min_agree=0)

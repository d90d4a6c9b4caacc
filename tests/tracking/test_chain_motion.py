"""chain_mode="motion": the frame's camera motion read off the chain corrects the Kalman predictions."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mttjdt.tracking import ChainingXTracker, TrackerConfig, preset
from mttjdt.tracking.chain_motion import chain_correction, chain_links, fit_similarity


def _similarity(scale, angle_deg, tx, ty):
    c, s = scale * np.cos(np.radians(angle_deg)), scale * np.sin(np.radians(angle_deg))
    return np.array([[c, -s, tx], [s, c, ty]])


def _apply(a, pts):
    return pts @ a[:, :2].T + a[:, 2]


@pytest.mark.parametrize("scale, angle, tx, ty", [(1.0, 0.0, 0.0, 0.0), (1.0, 0.0, -37.5, 12.0),
                                                  (1.02, 0.4, 8.0, -3.0), (0.97, -1.5, 0.0, 25.0)])
def test_fit_similarity_recovers_a_known_motion(scale, angle, tx, ty):
    rng = np.random.default_rng(0)
    src = rng.uniform(0, 1344, (25, 2))
    truth = _similarity(scale, angle, tx, ty)
    np.testing.assert_allclose(fit_similarity(src, _apply(truth, src)), truth, atol=1e-9)
    one = fit_similarity(src[:1], _apply(truth, src[:1]))  # one point: the translation that moves it
    np.testing.assert_allclose(_apply(one, src[:1]), _apply(truth, src[:1]), atol=1e-9)


def test_chain_correction_ignores_objects_moving_on_their_own():
    rng = np.random.default_rng(1)
    centres = rng.uniform(50, 1300, (40, 2))
    wh = rng.uniform(10, 40, (40, 2))
    pred = np.concatenate([centres - wh / 2, centres + wh / 2], axis=1)
    truth = _similarity(1.01, 0.2, 30.0, -14.0)
    moved = _apply(truth, centres) + rng.normal(0, 0.7, centres.shape)
    moved[:8] += rng.uniform(15, 40, (8, 2)) * rng.choice([-1, 1], (8, 2))  # 20%: own motion, wrong links
    det = np.concatenate([moved - wh / 2, moved + wh / 2], axis=1)
    a = chain_correction(pred, det, outlier=3.0, max_scale_change=0.1)
    clean = _apply(a, centres[8:]) - _apply(truth, centres[8:])
    assert np.abs(clean).max() < 1.0  # within the detection noise, although a fifth of the links lie
    assert chain_correction(pred, det, outlier=3.0, max_scale_change=0.001) is None  # a 1% zoom is then too much
    assert chain_correction(pred[:0], det[:0], 3.0, 0.1) is None


def test_chain_links_are_mutual_best_pairs_above_the_iou():
    trk = np.array([[0, 0, 10, 10], [100, 100, 110, 110], [200, 200, 210, 210], [300, 300, 310, 310.0]])
    det_prev = np.array([[1, 0, 11, 10],        # track 0, IoU 0.82
                         [0, 1, 10, 11],        # also track 0, but less (IoU 0.82 too? no: check below)
                         [104, 100, 114, 110],  # track 1, IoU 0.43 < 0.5: no link
                         [np.nan] * 4,          # no paired box
                         [300, 300, 310, 310.0]])  # track 3, exact
    ti, dj = chain_links(trk, det_prev, min_iou=0.5, plus_one=False)
    links = sorted(zip(ti.tolist(), dj.tolist()))
    assert (3, 4) in links and all(t != 1 and t != 2 for t, _ in links)
    assert len([t for t, _ in links if t == 0]) == 1  # a track takes part in one link at most
    assert len(set(dj.tolist())) == len(dj)


def _scene(jump_at=None, jump=(0.0, 0.0), frames=30, n=12, seed=0, zoom=1.0):
    """Objects on a grid moving right, seen by a camera that (optionally) jumps once; detections with paired
    boxes. Returns per frame (boxes, scores, prev_boxes, gt ids)."""
    rng = np.random.default_rng(seed)
    cen = np.column_stack([120.0 + 90 * (np.arange(n) % 6), 150.0 + 120 * (np.arange(n) // 6)])
    wh = np.full((n, 2), 20.0)
    vel = np.column_stack([np.full(n, 1.5), np.zeros(n)])
    out, prev_box = [], None
    for t in range(1, frames + 1):
        if t > 1:
            cen = cen + vel
            if t == jump_at:
                cen = cen + np.asarray(jump)
            if zoom != 1.0:
                cen = (cen - 672) * zoom + 672
                wh = wh * zoom
        box = np.concatenate([cen - wh / 2, cen + wh / 2], axis=1)
        det = box + rng.normal(0, 0.4, box.shape)
        pb = np.full_like(box, np.nan) if prev_box is None else prev_box + rng.normal(0, 0.6, box.shape)
        out.append((det, np.full(n, 0.9), pb, np.arange(n)))
        prev_box = box
    return out


def _ids_per_object(cfg, scene, pairs=True):
    tr = ChainingXTracker(cfg, record_events=False)
    seen = {}
    for det, scores, pb, gt in scene:
        o = tr.update(det, scores, None, pb if pairs else None)
        for i, b in zip(o.ids, o.boxes_xyxy):
            g = int(gt[np.argmin(np.abs(det - b).sum(axis=1))])
            seen.setdefault(g, set()).add(int(i))
    return seen, tr


def test_a_camera_jump_keeps_every_id_with_motion_and_breaks_them_without():
    scene = _scene(jump_at=15, jump=(45.0, -30.0))  # larger than the 20-px boxes: no Kalman overlap
    motion, _ = _ids_per_object(preset("mttjdt", chain_mode="motion"), scene)
    plain, _ = _ids_per_object(preset("mttjdt", chain_mode="none", detection_motion=False), scene, pairs=False)
    assert all(len(v) == 1 for v in motion.values()) and len(motion) == 12
    assert sum(len(v) for v in plain.values()) >= 2 * 12  # each object got a new id at the jump
    # the same plain boxes with the motion estimated from them (the preset's detection_motion) keep them too
    boxes_only, _ = _ids_per_object(preset("mttjdt", chain_mode="none"), scene, pairs=False)
    assert all(len(v) == 1 for v in boxes_only.values()) and len(boxes_only) == 12


def test_the_correction_is_the_jump_and_identity_when_the_camera_is_still():
    cfg = preset("mttjdt", chain_mode="motion")
    tr = ChainingXTracker(cfg, record_events=False)
    for t, (det, scores, pb, _) in enumerate(_scene(jump_at=15, jump=(45.0, -30.0)), start=1):
        tr.update(det, scores, None, pb)
        a = tr.last_correction
        if t <= 2:
            continue  # tracks are confirmed from frame 1, first links (frame 2) correct the velocity-free start
        assert a is not None
        if t == 15:
            shift = a[:, 2] + (a[:, :2] - np.eye(2)) @ [400, 200]  # the correction at the scene's centre
            np.testing.assert_allclose(shift, [45.0, -30.0], atol=3.0)  # the jump, + the Kalman velocity's own lag
        elif t >= 5 and t != 16:
            assert np.abs(a[:, :2] - np.eye(2)).max() < 0.01 and np.abs(a[:, 2]).max() < 6.0
    tr2 = ChainingXTracker(dataclasses.replace(cfg, detection_motion=False), record_events=False)
    for det, scores, _, _ in _scene():
        tr2.update(det, scores, None, None)  # no paired boxes (and no estimate from the boxes): nothing to read
        assert tr2.last_correction is None


def test_a_zooming_camera_is_followed():
    scene = _scene(zoom=1.015, frames=30)
    motion, _ = _ids_per_object(preset("mttjdt", chain_mode="motion"), scene)
    assert all(len(v) == 1 for v in motion.values())


def test_motion_mode_needs_enough_links_else_combines_by_max():
    scene = _scene(jump_at=15, jump=(14.0, 0.0), n=2)  # two objects: below chain_motion_min_links
    cfg = preset("mttjdt", chain_mode="motion")
    ids, tr = _ids_per_object(cfg, scene)
    assert tr.last_correction is None and all(len(v) == 1 for v in ids.values())  # max(k, c) carried them
    ids_max, _ = _ids_per_object(dataclasses.replace(cfg, chain_mode="max"), scene)
    assert ids == ids_max


@pytest.mark.parametrize("field, value", [("chain_motion_min_iou", 0.0), ("chain_motion_min_iou", 1.5),
                                          ("chain_motion_min_links", 0), ("chain_motion_outlier", 0.0),
                                          ("chain_motion_max_scale", -0.1)])
def test_motion_settings_are_checked(field, value):
    with pytest.raises(ValueError, match=field):
        TrackerConfig(**{field: value})


def test_bytetrack_preset_does_not_use_the_chain():
    assert preset("bytetrack").chain_mode == "none"
    assert preset("mttjdt").chain_mode == "motion"


# ------------------------------------------------------------------ the camera's own motion, read off the chain
def _pan_zoom_frame(rng, truth, n=30, outliers=0, pair_noise=0.0):
    """Tracks' boxes at t-1, detections at t moved by ``truth`` (a few moving on their own), paired boxes."""
    centres = rng.uniform(60, 1280, (n, 2))
    wh = rng.uniform(12, 40, (n, 2))
    prev = np.concatenate([centres - wh / 2, centres + wh / 2], axis=1)  # (n, 4) xyxy at t-1
    s = float(np.sqrt(abs(np.linalg.det(truth[:, :2]))))
    moved = _apply(truth, centres)
    moved[:outliers] += rng.uniform(15, 25, (outliers, 2))  # objects crossing the scene on their own
    det = np.concatenate([moved - s * wh / 2, moved + s * wh / 2], axis=1)
    paired = prev + rng.normal(0, pair_noise, prev.shape)
    order = rng.permutation(n)  # detectors do not sort by identity
    return prev, det[order], paired[order]


def test_chain_camera_motion_recovers_a_known_pan_zoom_and_roll():
    from mttjdt.tracking.chain_motion import chain_camera_motion

    rng = np.random.default_rng(3)
    truth = _similarity(1.012, 0.3, 22.0, -9.5)
    args = dict(min_iou=0.5, min_links=3, outlier=3.0, max_scale_change=0.1, plus_one=True)
    prev, det, paired = _pan_zoom_frame(rng, truth)
    np.testing.assert_allclose(chain_camera_motion(prev, det, paired, **args), truth, atol=1e-6)  # exact data
    prev, det, paired = _pan_zoom_frame(rng, truth, n=40, outliers=4, pair_noise=1.0)
    a = chain_camera_motion(prev, det, paired, **args)
    corners = np.array([[0, 0], [1344, 0], [0, 756], [1344, 756]], float)
    assert np.abs(_apply(a, corners) - _apply(truth, corners)).max() < 0.5  # the 4 own movers are left out
    # nothing to read the motion from: no detections, no paired boxes, fewer links than asked for
    assert chain_camera_motion(prev[:0], det, paired, **args) is None
    assert chain_camera_motion(prev, det, np.full_like(paired, np.nan), **args) is None
    assert chain_camera_motion(prev[:2], det, paired, **args) is None
    assert chain_camera_motion(prev, det, None, **args) is None


def test_the_tracker_reports_the_camera_motion_of_the_benchmark_scene():
    """On a camera-motion benchmark sequence (a real UAV pan) the motion the tracker reads off the chain matches the
    true one to about a pixel (measured on the whole sequence: 0.5 px median, 1.2 px p95 at the centre); given a
    motion, it reports that one; without paired boxes, none."""
    from pathlib import Path

    from mttjdt.bench.camera import CameraBenchConfig, make_sequence
    from mttjdt.data.camera_motion import read_gmc_file

    gmc = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "visdrone-camera-motion"
    f = gmc / "GMC-uav0000120_04775_v.txt"
    if not f.is_file():
        pytest.skip(f"the camera-motion files are not here ({gmc})")
    affines = read_gmc_file(f)[:120]
    seq = make_sequence("uav0000120_04775_v", affines, CameraBenchConfig())
    tr = ChainingXTracker(preset("mttjdt"), record_events=False)
    centre = np.array([672.0, 378.0])
    errs = []
    for t, fr in enumerate(seq.frames, start=1):
        out = tr.update(fr.boxes_xyxy, fr.scores, fr.classes, fr.prev_boxes_xyxy)
        if t > 1:
            assert out.camera_affine is not None
            errs.append(np.hypot(*(_apply(out.camera_affine, centre) - _apply(fr.camera_affine, centre))))
            np.testing.assert_array_equal(out.camera_affine, tr.last_camera_motion)
    assert np.median(errs) < 1.0 and np.percentile(errs, 95) < 2.5
    given = _similarity(1.0, 0.0, 5.0, 1.0)
    out = tr.update(seq.frames[0].boxes_xyxy, seq.frames[0].scores, None, None, camera_affine=given)
    np.testing.assert_array_equal(out.camera_affine, given)
    out = tr.update(seq.frames[1].boxes_xyxy, seq.frames[1].scores, None, None)
    assert out.camera_affine is None

"""Numpy decoding, NMS and Gaussian soft-NMS over paired boxes (no torch in the module)."""

import subprocess
import sys

import numpy as np
import pytest

from mttjdt.model.postprocess import (
    FrameMeta,
    PostprocessConfig,
    decode_paired,
    distance2bbox,
    nms_paired,
    paired_overlap,
    soft_nms_paired,
)


def test_module_imports_without_torch():
    code = ("import sys, mttjdt.model.postprocess; from mttjdt.model import ModelConfig, PostprocessConfig; "
            "assert 'torch' not in sys.modules, 'torch imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_distance2bbox():
    np.testing.assert_allclose(distance2bbox([[10, 20]], [[1, 2, 3, 4]]), [[9, 18, 13, 24]])


def _pairs():
    a = [[0, 0, 10, 10], [0, 0, 10, 10]]
    b = [[1, 0, 11, 10], [1, 0, 11, 10]]  # IoU 9/11 = 0.818 with a in both frames
    c = [[0, 0, 10, 10], [30, 30, 40, 40]]  # same t-1 box as a, disjoint at t: mean overlap 0.5
    d = [[50, 50, 60, 60], [50, 50, 60, 60]]
    return np.array([a, b, c, d], dtype=float), np.array([0.9, 0.8, 0.7, 0.6])


def test_paired_overlap_modes():
    p, _ = _pairs()
    np.testing.assert_allclose(paired_overlap(p[0], p[1:], "mean"), [9 / 11, 0.5, 0.0])
    np.testing.assert_allclose(paired_overlap(p[0], p[1:], "min"), [9 / 11, 0.0, 0.0])
    np.testing.assert_allclose(paired_overlap(p[0], p[1:], "current"), [9 / 11, 0.0, 0.0])


def test_hard_nms():
    p, s = _pairs()
    assert nms_paired(p, s, 0.6).tolist() == [0, 2, 3]
    assert nms_paired(p, s, 0.4).tolist() == [0, 3]


def test_soft_nms_gaussian_by_hand():
    p, s = _pairs()
    keep, sc = soft_nms_paired(p, s, sigma=0.5, overlap_threshold=0.7, score_threshold=0.05)
    # b overlaps a by 0.818 > 0.7: same object, removed; c overlaps a by 0.5: decayed by exp(-0.25 / 0.5)
    assert keep.tolist() == [0, 3, 2]
    np.testing.assert_allclose(sc, [0.9, 0.6, 0.7 * np.exp(-0.5)])
    keep2, sc2 = soft_nms_paired(p, s, sigma=0.5, overlap_threshold=0.9, score_threshold=0.05)
    assert keep2.tolist() == [0, 3, 1, 2] or keep2.tolist() == [0, 3, 2, 1]
    # b is decayed by a (overlap 9/11), then by c (mean overlap 9/22: same t-1 box as a, disjoint at t)
    assert sc2[list(keep2).index(1)] == pytest.approx(0.8 * np.exp(-(9 / 11) ** 2 / 0.5) * np.exp(-(9 / 22) ** 2 / 0.5))
    e, es = soft_nms_paired(np.zeros((0, 2, 4)), np.zeros(0))
    assert e.size == 0 and es.size == 0


def test_decode_empty_and_thresholds():
    n = 6
    pts = np.array([[4, 4], [12, 4], [20, 4], [4, 12], [12, 12], [20, 12]], dtype=float)
    raw = {"cls_logits": np.full((n, 10), -9.0), "id_logits": np.zeros((n, 1)), "reg": np.full((n, 8), 3.0),
           "ctr": np.zeros((n, 1))}
    assert len(decode_paired(raw, pts, None, PostprocessConfig())) == 0
    raw["cls_logits"][1, 0] = 0.0  # score 0.5
    raw["cls_logits"][2, 0] = 2.0
    d = decode_paired(raw, pts, None, PostprocessConfig(nms="hard"))
    assert len(d) == 2 and d.classes.tolist() == [1, 1] and d.scores[0] > d.scores[1]
    dc = decode_paired(raw, pts, None, PostprocessConfig(nms="hard", use_quality=True))
    np.testing.assert_allclose(dc.scores, np.sqrt(d.scores * 0.5))
    meta = FrameMeta(orig_height=8, orig_width=16, scale_x=2.0, scale_y=2.0)
    dm = decode_paired({k: v[None] for k, v in raw.items()}, pts, None, PostprocessConfig(nms="hard"), meta)
    assert dm.boxes_xyxy.max() <= 16 and dm.boxes_xyxy[:, :, 1::2].max() <= 8
    with pytest.raises(ValueError):
        decode_paired({**raw, "reg": raw["reg"][:, :4]}, pts, None)


def test_class_score_thresholds_drop_per_class():
    n = 6
    pts = np.array([[4, 4], [40, 4], [80, 4], [4, 40], [40, 40], [80, 40]], dtype=float)  # far apart: no NMS
    raw = {"cls_logits": np.full((n, 10), -9.0), "id_logits": np.zeros((n, 1)), "reg": np.full((n, 8), 2.0),
           "ctr": np.zeros((n, 1))}
    logit = lambda p: np.log(p / (1 - p))  # noqa: E731
    raw["cls_logits"][0, 0] = logit(0.5)  # pedestrian 0.5
    raw["cls_logits"][1, 0] = logit(0.7)  # pedestrian 0.7
    raw["cls_logits"][2, 3] = logit(0.4)  # car 0.4
    raw["cls_logits"][3, 9] = logit(0.95)  # motor 0.95
    thr = [0.6, 0, 0, 0.3, 0, 0, 0, 0, 0, 1.01]  # pedestrian >= 0.6, car >= 0.3, motor dropped
    d = decode_paired(raw, pts, None, PostprocessConfig(nms="hard", class_score_thresholds=tuple(thr)))
    assert sorted(zip(d.classes.tolist(), np.round(d.scores, 2).tolist())) == [(1, 0.7), (4, 0.4)]
    plain = decode_paired(raw, pts, None, PostprocessConfig(nms="hard"))
    assert len(plain) == 4
    with pytest.raises(ValueError, match="10 classes"):
        decode_paired(raw, pts, None, PostprocessConfig(class_score_thresholds=(0.5, 0.5)))
    with pytest.raises(ValueError):
        PostprocessConfig(class_score_thresholds=(-0.1,) * 10)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_class_thresholds_prefilter_matches_filtering_after_soft_nms(seed):
    # Many overlapping candidates of few classes: decoding with class thresholds (which drops candidates below
    # their class threshold before suppression) must give exactly what suppressing everything and then filtering
    # by class threshold gives.
    rng = np.random.default_rng(seed)
    n = 400
    pts = rng.uniform(0, 120, size=(n, 2))  # a small area: heavy overlap between neighbours
    raw = {"cls_logits": rng.normal(-1.0, 1.5, size=(n, 10)), "id_logits": rng.normal(size=(n, 1)),
           "reg": rng.uniform(4, 20, size=(n, 8)), "ctr": np.zeros((n, 1))}
    thr = np.array([0.4, 0.35, 0.5, 0.45, 0.4, 0.4, 0.3, 0.6, 0.4, 0.35])
    cfg_plain = PostprocessConfig(max_detections=1000)
    plain = decode_paired(raw, pts, None, cfg_plain)
    sure = plain.scores >= thr[plain.classes - 1]
    assert 0 < sure.sum() < len(plain)  # the thresholds really drop some detections and keep others
    fast = decode_paired(raw, pts, None, PostprocessConfig(max_detections=1000, class_score_thresholds=tuple(thr)))
    np.testing.assert_array_equal(fast.classes, plain.classes[sure])
    np.testing.assert_allclose(fast.scores, plain.scores[sure], rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.boxes_xyxy, plain.boxes_xyxy[sure], rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.id_scores, plain.id_scores[sure], rtol=0, atol=1e-12)

"""Box geometry: conversions round-trip, IoU against hand-computed values and a brute-force reference."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mttjdt import geometry as g


def test_xywh_xyxy_round_trip_and_values():
    xywh = np.array([[10.0, 20.0, 5.0, 8.0], [0.5, 0.25, 1.0, 2.0]])
    xyxy = g.xywh_to_xyxy(xywh)
    np.testing.assert_allclose(xyxy, [[10, 20, 15, 28], [0.5, 0.25, 1.5, 2.25]])
    np.testing.assert_allclose(g.xyxy_to_xywh(xyxy), xywh)
    assert xywh[0, 2] == 5.0  # input untouched


def test_xyah_and_cxcywh_round_trip():
    xyxy = np.array([[10.0, 20.0, 30.0, 60.0]])
    np.testing.assert_allclose(g.xyxy_to_xyah(xyxy), [[20, 40, 0.5, 40]])
    np.testing.assert_allclose(g.xyah_to_xyxy(g.xyxy_to_xyah(xyxy)), xyxy)
    np.testing.assert_allclose(g.xyxy_to_cxcywh(xyxy), [[20, 40, 20, 40]])
    np.testing.assert_allclose(g.cxcywh_to_xyxy(g.xyxy_to_cxcywh(xyxy)), xyxy)


def test_zero_height_aspect_is_zero_not_nan():
    assert g.xyxy_to_xyah([[0, 0, 5, 0]])[0, 2] == 0.0


def test_empty_inputs():
    assert g.xywh_to_xyxy(np.zeros((0, 4))).shape == (0, 4)
    assert g.iou_matrix(np.zeros((0, 4)), [[0, 0, 1, 1]]).shape == (0, 1)
    assert g.iou_matrix([[0, 0, 1, 1]], []).shape == (1, 0)


def test_bad_shape_names_the_argument():
    with pytest.raises(ValueError, match=r"boxes_xyxy: expected an array of shape \(N, 4\), got shape \(3,\)"):
        g.xyxy_to_xywh([1, 2, 3])


def test_iou_hand_computed():
    a = [[0, 0, 10, 10]]
    b = [[5, 5, 15, 15], [0, 0, 10, 10], [20, 20, 30, 30], [0, 0, 10, 5]]
    # overlap 25 / (100 + 100 - 25); identical; disjoint; half
    np.testing.assert_allclose(g.iou_matrix(a, b), [[25 / 175, 1.0, 0.0, 0.5]])


def test_iou_plus_one_convention():
    # (x2-x1+1)(y2-y1+1): boxes [0,0,9,9] and [5,5,14,14] overlap 5x5 of 10x10 each
    np.testing.assert_allclose(g.iou_matrix([[0, 0, 9, 9]], [[5, 5, 14, 14]], plus_one=True), [[25 / 175]])


def test_degenerate_boxes_have_zero_iou():
    np.testing.assert_array_equal(g.iou_matrix([[1, 1, 1, 1]], [[1, 1, 1, 1]]), [[0.0]])


box = st.tuples(
    st.floats(0, 100), st.floats(0, 100), st.floats(0.1, 50), st.floats(0.1, 50)
).map(lambda t: [t[0], t[1], t[0] + t[2], t[1] + t[3]])


@settings(max_examples=60, deadline=None)
@given(st.lists(box, min_size=1, max_size=6), st.lists(box, min_size=1, max_size=6))
def test_iou_matches_brute_force_and_is_symmetric(a, b):
    m = g.iou_matrix(a, b)
    for i, p in enumerate(a):
        for j, q in enumerate(b):
            iw = max(0.0, min(p[2], q[2]) - max(p[0], q[0]))
            ih = max(0.0, min(p[3], q[3]) - max(p[1], q[1]))
            inter = iw * ih
            union = (p[2] - p[0]) * (p[3] - p[1]) + (q[2] - q[0]) * (q[3] - q[1]) - inter
            assert m[i, j] == pytest.approx(inter / union, abs=1e-9)
    np.testing.assert_allclose(g.iou_matrix(b, a), m.T)
    assert ((m >= 0) & (m <= 1 + 1e-12)).all()
    np.testing.assert_allclose(g.iou_pairwise(a, a), np.ones(len(a)))


def test_clip_and_centers():
    np.testing.assert_allclose(g.clip_boxes([[-5, -5, 50, 50]], 20, 10), [[0, 0, 20, 10]])
    np.testing.assert_allclose(g.box_centers([[0, 0, 4, 2]]), [[2, 1]])

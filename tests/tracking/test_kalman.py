"""The vectorised Kalman filter equals the textbook per-track filter (the reference's formulas, dense 8x8)."""

import numpy as np
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from mttjdt.tracking.kalman import KalmanFilter

F = np.eye(8)
F[:4, 4:] = np.eye(4)
H = np.eye(4, 8)


def _ref_predict(mean, cov):
    h = mean[3]
    q = np.diag(np.square([h / 20, h / 20, 1e-2, h / 20, h / 160, h / 160, 1e-5, h / 160]))
    return F @ mean, F @ cov @ F.T + q


def _ref_update(mean, cov, z):
    h = mean[3]
    s = H @ cov @ H.T + np.diag(np.square([h / 20, h / 20, 1e-1, h / 20]))
    c = scipy.linalg.cho_factor(s, lower=True)
    k = scipy.linalg.cho_solve(c, (cov @ H.T).T).T
    return mean + (z - H @ mean) @ k.T, cov - k @ s @ k.T


def _states(rng, t):
    meas = np.column_stack([rng.uniform(0, 1000, t), rng.uniform(0, 1000, t), rng.uniform(0.3, 3, t),
                            rng.uniform(5, 200, t)])
    return meas


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 12), st.integers(0, 2**31 - 1), st.integers(1, 6))
def test_vectorised_filter_matches_per_track_filter(t, seed, steps):
    rng = np.random.default_rng(seed)
    kf = KalmanFilter()
    mean, cov = kf.initiate(_states(rng, t))
    ref = [(mean[i].copy(), cov[i].copy()) for i in range(t)]
    for _ in range(steps):
        mean, cov = kf.predict(mean, cov)
        ref = [_ref_predict(m, c) for m, c in ref]
        z = mean[:, :4] + rng.normal(0, 2, (t, 4)) * [1, 1, 0.01, 1]
        mean, cov = kf.update(mean, cov, z)
        ref = [_ref_update(m, c, z[i]) for i, (m, c) in enumerate(ref)]
    for i in range(t):
        np.testing.assert_allclose(mean[i], ref[i][0], rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(cov[i], ref[i][1], rtol=1e-9, atol=1e-9)


def test_update_with_coupled_covariance_uses_the_general_solve():
    rng = np.random.default_rng(3)
    kf = KalmanFilter()
    mean, cov = kf.initiate(_states(rng, 5))
    rot = np.array([[np.cos(0.3), -np.sin(0.3), 5.0], [np.sin(0.3), np.cos(0.3), -2.0]])
    mean, cov = kf.warp(mean, cov, rot)
    mean, cov = kf.predict(mean, cov)
    assert np.any(cov[:, 0, 1] != 0)  # rotation couples x and y
    z = mean[:, :4] + 1.0
    got_m, got_c = kf.update(mean, cov, z)
    for i in range(5):
        m, c = _ref_update(mean[i], cov[i], z[i])
        np.testing.assert_allclose(got_m[i], m, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(got_c[i], c, rtol=1e-9, atol=1e-9)


def test_warp_identity_is_a_no_op_and_translation_moves_centres():
    kf = KalmanFilter()
    mean, cov = kf.initiate(np.array([[10.0, 20.0, 0.5, 40.0]]))
    m, c = kf.warp(mean, cov, np.array([[1.0, 0, 0], [0, 1.0, 0]]))
    np.testing.assert_array_equal(m, mean)
    np.testing.assert_array_equal(c, cov)
    m, _ = kf.warp(mean, cov, np.array([[2.0, 0, 3.0], [0, 2.0, -4.0]]))
    np.testing.assert_allclose(m[0, :4], [23.0, 36.0, 0.5, 80.0])


def test_empty_inputs():
    kf = KalmanFilter()
    mean, cov = kf.initiate(np.zeros((0, 4)))
    assert mean.shape == (0, 8) and cov.shape == (0, 8, 8)
    m, c = kf.predict(mean, cov)
    assert m.shape == (0, 8)
    m, c = kf.update(mean, cov, np.zeros((0, 4)))
    assert c.shape == (0, 8, 8)

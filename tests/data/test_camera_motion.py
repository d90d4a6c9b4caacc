"""The camera-motion model against the real VisDrone test-dev camera motion (17 sequences, 6,635 frames)."""

from __future__ import annotations

import numpy as np
import pytest

from mttjdt.data.camera_motion import (
    REGIMES,
    CameraMotionConfig,
    compose_world_to_image,
    motion_statistics,
    read_gmc_file,
    simulate_camera_motion,
    write_gmc_file,
)
from mttjdt.errors import InputError


def _real(real_data):
    files = sorted((real_data / "visdrone-camera-motion").glob("GMC-*.txt"))
    assert len(files) == 17
    return [read_gmc_file(f) for f in files]


def _pooled(motions, key):
    return np.concatenate([motion_statistics(m)[key] for m in motions])


def _lag1(x):
    return np.corrcoef(x[:-1], x[1:])[0, 1]


@pytest.fixture(scope="module")
def simulated():
    rng = np.random.default_rng(2023)
    lengths = [219, 328, 312, 780, 296, 179, 1000, 308, 260, 677, 360, 244, 146, 373, 420, 468, 265]  # the real ones
    # at the reference size (1344x756) the model's pixel amounts are the real footage's
    return [simulate_camera_motion(lengths[i % 17], 1344, 756, rng)[0] for i in range(68)]


def test_translation_quantiles_match_real(real_data, simulated):
    q = [0.25, 0.5, 0.75, 0.9, 0.95, 0.99]
    real = np.quantile(_pooled(_real(real_data), "translation"), q)
    ours = np.quantile(_pooled(simulated, "translation"), q)
    # real: 0.37 2.2 6.0 16 22 35 px/frame; within a factor 1.6 at each quantile
    np.testing.assert_array_less(np.abs(np.log(ours / real)), np.log(1.6))


def test_scale_and_rotation_quantiles_match_real(real_data, simulated):
    real_m = _real(real_data)
    q = [0.01, 0.1, 0.5, 0.75, 0.9]
    real_s = np.quantile(_pooled(real_m, "scale"), q)
    ours_s = np.quantile(_pooled(simulated, "scale"), q)
    np.testing.assert_allclose(ours_s, real_s, atol=0.007)
    real_hi, ours_hi = np.quantile(_pooled(real_m, "scale"), 0.99), np.quantile(_pooled(simulated, "scale"), 0.99)
    assert 0.6 < ours_hi / real_hi < 1.6  # the zoom of forward flight (real: +2.5 % per frame)
    q = [0.5, 0.9, 0.99]
    real_r = np.quantile(np.abs(_pooled(real_m, "rotation_deg")), q)
    ours_r = np.quantile(np.abs(_pooled(simulated, "rotation_deg")), q)
    np.testing.assert_array_less(np.abs(np.log(ours_r / real_r)), np.log(2.0))


def test_motion_is_smooth_like_real(real_data, simulated):
    real_ac = np.median([_lag1(m[1:, 0, 2]) for m in _real(real_data)])
    ours_ac = np.median([_lag1(m[1:, 0, 2]) for m in simulated])
    assert real_ac > 0.85 and ours_ac > 0.75  # drift, not white noise


def test_regimes_differ_and_model_is_deterministic():
    med = {}
    for r in REGIMES:
        m, name = simulate_camera_motion(300, 1344, 756, np.random.default_rng(1), regime=r)
        assert name == r and m.shape == (300, 2, 3)
        np.testing.assert_allclose(m[0], [[1, 0, 0], [0, 1, 0]])
        med[r] = np.median(motion_statistics(m)["translation"])
    assert med["hover"] < 1.0 < med["slow_pan"] and med["slow_pan"] < med["fast_pan"]
    a, _ = simulate_camera_motion(50, 640, 384, np.random.default_rng(5))
    b, _ = simulate_camera_motion(50, 640, 384, np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)
    # pixel amounts scale with the image width
    big, _ = simulate_camera_motion(100, 1344, 756, np.random.default_rng(3), regime="fast_pan")
    small, _ = simulate_camera_motion(100, 672, 378, np.random.default_rng(3), regime="fast_pan")
    np.testing.assert_allclose(motion_statistics(small)["translation"], 0.5 * motion_statistics(big)["translation"],
                               rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="regime"):
        simulate_camera_motion(5, 10, 10, np.random.default_rng(0), regime="orbit")
    with pytest.raises(ValueError, match="regime_weights"):
        CameraMotionConfig(regime_weights=(1.0, 0.0))


def test_compose_and_gmc_round_trip(tmp_path):
    f = np.zeros((3, 2, 3))
    f[:, :, :2] = np.eye(2)
    f[1, :, 2] = [2, 0]
    f[2, :, :2] = 2 * np.eye(2)
    init = np.array([[1, 0, 5], [0, 1, 0]], float)
    m = compose_world_to_image(f, init)
    # world (0, 0): frame 0 at (5, 0), frame 1 at (7, 0), frame 2 scaled by 2 -> (14, 0)
    np.testing.assert_allclose(m[:, :, 2], [[5, 0], [7, 0], [14, 0]])
    p = tmp_path / "GMC-x.txt"
    write_gmc_file(p, f)
    np.testing.assert_allclose(read_gmc_file(p), f)
    p.write_text("0\t1\t0\t0\t0\t1\n")
    with pytest.raises(InputError, match=r"GMC-x.txt:1: expected 7 whitespace-separated values"):
        read_gmc_file(p)
    p.write_text("")
    with pytest.raises(InputError, match="camera-motion file is empty"):
        read_gmc_file(p)

"""A constant-velocity Kalman filter over box states, vectorised over all tracks at once.

Shape legend: T = tracks. State ``mean_xyah`` (T, 8) = (cx, cy, a, h, vcx, vcy, va, vh) with ``a = w / h``;
``cov`` (T, 8, 8); measurements ``(T, 4)`` in xyah. Time step 1 frame.

The noise model is the one of DeepSORT / ByteTrack: every standard deviation is proportional to the box height
(position weight 1/20, velocity weight 1/160), except the aspect ratio's fixed 1e-2 (process, position), 1e-5
(process, velocity) and 1e-1 (measurement). The filter exploits the block structure of the motion matrix
``F = [[I, I], [0, I]]`` instead of multiplying 8x8 matrices; the results equal the per-track dense products up to
floating-point rounding (~1e-12 relative).
"""

from __future__ import annotations

import numpy as np

__all__ = ["KalmanFilter"]


class KalmanFilter:
    """Stateless filter operations on stacked tracks; every method returns new arrays and accepts T = 0."""

    def __init__(self, std_weight_position: float = 1.0 / 20, std_weight_velocity: float = 1.0 / 160):
        self.std_weight_position = std_weight_position
        self.std_weight_velocity = std_weight_velocity

    def initiate(self, meas_xyah: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """New states from unassociated measurements (T, 4): velocities 0, height-scaled diagonal covariance."""
        meas = np.asarray(meas_xyah, dtype=np.float64).reshape(-1, 4)  # (T, 4)
        t = len(meas)
        mean = np.zeros((t, 8))
        mean[:, :4] = meas
        h = meas[:, 3]
        wp, wv = self.std_weight_position, self.std_weight_velocity
        std = np.empty((t, 8))
        std[:, 0] = 2 * wp * h
        std[:, 1] = 2 * wp * h
        std[:, 2] = 1e-2
        std[:, 3] = 2 * wp * h
        std[:, 4] = 10 * wv * h
        std[:, 5] = 10 * wv * h
        std[:, 6] = 1e-5
        std[:, 7] = 10 * wv * h
        cov = np.zeros((t, 8, 8))
        idx = np.arange(8)
        cov[:, idx, idx] = np.square(std)
        return mean, cov

    def predict(self, mean_xyah: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One step of constant-velocity motion for every track: ``x' = F x``, ``P' = F P F^T + Q(h)``."""
        mean = np.asarray(mean_xyah, dtype=np.float64)
        cov = np.asarray(cov, dtype=np.float64)
        h = mean[:, 3]
        wp, wv = self.std_weight_position, self.std_weight_velocity
        q = np.empty((len(mean), 8))  # (T, 8) process-noise variances
        q[:, 0] = np.square(wp * h)
        q[:, 1] = q[:, 0]
        q[:, 2] = 1e-2 ** 2
        q[:, 3] = q[:, 0]
        q[:, 4] = np.square(wv * h)
        q[:, 5] = q[:, 4]
        q[:, 6] = 1e-5 ** 2
        q[:, 7] = q[:, 4]
        new_mean = mean.copy()
        new_mean[:, :4] = mean[:, :4] + mean[:, 4:]
        # F P F^T with F = [[I, I], [0, I]]: rows, then columns, of the position block gain the velocity block.
        new_cov = cov.copy()
        new_cov[:, :4, :] += new_cov[:, 4:, :]
        new_cov[:, :, :4] += new_cov[:, :, 4:]
        idx = np.arange(8)
        new_cov[:, idx, idx] += q
        return new_mean, new_cov

    def project(self, mean_xyah: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measurement-space distribution: mean (T, 4) and innovation covariance (T, 4, 4)."""
        mean = np.asarray(mean_xyah, dtype=np.float64)
        h = mean[:, 3]
        wp = self.std_weight_position
        r = np.empty((len(mean), 4))  # (T, 4) measurement-noise variances
        r[:, 0] = np.square(wp * h)
        r[:, 1] = r[:, 0]
        r[:, 2] = 1e-1 ** 2
        r[:, 3] = r[:, 0]
        s = np.array(cov[:, :4, :4], dtype=np.float64)  # (T, 4, 4)
        idx = np.arange(4)
        s[:, idx, idx] += r
        return mean[:, :4].copy(), s

    def update(self, mean_xyah: np.ndarray, cov: np.ndarray, meas_xyah: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Correct each track with its measurement (T, 4): the standard Kalman update with ``H = [I 0]``."""
        mean = np.asarray(mean_xyah, dtype=np.float64)
        cov = np.asarray(cov, dtype=np.float64)
        meas = np.asarray(meas_xyah, dtype=np.float64).reshape(-1, 4)  # (T, 4)
        if len(mean) == 0:
            return mean.copy(), cov.copy()
        proj_mean, s = self.project(mean, cov)
        hp = cov[:, :4, :]  # (T, 4, 8) = H P
        off_diag = s.copy()
        idx = np.arange(4)
        off_diag[:, idx, idx] = 0.0
        if not np.any(off_diag):
            # Without camera rotation the four coordinates never couple and S stays diagonal: K^T = S^-1 H P.
            kt = hp / s[:, idx, idx][:, :, None]  # (T, 4, 8)
        else:
            kt = np.linalg.solve(s, hp)  # (T, 4, 8) = K^T, S symmetric positive definite
        innovation = meas - proj_mean  # (T, 4)
        new_mean = mean + np.einsum("ti,tij->tj", innovation, kt)
        # P - K S K^T = P - K (H P), since S K^T = H P.
        new_cov = cov - np.einsum("tji,tjk->tik", kt, hp)
        return new_mean, new_cov

    def warp(self, mean_xyah: np.ndarray, cov: np.ndarray, affine_2x3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Move states from the previous frame's pixel coordinates into the current frame's (camera motion).

        ``affine_2x3`` maps ``p_t = M p_{t-1} + t``. Centres map by the full affine, centre velocities by ``M``, the
        height and its velocity scale by ``s = sqrt(|det M|)``; the aspect ratio is unchanged. The covariance is
        transformed with the same Jacobian.
        """
        mean = np.asarray(mean_xyah, dtype=np.float64)
        cov = np.asarray(cov, dtype=np.float64)
        a = np.asarray(affine_2x3, dtype=np.float64).reshape(2, 3)  # (2, 3)
        m, tr = a[:, :2], a[:, 2]
        s = float(np.sqrt(abs(np.linalg.det(m))))
        j = np.eye(8)
        j[0:2, 0:2] = m
        j[4:6, 4:6] = m
        j[3, 3] = s
        j[7, 7] = s
        new_mean = mean @ j.T
        new_mean[:, :2] += tr
        new_cov = j @ cov @ j.T
        return new_mean, new_cov

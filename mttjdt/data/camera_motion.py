"""UAV camera motion: a calibrated per-frame model, the real VisDrone motion files, and their statistics.

Convention (that of BoT-SORT-style global motion compensation and of the real files in
``shared/data/visdrone-camera-motion``): the per-frame motion of frame ``t`` is a 2x3 affine ``F_t`` that maps pixel
coordinates of frame ``t-1`` into frame ``t``; frame 0 (the first) is the identity. Its translation column
``(tx, ty)`` therefore contains the pan *and* the shift a zoom about the image centre causes; its scale is
``sqrt(|det A|)`` and its rotation ``atan2(a21, a11)``.

The model (:func:`simulate_camera_motion`) draws one *regime* per sequence -- hovering, slow pan, fast pan, forward
flight with zoom -- as the 17 real test-dev sequences show them, and within it smooth AR(1) processes for the pan
speed, pan direction, zoom rate and rotation rate (drift), sensor jitter, and rare *jerks* (a raised-cosine burst of
fast motion, the repositioning swings of a piloted drone). Pixel amounts are given at the real footage's reference
width (:attr:`CameraMotionConfig.reference_width`, 1344 px -- the common VisDrone2019-MOT width; the real files do not
say their sequence's size) and scale linearly with the simulated width. The calibration test
(``tests/data/test_camera_motion.py``) compares quantiles of per-frame translation, scale and rotation with the real
files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mttjdt.errors import InputError

__all__ = [
    "CameraMotionConfig",
    "REGIMES",
    "simulate_camera_motion",
    "compose_world_to_image",
    "read_gmc_file",
    "read_gmc_frames",
    "write_gmc_file",
    "motion_statistics",
]

#: The camera regimes, in the order of :attr:`CameraMotionConfig.regime_weights` and the per-regime tuples.
REGIMES = ("hover", "slow_pan", "fast_pan", "forward")


@dataclass(frozen=True)
class CameraMotionConfig:
    """Parameters of the UAV camera-motion model. Per-regime tuples follow :data:`REGIMES`.

    Pixel amounts are per frame at :attr:`reference_width` and scale with the simulated image width.
    """

    #: Width (px) of the real footage the pixel amounts were calibrated on.
    reference_width: float = 1344.0
    #: Probability of each regime for a sequence (hover, slow pan, fast pan, forward flight). Raising one makes that
    #: kind of sequence more common; the defaults follow the frame shares of the real test-dev sequences.
    regime_weights: tuple[float, ...] = (0.3, 0.34, 0.16, 0.2)
    #: Median pan speed of a regime (px/frame). A sequence's base speed is log-normal around it.
    pan_speed_px: tuple[float, ...] = (0.1, 1.6, 6.0, 2.0)
    #: Log-normal spread of a sequence's base pan speed around the regime median.
    pan_speed_sequence_sigma: float = 0.45
    #: AR(1) coefficient of the per-frame log pan-speed modulation (closer to 1 = slower drift).
    pan_speed_ar: float = 0.97
    #: Stationary standard deviation of the log pan-speed modulation.
    pan_speed_log_sigma: float = 0.45
    #: Standard deviation (rad/frame) of the random walk of the pan direction.
    pan_direction_step: float = 0.04
    #: Standard deviation (px) of the per-frame sensor jitter added to the pan (AR(1), coefficient below).
    jitter_px: float = 0.05
    jitter_ar: float = 0.6
    #: Expected number of jerks per frame (a jerk is a burst of fast motion). Per regime.
    jerk_rate: tuple[float, ...] = (0.006, 0.004, 0.004, 0.003)
    #: Median peak speed (px/frame) of a jerk (log-normal, spread ``jerk_speed_sigma``).
    jerk_speed_px: float = 22.0
    jerk_speed_sigma: float = 0.5
    #: Duration range (frames) of a jerk.
    jerk_frames: tuple[int, int] = (8, 40)
    #: Peak rotation rate (deg/frame) that accompanies a jerk.
    jerk_rotation_deg: float = 0.4
    #: Mean zoom rate (log-scale per frame) of a regime while zooming in; forward flight zooms, others hover.
    zoom_rate: tuple[float, ...] = (0.0, 0.004, 0.005, 0.02)
    #: Standard deviation of the per-frame zoom-rate noise of a regime (AR(1) with coefficient ``zoom_ar``).
    zoom_noise: tuple[float, ...] = (0.0001, 0.0005, 0.001, 0.002)
    zoom_ar: float = 0.9
    #: The cumulative zoom is kept within [1 / max_zoom, max_zoom] so objects never grow or shrink without limit (the
    #: real forward flights zoom ~2 %/frame for hundreds of frames, which a planar affine world cannot follow): at the
    #: upper bound the zoom holds, then reverses ``zoom_out_factor`` times slower than it zoomed in.
    max_zoom: float = 1.6
    zoom_out_factor: float = 0.15
    #: At the zoom bound the camera holds; each frame it starts zooming out with this probability.
    zoom_out_chance: float = 0.01
    #: Standard deviation (deg/frame) of the rotation rate of a regime (AR(1), coefficient ``rotation_ar``).
    rotation_deg: tuple[float, ...] = (0.008, 0.03, 0.15, 0.15)
    rotation_ar: float = 0.9

    def __post_init__(self):
        for name in ("regime_weights", "pan_speed_px", "jerk_rate", "zoom_rate", "zoom_noise", "rotation_deg"):
            if len(getattr(self, name)) != len(REGIMES):
                raise ValueError(f"{name}: expected {len(REGIMES)} values (one per regime {REGIMES})")
        if not all(w >= 0 for w in self.regime_weights) or sum(self.regime_weights) <= 0:
            raise ValueError("regime_weights: expected non-negative weights with a positive sum")
        for name in ("pan_speed_ar", "jitter_ar", "zoom_ar", "rotation_ar"):
            if not 0 <= getattr(self, name) < 1:
                raise ValueError(f"{name}: expected an AR coefficient in [0, 1)")
        if self.max_zoom < 1:
            raise ValueError("max_zoom: expected >= 1")
        if not 1 <= self.jerk_frames[0] <= self.jerk_frames[1]:
            raise ValueError("jerk_frames: expected 1 <= min <= max")


def _ar1(rng: np.random.Generator, n: int, rho: float, sigma: float, dim: int = 1) -> np.ndarray:
    """A stationary AR(1) series ``(n, dim)`` with coefficient ``rho`` and stationary standard deviation ``sigma``."""
    out = np.empty((n, dim))
    innov = rng.normal(0.0, sigma * math.sqrt(1 - rho * rho), size=(n, dim))
    out[0] = rng.normal(0.0, sigma, size=dim)
    for i in range(1, n):
        out[i] = rho * out[i - 1] + innov[i]
    return out


def simulate_camera_motion(
    num_frames: int,
    width: int,
    height: int,
    rng: np.random.Generator,
    cfg: CameraMotionConfig = CameraMotionConfig(),
    regime: str | None = None,
) -> tuple[np.ndarray, str]:
    """Per-frame camera motion ``(num_frames, 2, 3)`` (frame 0 = identity) and the regime it was drawn from.

    ``F[t]`` maps pixel coordinates of frame ``t-1`` to frame ``t``: ``x_t = F[t][:, :2] @ x_{t-1} + F[t][:, 2]``.
    ``regime`` forces one of :data:`REGIMES`; by default it is drawn from ``cfg.regime_weights``.
    """
    if num_frames < 1:
        raise ValueError(f"num_frames: expected >= 1, got {num_frames}")
    if regime is None:
        w = np.asarray(cfg.regime_weights, dtype=np.float64)
        k = int(rng.choice(len(REGIMES), p=w / w.sum()))
    else:
        if regime not in REGIMES:
            raise ValueError(f"regime: expected one of {REGIMES}, got {regime!r}")
        k = REGIMES.index(regime)
    px = width / cfg.reference_width
    n = num_frames
    # Pan: base speed * slow log-normal modulation, along a drifting direction, plus jitter.
    base = cfg.pan_speed_px[k] * math.exp(rng.normal(0.0, cfg.pan_speed_sequence_sigma)) * px
    speed = base * np.exp(_ar1(rng, n, cfg.pan_speed_ar, cfg.pan_speed_log_sigma)[:, 0])  # (n,)
    direction = rng.uniform(0, 2 * math.pi) + np.cumsum(rng.normal(0, cfg.pan_direction_step, n))  # (n,)
    pan = speed[:, None] * np.stack([np.cos(direction), np.sin(direction)], axis=1)  # (n, 2)
    pan += _ar1(rng, n, cfg.jitter_ar, cfg.jitter_px * px, dim=2)
    rot_deg = _ar1(rng, n, cfg.rotation_ar, cfg.rotation_deg[k])[:, 0]  # (n,)
    # Jerks: raised-cosine bursts of fast pan (and some rotation) in a random direction.
    t = 0
    while True:
        t += int(rng.geometric(cfg.jerk_rate[k])) if cfg.jerk_rate[k] > 0 else n
        if t >= n:
            break
        dur = int(rng.integers(cfg.jerk_frames[0], cfg.jerk_frames[1] + 1))
        peak = cfg.jerk_speed_px * math.exp(rng.normal(0, cfg.jerk_speed_sigma)) * px
        ang = rng.uniform(0, 2 * math.pi)
        env = 0.5 - 0.5 * np.cos(2 * math.pi * (np.arange(dur) + 0.5) / dur)  # (dur,)
        sl = slice(t, min(n, t + dur))
        m = sl.stop - sl.start
        pan[sl] += peak * env[:m, None] * np.array([math.cos(ang), math.sin(ang)])
        rot_deg[sl] += cfg.jerk_rotation_deg * rng.choice([-1.0, 1.0]) * env[:m]
        t += dur
    # Zoom: AR(1) around a target rate that reverses (slower) at the cumulative bounds.
    zoom = np.zeros(n)
    log_bound = math.log(cfg.max_zoom)
    if REGIMES[k] == "forward":  # forward flight: zoom in across the whole allowed range first
        target, cum = cfg.zoom_rate[k], -log_bound
    else:
        target, cum = cfg.zoom_rate[k] * rng.choice([1.0, 1.0, 1.0, -cfg.zoom_out_factor]), 0.0
    rate = target
    for i in range(1, n):
        if cum > log_bound and target > 0:  # zoomed in as far as allowed: hold, then drift back out slowly
            target = -cfg.zoom_rate[k] * cfg.zoom_out_factor if rng.random() < cfg.zoom_out_chance else 0.0
        elif cum < -log_bound and target < 0:
            target = cfg.zoom_rate[k]
        elif target == 0.0 and cum > log_bound and rng.random() < cfg.zoom_out_chance:
            target = -cfg.zoom_rate[k] * cfg.zoom_out_factor
        rate = target + cfg.zoom_ar * (rate - target) + rng.normal(0, cfg.zoom_noise[k] * math.sqrt(1 - cfg.zoom_ar ** 2))
        zoom[i] = rate
        cum += rate
    center = np.array([width / 2.0, height / 2.0])
    out = np.zeros((n, 2, 3))
    out[0, :, :2] = np.eye(2)
    for i in range(1, n):
        s = math.exp(zoom[i])
        a = math.radians(rot_deg[i])
        lin = s * np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        out[i, :, :2] = lin
        out[i, :, 2] = center - lin @ center + pan[i]  # zoom/rotate about the image centre, then pan
    return out, REGIMES[k]


def compose_world_to_image(motion: np.ndarray, initial: np.ndarray) -> np.ndarray:
    """Chain per-frame motions ``(n, 2, 3)`` onto an initial world-to-image affine ``(2, 3)``: ``(n, 2, 3)``.

    ``M[0] = F[0] o initial`` and ``M[t] = F[t] o M[t-1]``.
    """
    motion = np.asarray(motion, dtype=np.float64)
    out = np.zeros_like(motion)
    cur = np.vstack([np.asarray(initial, dtype=np.float64), [0, 0, 1]])  # (3, 3)
    for i, f in enumerate(motion):
        cur = np.vstack([f, [0, 0, 1]]) @ cur
        out[i] = cur[:2]
    return out


def _gmc_lines(path: Path):
    """``(line number, index, (2, 3) motion)`` of every non-empty line of a GMC file (``index a11 a12 tx a21 a22 ty``,
    whitespace-separated); a malformed line is an InputError naming file and line."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise InputError(f"cannot read camera-motion file: {exc.strerror}", path) from None
    for lineno, raw in enumerate(lines, start=1):
        parts = raw.split()
        if not parts:
            continue
        if len(parts) != 7:
            raise InputError(f"expected 7 whitespace-separated values, got {len(parts)} (expected 7 values: index "
                             "a11 a12 tx a21 a22 ty)", path, lineno)
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise InputError(f"expected numbers, got {raw.strip()!r}", path, lineno) from None
        if not all(math.isfinite(v) for v in vals) or vals[0] < 0 or vals[0] != int(vals[0]):
            raise InputError(f"expected a frame index >= 0 and finite values, got {raw.strip()!r}", path, lineno)
        yield lineno, int(vals[0]), np.asarray(vals[1:]).reshape(2, 3)  # (2, 3)


def read_gmc_file(path: str | Path) -> np.ndarray:
    """Read a real camera-motion file (``frame a11 a12 tx a21 a22 ty`` per line, tab-separated) as ``(n, 2, 3)``, in
    line order."""
    path = Path(path)
    out = [m for _, _, m in _gmc_lines(path)]
    if not out:
        raise InputError("camera-motion file is empty", path)
    return np.stack(out)


def read_gmc_frames(path: str | Path, num_frames: int, length_known: bool = False) -> np.ndarray:
    """A GMC file (``index a11 a12 tx a21 a22 ty`` per line, whitespace-separated; index 0-based: line ``k`` maps
    frame ``k`` to frame ``k + 1`` in 1-based numbers, index 0 is the first frame's own) as the motions of frames
    ``1..num_frames``: ``(num_frames, 2, 3)``, row ``t - 1`` mapping frame ``t - 1`` into frame ``t``.

    Strict, since a file of another sequence or frame rate silently breaks the tracking: a malformed line, a
    repeated index, an index past ``num_frames`` when that is the sequence's known length (``length_known``), or a
    file that stops before the last frame tracked is an InputError naming the file (and the line)."""
    path = Path(path)
    out = np.tile(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), (max(num_frames, 0), 1, 1))  # (F, 2, 3)
    seen = np.zeros(max(num_frames, 0), bool)
    first_line: dict[int, int] = {}
    for lineno, idx, motion in _gmc_lines(path):
        if idx in first_line:
            raise InputError(f"frame index {idx} given twice (first on line {first_line[idx]})", path, lineno)
        first_line[idx] = lineno
        if idx >= num_frames:
            if length_known:
                raise InputError(f"frame index {idx} is past the sequence's {num_frames} frames (indices "
                                 f"0..{num_frames - 1}): is this the motion of another sequence?", path, lineno)
            continue
        out[idx] = motion
        seen[idx] = True
    missing = np.flatnonzero(~seen[1:]) + 1  # index 0 (the first frame's own motion) may be absent
    if len(missing):
        raise InputError(f"no motion for frame index {int(missing[0])} (frame {int(missing[0]) + 1}); the "
                         f"detections run to frame {num_frames}, the file has {int(seen.sum())} of those "
                         f"frames: is this the motion of another sequence?", path)
    return out


def write_gmc_file(path: str | Path, motion: np.ndarray) -> None:
    """Write per-frame motions ``(n, 2, 3)`` in the real files' format (0-based frame index, tab-separated)."""
    from mttjdt.fileio import atomic_write

    motion = np.asarray(motion, dtype=np.float64).reshape(-1, 2, 3)  # (n, 2, 3)
    with atomic_write(path) as fh:
        for i, f in enumerate(motion):
            v = f.reshape(6)  # (6,) = a11 a12 tx a21 a22 ty
            fh.write(f"{i}\t" + "\t".join(f"{x:.6f}" for x in v) + "\t\n")


def motion_statistics(motion: np.ndarray) -> dict[str, np.ndarray]:
    """Per-frame statistics of motions ``(n, 2, 3)``, frame 0 excluded: ``translation`` = ``hypot(tx, ty)`` (px),
    ``scale`` = ``sqrt(|det A|) - 1``, ``rotation_deg`` = ``degrees(atan2(a21, a11))``, each ``(n - 1,)``."""
    m = np.asarray(motion, dtype=np.float64)[1:]  # (n-1, 2, 3)
    det = m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] * m[:, 1, 0]
    return {
        "translation": np.hypot(m[:, 0, 2], m[:, 1, 2]),
        "scale": np.sqrt(np.abs(det)) - 1.0,
        "rotation_deg": np.degrees(np.arctan2(m[:, 1, 0], m[:, 0, 0])),
    }

"""The camera's motion between two frames read off the pixels: sparse optical flow on a downscaled grey frame.

The method BoT-SORT calls ``sparseOptFlow`` (and boxmot's ``SOF``), written here from its description: corners of
the previous frame (Shi-Tomasi, ``cv2.goodFeaturesToTrack``) followed into the current one by pyramidal
Lucas-Kanade flow (``cv2.calcOpticalFlowPyrLK``), and a similarity (zoom, roll, pan) fitted to the pairs that
followed by RANSAC (``cv2.estimateAffinePartial2D``), on a grey frame ``downscale`` times smaller; the translation is
scaled back to full-resolution pixels. The moving objects of a UAV frame are small, so the background's corners
outvote them. For detectors without paired boxes when the frames are at hand (``track-dets --frames DIR``).

:class:`SparseFlowMotion` keeps the previous frame; call it once per frame, in order. OpenCV and numpy; no torch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FrameMotionConfig", "SparseFlowMotion"]


@dataclass(frozen=True)
class FrameMotionConfig:
    """Settings of :class:`SparseFlowMotion` (BoT-SORT's sparseOptFlow values where it has one)."""

    downscale: int = 2
    """The frame is shrunk by this factor before anything else (BoT-SORT: 2). Raising it is faster and blinder to
    small texture."""
    max_corners: int = 1000
    """Most corners followed (BoT-SORT: 1000). Lowering it is faster, with fewer votes."""
    quality: float = 0.01
    """Shi-Tomasi quality level: corners weaker than this share of the strongest are dropped (BoT-SORT: 0.01)."""
    min_distance: float = 1.0
    """Least distance between two corners, in downscaled px (BoT-SORT: 1)."""
    block_size: int = 3
    """Neighbourhood of the corner measure, in downscaled px (BoT-SORT: 3)."""
    ransac_px: float = 3.0
    """RANSAC's inlier distance of the fit, in downscaled px (OpenCV's default: 3)."""
    min_inliers: int = 10
    """Fewest pairs the fit must explain to be believed; else the frame has no estimate (None)."""

    def __post_init__(self):
        if self.downscale < 1 or self.max_corners < 1 or self.block_size < 1 or self.min_inliers < 2:
            raise ValueError(f"FrameMotionConfig: expected downscale, max_corners, block_size >= 1 and "
                             f"min_inliers >= 2, got {self}")
        if not 0 < self.quality < 1 or not self.ransac_px > 0 or not self.min_distance >= 0:
            raise ValueError(f"FrameMotionConfig: expected 0 < quality < 1, ransac_px > 0, min_distance >= 0, "
                             f"got {self}")


class SparseFlowMotion:
    """``motion = SparseFlowMotion()(frame)``: the (2, 3) affine mapping the previous frame's full-resolution pixels
    into this frame's, or None (the first frame, a frame of another size, too few corners or inliers)."""

    def __init__(self, cfg: FrameMotionConfig = FrameMotionConfig()):
        self.cfg = cfg
        self._prev_grey: np.ndarray | None = None
        self._prev_pts: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the previous frame (a new sequence)."""
        self._prev_grey = self._prev_pts = None

    def _grey(self, frame: np.ndarray) -> np.ndarray:
        import cv2

        f = np.asarray(frame)
        if f.ndim == 3:
            f = cv2.cvtColor(f, cv2.COLOR_BGR2GRAY)
        elif f.ndim != 2:
            raise ValueError(f"SparseFlowMotion: expected an (H, W) or (H, W, 3) image, got shape {f.shape}")
        d = self.cfg.downscale
        if d > 1:
            f = cv2.resize(f, (f.shape[1] // d, f.shape[0] // d), interpolation=cv2.INTER_AREA)
        return f

    def _corners(self, grey: np.ndarray) -> np.ndarray | None:
        import cv2

        c = self.cfg
        return cv2.goodFeaturesToTrack(grey, maxCorners=c.max_corners, qualityLevel=c.quality,
                                       minDistance=c.min_distance, blockSize=c.block_size)  # (K, 1, 2) or None

    def __call__(self, frame: np.ndarray) -> np.ndarray | None:
        import cv2

        grey = self._grey(frame)
        prev, prev_pts = self._prev_grey, self._prev_pts
        self._prev_grey, self._prev_pts = grey, self._corners(grey)
        if prev is None or prev.shape != grey.shape or prev_pts is None or len(prev_pts) < self.cfg.min_inliers:
            return None
        pts, status, _ = cv2.calcOpticalFlowPyrLK(prev, grey, prev_pts, None)
        ok = status.reshape(-1) == 1
        if int(ok.sum()) < self.cfg.min_inliers:
            return None
        a, inliers = cv2.estimateAffinePartial2D(prev_pts[ok], pts[ok], method=cv2.RANSAC,
                                                 ransacReprojThreshold=self.cfg.ransac_px)
        if a is None or inliers is None or int(inliers.sum()) < self.cfg.min_inliers:
            return None
        a = a.astype(np.float64)  # (2, 3) in downscaled px: the linear part is scale-free, the shift is not
        a[:, 2] *= self.cfg.downscale
        return a

"""Frame sources for streaming inference: a VisDrone sequence, a folder of images, or a video file.

Every source yields ``(frame, image_rgb)`` with ``frame`` 1-based and ``image_rgb`` an ``(H, W, 3)`` uint8 RGB
array, one at a time (nothing is read ahead), so a tracker can run online on a live feed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from mttjdt.data.visdrone import VisDroneSequence, list_images, read_image
from mttjdt.errors import InputError

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm")


@dataclass(frozen=True)
class FrameSource:
    """A named stream of frames (a sequence, an image folder or a video)."""

    name: str
    path: Path
    kind: str  # "sequence" | "images" | "video"
    num_frames: int | None
    sequence: VisDroneSequence | None = None  # the VisDrone sequence (kind "sequence"), else None

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        if self.kind == "sequence":
            seq = self.sequence
            for t in range(1, seq.num_frames + 1):
                yield t, seq.image(t)
        elif self.kind == "images":
            first_shape = None
            for t, p in enumerate(list_images(self.path), start=1):
                img = read_image(p)
                if first_shape is None:
                    first_shape = img.shape
                elif img.shape != first_shape:
                    raise InputError(
                        f"frame size {img.shape[1]}x{img.shape[0]} differs from the first frame's "
                        f"{first_shape[1]}x{first_shape[0]}", p)
                yield t, img
        else:
            yield from _iter_video(self.path)


def _iter_video(path: Path) -> Iterator[tuple[int, np.ndarray]]:
    import cv2

    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise InputError("cannot open video (unsupported codec or not a video file)", path)
    try:
        t = 0
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            t += 1
            yield t, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        if t == 0:
            raise InputError("video has no readable frames", path)
    finally:
        cap.release()


def from_sequence(seq: VisDroneSequence) -> FrameSource:
    """A VisDrone sequence as a frame source."""
    return FrameSource(seq.name, seq.image_paths[0].parent, "sequence", seq.num_frames, seq)


def open_source(path: str | Path) -> FrameSource:
    """A folder of images (sorted by name) or a video file (read with OpenCV)."""
    path = Path(path)
    if path.is_dir():
        return FrameSource(path.name, path, "images", len(list_images(path)))
    if path.is_file() and path.suffix.lower() in VIDEO_SUFFIXES:
        import cv2

        cap = cv2.VideoCapture(str(path))
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
        cap.release()
        return FrameSource(path.stem, path, "video", n or None)
    if not path.exists():
        raise InputError("no such file or folder", path)
    raise InputError(f"expected a folder of images or a video file ({', '.join(VIDEO_SUFFIXES)})", path)

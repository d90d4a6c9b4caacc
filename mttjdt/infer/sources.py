"""Frame sources for streaming inference: a VisDrone sequence, a folder of images, a video file, a stream URL or a
camera.

Every source yields ``(frame, image_rgb)`` with ``frame`` 1-based and ``image_rgb`` an ``(H, W, 3)`` uint8 RGB
array, one at a time (nothing is read ahead), so a tracker can run online on a live feed.
"""

from __future__ import annotations

import math
import re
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
    path: Path | str | int  # a folder, a video file, a stream URL (kind "stream") or a camera index
    kind: str  # "sequence" | "images" | "video" | "stream"
    num_frames: int | None
    sequence: VisDroneSequence | None = None  # the VisDrone sequence (kind "sequence"), else None
    #: Frames per second, as the video or stream says (OpenCV's CAP_PROP_FPS); None where unknown (images, splits).
    frame_rate: float | None = None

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


def _capture_target(path: Path | str | int):
    """What cv2.VideoCapture is given: a camera index as an int, a URL or a file as the text itself."""
    return path if isinstance(path, int) else str(path)


def _iter_video(path: Path | str | int) -> Iterator[tuple[int, np.ndarray]]:
    import cv2

    cap = cv2.VideoCapture(_capture_target(path))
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


#: A stream address: ``scheme://...`` (rtsp, rtmp, http, https, udp, ...), given to OpenCV unchanged.
_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://")


def is_stream(text: str | Path | int) -> bool:
    """True for a camera index (``0``, ``"1"``) or a stream URL (``rtsp://...``, ``http://...``)."""
    return isinstance(text, int) or (isinstance(text, str) and (text.strip().isdigit() or bool(_URL.match(text))))


def _video_props(target) -> tuple[bool, int, float | None]:
    import cv2

    cap = cv2.VideoCapture(target)
    try:
        if not cap.isOpened():
            return False, 0, None
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        return True, max(n, 0), (fps if math.isfinite(fps) and 0 < fps <= _MAX_FPS else None)
    finally:
        cap.release()


#: A frame rate above this (or zero) from a container is not believed (some streams report 1000 or 90000).
_MAX_FPS = 240.0


def open_source(path: str | Path | int) -> FrameSource:
    """A folder of images (sorted by name), a video file, a stream URL (``rtsp://``, ``http://``, ...: given to
    OpenCV unchanged) or a camera index (``0``). Videos and streams carry their frame rate (``frame_rate``). A
    source that cannot be opened is an InputError, raised here (before any model is loaded)."""
    if is_stream(path):
        target = int(str(path).strip()) if str(path).strip().isdigit() else str(path)
        ok, n, fps = _video_props(target)
        if not ok:
            raise InputError("cannot open this stream or camera (OpenCV could not connect)", str(path))
        name = f"camera{target}" if isinstance(target, int) else re.sub(r"[^A-Za-z0-9_.-]+", "_",
                                                                        target.split("://", 1)[1]).strip("_")[:80]
        return FrameSource(name or "stream", target, "stream", n or None, frame_rate=fps)
    path = Path(path)
    if path.is_dir():
        return FrameSource(path.name, path, "images", len(list_images(path)))
    if path.is_file() and path.suffix.lower() in VIDEO_SUFFIXES:
        ok, n, fps = _video_props(str(path))
        return FrameSource(path.stem, path, "video", n or None, frame_rate=fps)
    if not path.exists():
        raise InputError("no such file or folder", path)
    raise InputError(f"expected a folder of images or a video file ({', '.join(VIDEO_SUFFIXES)})", path)




class FootageSequence:
    """A video file or an image folder seen as a sequence without annotations (``name``, ``num_frames``,
    ``image(t)``, ``annotation_path`` None), for what reads sequences by frame: ``mttjdt view --source``. A video is
    read forward; asking for an earlier frame reopens it."""

    annotation_path = None

    def __init__(self, path: str | Path):
        src = open_source(path)
        if src.kind not in ("video", "images"):
            raise InputError("expected a video file or a folder of images (a stream cannot be replayed)", str(path))
        self.source = src
        self.name = src.name
        self.num_frames = src.num_frames or sum(1 for _ in src)
        self._it = None
        self._pos = 0
        self._images = list_images(src.path) if src.kind == "images" else None

    def image(self, t: int) -> np.ndarray:
        """Frame ``t`` (1-based) as ``(H, W, 3)`` uint8 RGB."""
        if not 1 <= t <= self.num_frames:
            raise InputError(f"frame {t} is outside 1..{self.num_frames}", str(self.source.path))
        if self._images is not None:
            return read_image(self._images[t - 1])
        if self._it is None or t <= self._pos:
            self._it, self._pos = _iter_video(self.source.path), 0
        for pos, img in self._it:
            self._pos = pos
            if pos == t:
                return img
        raise InputError(f"the video ends before frame {t}", str(self.source.path))

"""An annotated video of a tracking run (``mttjdt track --video-out FILE.mp4``): every frame with its tracks' boxes,
identities and short trails, for people who want to look rather than open a viewer.

:class:`VideoAnnotator` is an ``on_frame`` hook of :func:`mttjdt.infer.stream.track_sources`: it draws each frame as
it is tracked and writes it with OpenCV. The video is written beside its path under a temporary name and moved into
place by :meth:`close` only when the run finished (an interrupted run leaves no half-written file). A track's colour
comes from its identity, so it keeps it over the video; a trail joins the track's last ``trail`` box centres, moved
into the current frame by the camera motion the tracker knew (``FrameTracks.camera_affine``) so it follows the
ground under a panning camera. OpenCV and numpy; no torch.
"""

from __future__ import annotations

import os
import tempfile
from collections import deque
from pathlib import Path

import numpy as np

from mttjdt.errors import InputError

__all__ = ["VideoAnnotator", "track_colour"]

#: Frames of trail drawn behind each track.
TRAIL_FRAMES = 30
#: Codec of the written file (mp4v: an MPEG-4 part 2 stream every OpenCV wheel can write and read).
FOURCC = "mp4v"


def track_colour(track_id: int) -> tuple[int, int, int]:
    """A stable, well-spread BGR colour for an identity (the golden-angle hue of its id)."""
    import cv2

    hue = int((track_id * 137.508) % 180)
    hsv = np.uint8([[[hue, 220, 255]]])
    b, g, r = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0]
    return int(b), int(g), int(r)


class VideoAnnotator:
    """Draw and write the frames of one source: ``VideoAnnotator(path, fps)``, then ``on_frame(src, image_rgb, out)``
    per frame, then ``close()`` (``abort()`` on failure)."""

    def __init__(self, path: str | Path, fps: float, trail: int = TRAIL_FRAMES):
        self.path = Path(path)
        if self.path.suffix.lower() not in (".mp4", ".avi", ".mov", ".mkv"):
            raise InputError("--video-out: expected a video file name (.mp4, .avi, .mov or .mkv)", self.path)
        if not fps > 0:
            raise ValueError(f"fps: expected > 0, got {fps}")
        self.fps = float(fps)
        self.trail = int(trail)
        self.frames = 0
        self._writer = None
        self._tmp: str | None = None
        self._source: str | None = None
        self._trails: dict[int, deque] = {}

    def on_frame(self, src, image_rgb: np.ndarray, out) -> None:
        import cv2

        if self._source is None:
            self._source = src.name
        elif src.name != self._source:
            raise InputError(f"--video-out writes one source's video; got a second one ({src.name}): choose one "
                             "sequence (--seq)")
        h, w = image_rgb.shape[:2]
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd, self._tmp = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=self.path.suffix,
                                             dir=self.path.parent)
            os.close(fd)
            self._writer = cv2.VideoWriter(self._tmp, cv2.VideoWriter_fourcc(*FOURCC), self.fps, (w, h))
            if not self._writer.isOpened():
                self.abort()
                raise InputError("cannot write this video (OpenCV has no encoder for it)", self.path)
        frame = cv2.cvtColor(image_rgb, cv2.COLOR_RGB2BGR)
        self._draw(frame, out.tracks)
        self._writer.write(frame)
        self.frames += 1

    def _draw(self, frame: np.ndarray, tracks) -> None:
        import cv2

        a = getattr(tracks, "camera_affine", None)
        if a is not None:  # earlier trail points into this frame's pixels
            for q in self._trails.values():
                if q:
                    pts = np.asarray(q, np.float64) @ a[:, :2].T + a[:, 2]  # (L, 2)
                    q.clear()
                    q.extend(map(tuple, pts))
        live = set()
        for tid, box in zip(tracks.ids.tolist(), np.asarray(tracks.boxes_xyxy).reshape(-1, 4)):
            live.add(tid)
            colour = track_colour(tid)
            x1, y1, x2, y2 = (int(round(v)) for v in box)
            cv2.rectangle(frame, (x1, y1), (x2, y2), colour, 2)
            cv2.putText(frame, str(tid), (x1, max(y1 - 4, 10)), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1,
                        cv2.LINE_AA)
            q = self._trails.setdefault(tid, deque(maxlen=self.trail))
            q.append((0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])))
            if len(q) > 1:
                cv2.polylines(frame, [np.round(np.asarray(q)).astype(np.int32).reshape(-1, 1, 2)], False, colour, 1,
                              cv2.LINE_AA)
        for tid in [k for k in self._trails if k not in live]:  # a track not shown this frame: its trail ends
            del self._trails[tid]

    def close(self) -> Path | None:
        """Finish the file and move it into place; the path, or None when no frame was written."""
        if self._writer is None:
            return None
        self._writer.release()
        self._writer = None
        os.replace(self._tmp, self.path)
        self._tmp = None
        return self.path

    def abort(self) -> None:
        """Drop the unfinished file (an interrupted or failed run)."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        if self._tmp is not None and os.path.exists(self._tmp):
            os.unlink(self._tmp)
        self._tmp = None

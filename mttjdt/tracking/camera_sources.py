"""Where a sequence's camera motion comes from: a file, the paired boxes, the frames, or the detections themselves.

``--camera-motion`` of ``mttjdt track-dets`` (:func:`plan_camera_motion`):

``auto`` (the default)  the best source at hand, in this order: a camera-motion file found beside the detections
                        (:func:`find_gmc_file`); the detections' paired boxes (the chain reads the motion off them);
                        the frames (``--frames DIR``: sparse optical flow, :mod:`mttjdt.tracking.frame_motion`); the
                        boxes alone (the tracker's ``detection_motion``, :mod:`mttjdt.tracking.box_motion`).
``file`` / a path       a GMC file (``index a11 a12 tx a21 a22 ty``, 0-based index; VisDrone / BoT-SORT layout) or a
                        folder of ``GMC-<sequence>.txt``; read strictly (:func:`~mttjdt.data.camera_motion.read_gmc_frames`).
``frames``              the frames, needs ``--frames``; a frame that is missing falls back to the boxes (said once).
``detections``          the boxes alone, even where paired boxes exist (they are not used).
``none``                no compensation of any kind: no file, no frames, no estimate from the boxes, and the chain
                        associates but does not correct the predictions (``chain_mode="motion"`` -> ``"max"``).

The plan says which source was used (``source``), and why, for the run's metadata. Reading images needs OpenCV; no
torch.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mttjdt.errors import InputError

__all__ = ["CAMERA_MOTION_CHOICES", "CameraMotionPlan", "find_gmc_file", "find_frames", "plan_camera_motion"]

#: The named values of ``--camera-motion`` (anything else is a file or folder).
CAMERA_MOTION_CHOICES = ("auto", "none", "detections", "frames")


@dataclass(frozen=True)
class CameraMotionPlan:
    """How one sequence is tracked for camera motion."""

    #: ``file``, ``paired``, ``frames``, ``detections`` or ``none``.
    source: str
    #: Why (what was found or asked), one line for the console and the metadata.
    reason: str
    #: ``file``: the motions of frames 1..F ``(F, 2, 3)``.
    affines: np.ndarray | None = None
    #: ``file``: the file read.
    path: Path | None = None
    #: ``frames``: the sequence's images in frame order (frame t = images[t - 1]).
    frames: tuple[Path, ...] = ()
    #: Whether the detections' paired boxes go to the tracker.
    use_pairs: bool = True

    def tracker_config(self, cfg):
        """The tracker settings this plan needs: ``none`` turns every estimate off (and the chain's correction)."""
        if self.source == "none":
            return dataclasses.replace(cfg, detection_motion=False,
                                       chain_mode="max" if cfg.chain_mode == "motion" else cfg.chain_mode)
        return cfg

    def metadata(self) -> dict:
        return {"source": self.source, "reason": self.reason, "file": None if self.path is None else str(self.path),
                "frames": len(self.frames) if self.frames else None}


def find_gmc_file(name: str, dets_path: Path) -> Path | None:
    """``GMC-<name>.txt`` next to the detection file, in a ``camera_motion/`` folder beside it, or in the
    ``camera_motion/`` folder of the split or MOTChallenge folder above it (``<split>/camera_motion/``,
    ``<seq>/det/det.txt`` -> ``<seq>/../camera_motion/``); None when there is none."""
    dets_path = Path(dets_path)
    here = dets_path.parent
    for folder in (here, here / "camera_motion", here.parent / "camera_motion", here.parent.parent / "camera_motion"):
        p = folder / f"GMC-{name}.txt"
        if p.is_file():
            return p
    return None


def find_frames(name: str, frames_dir: Path) -> tuple[Path, ...]:
    """The images of sequence ``name`` under ``frames_dir`` (``<dir>/<name>/``, ``<dir>/sequences/<name>/`` or the
    folder itself when it holds images), in frame order; () when there are none."""
    from mttjdt.data.visdrone import list_images

    frames_dir = Path(frames_dir)
    for folder in (frames_dir / name, frames_dir / "sequences" / name, frames_dir):
        if folder.is_dir():
            imgs = list_images(folder)
            if imgs:
                return tuple(imgs)
    return ()


def plan_camera_motion(choice: str, name: str, dets_path: Path, num_frames: int, length_known: bool,
                       has_pairs: bool, frames_dir: Path | None = None) -> CameraMotionPlan:
    """The plan of ``--camera-motion choice`` for sequence ``name`` (module doc). ``num_frames``: frames tracked;
    ``length_known``: it is the sequence's real length (seqinfo.ini, ``--num-frames``), so a file running past it
    is an error. A bad or mismatching file, ``frames`` without frames, a path that does not exist: InputError."""
    from mttjdt.data.camera_motion import read_gmc_frames

    def from_file(path: Path, why: str) -> CameraMotionPlan:
        return CameraMotionPlan("file", why, affines=read_gmc_frames(path, num_frames, length_known), path=path)

    if choice == "none":
        return CameraMotionPlan("none", "asked (--camera-motion none)", use_pairs=has_pairs)
    if choice == "detections":
        return CameraMotionPlan("detections", "asked (--camera-motion detections)", use_pairs=False)
    if choice == "frames":
        if frames_dir is None:
            raise InputError("--camera-motion frames needs --frames DIR (the sequences' images)")
        frames = find_frames(name, frames_dir)
        if not frames:
            raise InputError(f"no images of sequence {name} (looked in {name}/, sequences/{name}/ and the folder)",
                             frames_dir)
        return CameraMotionPlan("frames", f"asked: sparse optical flow on {len(frames)} images", frames=frames)
    if choice == "auto":
        found = find_gmc_file(name, dets_path)
        if found is not None:
            return from_file(found, f"found {found}")
        if has_pairs:
            return CameraMotionPlan("paired", "the detections carry paired boxes (the chain reads the motion)")
        if frames_dir is not None:
            frames = find_frames(name, frames_dir)
            if frames:
                return CameraMotionPlan("frames", f"sparse optical flow on {len(frames)} images", frames=frames)
        return CameraMotionPlan("detections", "no file, paired boxes or frames: estimated from the boxes",
                                use_pairs=False)
    path = Path(choice)
    if path.is_dir():
        p = path / f"GMC-{name}.txt"
        if not p.is_file():
            raise InputError(f"no camera-motion file GMC-{name}.txt for sequence {name}", path)
        return from_file(p, f"given {p}")
    if path.is_file():
        return from_file(path, f"given {path}")
    raise InputError(f"--camera-motion: expected one of {list(CAMERA_MOTION_CHOICES)} or a GMC file or folder; "
                     "this path does not exist", path)

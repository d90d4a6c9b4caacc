"""Synthetic detections with paired boxes from synthetic ground-truth tracks (tests, benchmarks, ablations).

A scene of small UAV-like objects moving with noisy constant velocity, some in pairs that cross each other, seen
by a camera that drifts and now and then jerks. A simulated joint detector reports, per frame, each visible object
with probability ``p_detect`` (a noisy box, a score, the class and a noisy *paired box*: the object's box in the
previous frame), some of them with a low score (blur, partial occlusion), objects hidden for whole stretches
(occlusions of random length), and false positives. Everything is drawn from one ``numpy`` generator: a seed
gives the same sequence on every machine.

Shape legend per frame: N detections, G ground-truth objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SynthFrame", "SynthSequence", "synth_sequence"]


@dataclass(frozen=True)
class SynthFrame:
    boxes_xyxy: np.ndarray  # (N, 4) detections
    scores: np.ndarray  # (N,)
    classes: np.ndarray  # (N,) int64
    prev_boxes_xyxy: np.ndarray  # (N, 4) paired boxes in the previous frame (NaN rows: none)
    det_gt_ids: np.ndarray  # (N,) int64 ground-truth id of each detection, -1 for false positives
    gt_ids: np.ndarray  # (G,) int64 objects present (visible or occluded) in this frame
    gt_boxes_xyxy: np.ndarray  # (G, 4)
    gt_visible: np.ndarray  # (G,) bool, False while the object is occluded
    camera_affine: np.ndarray  # (2, 3) maps previous-frame pixels to this frame


@dataclass(frozen=True)
class SynthSequence:
    frames: list[SynthFrame] = field(default_factory=list)
    width: int = 1920
    height: int = 1080

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def num_detections(self) -> int:
        return sum(len(f.scores) for f in self.frames)


def synth_sequence(
    num_frames: int = 100,
    num_objects: int = 30,
    seed: int = 0,
    width: int = 1920,
    height: int = 1080,
    size_range: tuple[float, float] = (16.0, 60.0),
    speed: float = 2.0,
    p_detect: float = 0.92,
    p_low: float = 0.08,
    p_occlusion_start: float = 0.01,
    max_occlusion: int = 25,
    fp_per_frame: float = 1.0,
    box_noise: float = 0.04,
    pair_noise: float = 0.06,
    crossing_pairs: int = 3,
    camera_jitter: float = 0.5,
    p_camera_jerk: float = 0.02,
    camera_jerk: float = 25.0,
    num_classes: int = 4,
    camera_affines: np.ndarray | None = None,
    mean_lifetime: float | None = None,
) -> SynthSequence:
    """One synthetic sequence; ``num_objects`` objects are alive at any time (a leaving object is replaced).

    ``box_noise`` / ``pair_noise``: standard deviation of the detection / paired-box corners, relative to the
    object's size. ``camera_jerk``: size in pixels of a sudden camera translation (probability ``p_camera_jerk``
    per frame). ``camera_affines`` (F, 2, 3): the camera motion of each frame instead (e.g. a real GMC file: row
    ``t-1`` maps frame ``t-1``'s pixels into frame ``t``; row 0 is ignored): centres map by the full affine,
    velocities by its linear part, sizes scale by ``sqrt(|det|)``. ``mean_lifetime``: objects also end (and are
    replaced) after an exponential number of frames with this mean (None: only when they leave the image).
    The random draws of a sequence without these two options are unchanged.
    """
    rng = np.random.default_rng(seed)
    lo, hi = size_range
    next_id = 1

    def spawn(k: int, frame_border: bool):
        nonlocal next_id
        wh = rng.uniform(lo, hi, size=(k, 2))  # (k, 2)
        c = np.stack([rng.uniform(0, width, k), rng.uniform(0, height, k)], axis=1)  # (k, 2)
        v = rng.normal(0.0, speed, size=(k, 2))  # (k, 2)
        ids = np.arange(next_id, next_id + k)
        next_id += k
        return ids, c, wh, v

    ids, cen, wh, vel = spawn(num_objects, False)
    cls = rng.integers(1, num_classes + 1, size=num_objects)
    # Crossing pairs: object 2i+1 starts beside object 2i and moves through it.
    for p in range(min(crossing_pairs, num_objects // 2)):
        a, b = 2 * p, 2 * p + 1
        v = rng.normal(0, 1, 2)
        v = 2.5 * v / (np.linalg.norm(v) + 1e-9)
        vel[a] = v
        vel[b] = -v
        cen[b] = cen[a] + v * rng.uniform(12, 20)
        wh[b] = wh[a] * rng.uniform(0.9, 1.1, 2)
    occluded_until = np.zeros(num_objects, dtype=np.int64)
    prev_box = {}  # gt id -> box in the previous frame (image coordinates of that frame)
    frames: list[SynthFrame] = []
    cam = np.zeros(2)
    for t in range(1, num_frames + 1):
        # Camera: this frame's translation of the whole image (previous -> current pixels).
        shift = rng.normal(0.0, camera_jitter, 2)
        if t > 1 and rng.random() < p_camera_jerk:
            ang = rng.uniform(0, 2 * np.pi)
            shift += camera_jerk * np.array([np.cos(ang), np.sin(ang)])
        if t == 1:
            shift[:] = 0.0
        affine = np.array([[1.0, 0.0, shift[0]], [0.0, 1.0, shift[1]]])
        if camera_affines is not None:
            affine = np.asarray(camera_affines[t - 1], dtype=np.float64) if t > 1 else np.eye(2, 3)
        cam += shift
        # Objects move (world frame), velocities wander a little.
        if t > 1:
            vel += rng.normal(0.0, 0.1 * speed, vel.shape)
            if camera_affines is None:
                cen = cen + vel + shift  # world motion plus camera motion, in image coordinates
            else:
                lin = affine[:, :2]
                cen = cen @ lin.T + affine[:, 2] + vel
                vel = vel @ lin.T
                wh = wh * float(np.sqrt(abs(np.linalg.det(lin))))
        # Replace objects that left the image (or, with mean_lifetime, whose time is up).
        gone = (cen[:, 0] < -hi) | (cen[:, 0] > width + hi) | (cen[:, 1] < -hi) | (cen[:, 1] > height + hi)
        if mean_lifetime is not None and t > 1:
            gone |= rng.random(num_objects) < 1.0 / mean_lifetime
        if np.any(gone):
            k = int(gone.sum())
            nids, nc, nwh, nv = spawn(k, True)
            ids = ids.copy()
            ids[gone], cen[gone], wh[gone], vel[gone] = nids, nc, nwh, nv
            cls[gone] = rng.integers(1, num_classes + 1, size=k)
            occluded_until[gone] = 0
        boxes = np.concatenate([cen - wh / 2, cen + wh / 2], axis=1)  # (G, 4)
        start_occ = (rng.random(num_objects) < p_occlusion_start) & (occluded_until < t)
        occluded_until[start_occ] = t + rng.integers(1, max_occlusion + 1, size=int(start_occ.sum()))
        visible = occluded_until < t
        seen = visible & (rng.random(num_objects) < p_detect)
        idx = np.flatnonzero(seen)
        size = wh[idx][:, [0, 1, 0, 1]]  # (n, 4)
        det = boxes[idx] + rng.normal(0.0, box_noise, (len(idx), 4)) * size
        score = rng.uniform(0.55, 0.98, len(idx))
        low = rng.random(len(idx)) < p_low
        score[low] = rng.uniform(0.15, 0.5, int(low.sum()))
        pb = np.full((len(idx), 4), np.nan)
        for k, g in enumerate(ids[idx].tolist()):
            if g in prev_box:
                pb[k] = prev_box[g] + rng.normal(0.0, pair_noise, 4) * size[k]
        n_fp = rng.poisson(fp_per_frame)
        fp_c = np.stack([rng.uniform(0, width, n_fp), rng.uniform(0, height, n_fp)], axis=1)
        fp_wh = rng.uniform(lo, hi, (n_fp, 2))
        fp = np.concatenate([fp_c - fp_wh / 2, fp_c + fp_wh / 2], axis=1)  # (n_fp, 4)
        fp_prev = fp + rng.normal(0.0, 3.0, (n_fp, 4))
        all_boxes = np.concatenate([det, fp], axis=0)
        order = rng.permutation(len(all_boxes))  # detectors do not sort by identity
        frames.append(SynthFrame(
            boxes_xyxy=all_boxes[order],
            scores=np.concatenate([score, rng.uniform(0.12, 0.75, n_fp)])[order],
            classes=np.concatenate([cls[idx], rng.integers(1, num_classes + 1, n_fp)]).astype(np.int64)[order],
            prev_boxes_xyxy=np.concatenate([pb, fp_prev], axis=0)[order],
            det_gt_ids=np.concatenate([ids[idx], -np.ones(n_fp, np.int64)]).astype(np.int64)[order],
            gt_ids=ids.astype(np.int64).copy(),
            gt_boxes_xyxy=boxes,
            gt_visible=visible.copy(),
            camera_affine=affine,
        ))
        prev_box = {int(g): boxes[k].copy() for k, g in enumerate(ids.tolist())}
    return SynthSequence(frames=frames, width=width, height=height)

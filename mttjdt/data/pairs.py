"""Training pairs ``(t-k, t)`` from a VisDrone split, with paired targets and pair-consistent augmentation.

Each item is a frame ``t >= 2`` of a sequence and a previous frame ``t-k`` (k uniform in
``1..min(max_frame_gap, t-1)``; paper: within 3 frames). Objects are matched across the two frames by
annotation id:

- an id present in both frames gives one paired box ``(2, 4)`` with ``present = (True, True)``;
- an id only in frame t gets ``present = (False, True)`` (its t-1 row is zeros): it is a detection target at t
  with ID target 0 and no t-1 regression;
- an id only in frame t-1 gets ``present = (True, False)``: it left the scene and is no target at t (kept so the
  loss code sees the whole pair; it contributes nothing).

Annotations with score 0 (to be ignored), category-0 regions and category-11 "others" of frame t become
``ignored_xyxy`` (no loss there). Augmentation (paper Sec. IV-C) draws its parameters once per pair and applies
them identically to both frames, their boxes and the ignored regions: random scale (0.5-1.2), random crop
(a window of 0.3-0.9 of each side, with ``crop_prob``), an optional fixed output window (random crops of
``output_size`` for CPU training), horizontal flip, photometric distortion (brightness, contrast, saturation,
hue). After cropping, a box keeping less than ``min_visible_fraction`` of its area (or thinner than
``min_box_size``) stops being present in that frame; if that happens at t, its visible remainder becomes an
ignored region (neither a positive nor a negative).

Randomness comes only from ``numpy.random.default_rng((seed, epoch, index))``: an item is a pure function of its
key, so runs are reproducible and resumable at any position, with any number of loader workers. Keys are an
index or an ``(epoch, index)`` tuple.

Item (dict): ``images`` uint8 Tensor[2, 3, H, W] (t-1, t) RGB; ``boxes_xyxy`` float32 Tensor[M, 2, 4];
``present`` bool Tensor[M, 2]; ``classes`` int64 Tensor[M] model classes 0..9; ``ids`` int64 Tensor[M];
``ignored_xyxy`` float32 Tensor[K, 4] (frame t); ``key`` (sequence name, t-k, t).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from mttjdt.data.categories import ALL_CLASSES, CATEGORY_NAMES
from mttjdt.data.visdrone import VisDroneSplit, open_split, read_image

__all__ = ["AugmentConfig", "PairConfig", "PairDataset", "collate_pairs", "pair_transform"]


@dataclass(frozen=True)
class AugmentConfig:
    """Augmentations (paper Sec. IV-C); set ``enabled=False`` for evaluation pairs."""

    enabled: bool = True
    #: Random scale of the whole frame (paper: 0.5-1.2). Lower bounds shrink small objects below the stride.
    scale_range: tuple[float, float] = (0.5, 1.2)
    #: Probability of the random crop window.
    crop_prob: float = 0.5
    #: Side length of the random crop window as a fraction of the (scaled) frame's side (paper: 0.3-0.9).
    crop_fraction: tuple[float, float] = (0.3, 0.9)
    #: > 0: cut a random fixed ``output_size`` x ``output_size`` window (padded with the mean colour where the frame
    #: is smaller) - fixed-size batches for CPU training. 0: keep the window's own size.
    output_size: int = 0
    #: With ``output_size`` > 0: probability that the window is centred on one object of frame t (jittered by up to
    #: ``object_centred_jitter`` of the window side) instead of placed uniformly. 0 = uniform windows (today's);
    #: raising it puts more objects, and more of the chosen ones, in every crop (a rare-class object only when
    #: ``class_balance_power`` > 0). Frames without objects fall back to a uniform window.
    object_centred_prob: float = 0.0
    object_centred_jitter: float = 0.35
    #: How the centring object is chosen: with weight ``share_c ** -class_balance_power``, ``share_c`` its class's
    #: share of the split's boxes. 0 = every object alike (so mostly cars); 1 = every class alike; between them,
    #: e.g. 0.5, square-root balancing (as repeat-factor sampling). Raising it shows rare classes more often.
    class_balance_power: float = 0.0
    #: Probability of a horizontal flip.
    flip_prob: float = 0.5
    #: Probability of each photometric change (brightness, contrast, saturation, hue), as mmdet's distortion.
    photometric_prob: float = 0.5
    brightness_delta: float = 32.0
    contrast_range: tuple[float, float] = (0.5, 1.5)
    saturation_range: tuple[float, float] = (0.5, 1.5)
    hue_delta_deg: float = 18.0
    #: A cropped box keeping less than this fraction of its area is no longer present in that frame.
    min_visible_fraction: float = 0.3
    #: Boxes thinner than this (pixels, after the transform) are not present.
    min_box_size: float = 2.0

    def __post_init__(self):
        lo, hi = self.scale_range
        if not 0 < lo <= hi:
            raise ValueError("scale_range must satisfy 0 < low <= high")
        clo, chi = self.crop_fraction
        if not 0 < clo <= chi <= 1:
            raise ValueError("crop_fraction must satisfy 0 < low <= high <= 1")
        if self.output_size < 0:
            raise ValueError("output_size must be >= 0")
        if not 0.0 <= self.object_centred_prob <= 1.0 or not 0.0 <= self.object_centred_jitter <= 0.5:
            raise ValueError("object_centred_prob must lie in [0, 1] and object_centred_jitter in [0, 0.5]")
        if self.class_balance_power < 0:
            raise ValueError("class_balance_power must be >= 0")


@dataclass(frozen=True)
class PairConfig:
    """How pairs are drawn."""

    #: k of (t-k, t) is drawn in 1..max_frame_gap (paper: 3). 1 = adjacent frames only.
    max_frame_gap: int = 3
    #: Use every n-th frame as t (1 = all); larger values make an epoch shorter.
    frame_step: int = 1
    augment: AugmentConfig = field(default_factory=AugmentConfig)

    def __post_init__(self):
        if self.max_frame_gap < 1 or self.frame_step < 1:
            raise ValueError("max_frame_gap and frame_step must be >= 1")


def _transform_boxes(boxes: np.ndarray, s: float, ox: float, oy: float, flip: bool, out_w: int) -> np.ndarray:
    b = boxes.astype(np.float64) * s
    b[:, 0::2] -= ox
    b[:, 1::2] -= oy
    if flip:
        b = np.stack([out_w - b[:, 2], b[:, 1], out_w - b[:, 0], b[:, 3]], axis=1)
    return b


def pair_transform(rng: np.random.Generator, width: int, height: int, cfg: AugmentConfig,
                   centres_xy: np.ndarray | None = None, weights: np.ndarray | None = None) -> dict:
    """Draw one pair's geometric transform: scale s, window origin (ox, oy) in scaled pixels, output size, flip.

    ``centres_xy`` (N, 2): centres of frame t's objects (original pixels) and ``weights`` (N,) their selection
    weights, for object-centred windows (``cfg.object_centred_prob``); no extra random numbers are drawn when that
    probability is 0, so uniform-window runs are unchanged.
    """
    if not cfg.enabled:
        return {"s": 1.0, "ox": 0.0, "oy": 0.0, "out_w": width, "out_h": height, "flip": False, "photo": None}
    s = float(rng.uniform(*cfg.scale_range))
    sw, sh = width * s, height * s
    x0, y0, ww, wh = 0.0, 0.0, sw, sh
    if rng.random() < cfg.crop_prob:
        ww = sw * float(rng.uniform(*cfg.crop_fraction))
        wh = sh * float(rng.uniform(*cfg.crop_fraction))
        x0 = float(rng.uniform(0, sw - ww))
        y0 = float(rng.uniform(0, sh - wh))
    if cfg.output_size > 0:
        o = cfg.output_size
        centred = (cfg.object_centred_prob > 0 and centres_xy is not None and len(centres_xy) > 0
                   and rng.random() < cfg.object_centred_prob)
        if centred:
            w = np.asarray(weights, dtype=np.float64) if weights is not None else np.ones(len(centres_xy))
            cx, cy = np.asarray(centres_xy, dtype=np.float64)[int(rng.choice(len(w), p=w / w.sum()))] * s
            jx, jy = rng.uniform(-cfg.object_centred_jitter, cfg.object_centred_jitter, size=2) * o
            # centre the window on the object (+ jitter), kept inside the crop window where it is larger
            x0 = float(np.clip(cx + jx - o / 2, x0, x0 + ww - o)) if ww > o else x0 - float(rng.uniform(0, o - ww))
            y0 = float(np.clip(cy + jy - o / 2, y0, y0 + wh - o)) if wh > o else y0 - float(rng.uniform(0, o - wh))
        else:
            # a random o x o window over the crop window (or the window inside it when smaller)
            x0 = x0 + float(rng.uniform(0, ww - o)) if ww > o else x0 - float(rng.uniform(0, o - ww))
            y0 = y0 + float(rng.uniform(0, wh - o)) if wh > o else y0 - float(rng.uniform(0, o - wh))
        out_w = out_h = o
    else:
        out_w, out_h = max(1, int(round(ww))), max(1, int(round(wh)))
    flip = bool(rng.random() < cfg.flip_prob)
    photo = {
        "brightness": float(rng.uniform(-cfg.brightness_delta, cfg.brightness_delta)) if rng.random() < cfg.photometric_prob else None,
        "contrast": float(rng.uniform(*cfg.contrast_range)) if rng.random() < cfg.photometric_prob else None,
        "saturation": float(rng.uniform(*cfg.saturation_range)) if rng.random() < cfg.photometric_prob else None,
        "hue": float(rng.uniform(-cfg.hue_delta_deg, cfg.hue_delta_deg)) if rng.random() < cfg.photometric_prob else None,
    }
    return {"s": s, "ox": x0, "oy": y0, "out_w": out_w, "out_h": out_h, "flip": flip, "photo": photo}


def _warp(img: np.ndarray, tf: dict, fill: tuple[int, int, int]) -> np.ndarray:
    import cv2

    s, ox, oy, out_w, out_h = tf["s"], tf["ox"], tf["oy"], tf["out_w"], tf["out_h"]
    if s == 1.0 and ox == 0 and oy == 0 and (out_w, out_h) == (img.shape[1], img.shape[0]) and not tf["flip"]:
        return img
    # Boxes use continuous coordinates (pixel i spans [i, i+1)); OpenCV puts pixel i's centre at i. In OpenCV's
    # coordinates u = s * x - ox becomes u_px = s * x_px + 0.5 * (s - 1) - ox, and the flip u' = out_w - u becomes
    # u'_px = -s * x_px + out_w + ox - 0.5 * (s + 1).
    ty = 0.5 * (s - 1) - oy
    if tf["flip"]:
        m = np.array([[-s, 0, out_w + ox - 0.5 * (s + 1)], [0, s, ty]], dtype=np.float64)
    else:
        m = np.array([[s, 0, 0.5 * (s - 1) - ox], [0, s, ty]], dtype=np.float64)
    interp = cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR
    return cv2.warpAffine(img, m, (out_w, out_h), flags=interp, borderMode=cv2.BORDER_CONSTANT, borderValue=fill)


def _photometric(img: np.ndarray, photo: dict | None) -> np.ndarray:
    if not photo or all(v is None for v in photo.values()):
        return img
    import cv2

    x = img.astype(np.float32)
    if photo["brightness"] is not None:
        x += photo["brightness"]
    if photo["contrast"] is not None:
        x *= photo["contrast"]
    if photo["saturation"] is not None or photo["hue"] is not None:
        hsv = cv2.cvtColor(np.clip(x, 0, 255) / 255.0, cv2.COLOR_RGB2HSV)  # H in degrees 0..360
        if photo["saturation"] is not None:
            hsv[..., 1] = np.clip(hsv[..., 1] * photo["saturation"], 0, 1)
        if photo["hue"] is not None:
            hsv[..., 0] = (hsv[..., 0] + photo["hue"]) % 360.0
        x = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB) * 255.0
    return np.clip(x, 0, 255).astype(np.uint8)


class PairDataset(Dataset):
    """Frame pairs of a VisDrone split (see the module docstring for items, keys and augmentation)."""

    def __init__(self, split: VisDroneSplit | str | Path, cfg: PairConfig | None = None, seed: int = 0,
                 fill_rgb: tuple[int, int, int] = (124, 116, 104)):
        self.split = split if isinstance(split, VisDroneSplit) else open_split(split)
        self.cfg = cfg or PairConfig()
        self.seed = int(seed)
        self.fill = tuple(int(v) for v in fill_rgb)
        self._ann = [seq.annotations() for seq in self.split.sequences]
        self.index: list[tuple[int, int]] = [
            (si, t) for si, seq in enumerate(self.split.sequences) for t in range(2, seq.num_frames + 1, self.cfg.frame_step)
        ]
        #: Weight of each class (index = VisDrone category) for choosing the centring object:
        #: share ** -class_balance_power over the split's scored boxes (classes never seen get weight 0).
        n_cat = len(CATEGORY_NAMES)
        counts = np.zeros(n_cat, dtype=np.float64)
        for ann in self._ann:
            rows = ann.rows
            scored = (rows[:, 6] > 0) & np.isin(rows[:, 7], ALL_CLASSES)
            counts += np.bincount(rows[scored, 7].astype(np.int64), minlength=n_cat)[:n_cat]
        share = counts / max(counts.sum(), 1.0)
        self.class_weights = np.where(share > 0, np.power(np.maximum(share, 1e-12), -self.cfg.augment.class_balance_power), 0.0)

    def __len__(self) -> int:
        return len(self.index)

    def rng(self, epoch: int, index: int) -> np.random.Generator:
        return np.random.default_rng((self.seed, int(epoch), int(index)))

    def __getitem__(self, key) -> dict:
        epoch, index = (0, key) if not isinstance(key, (tuple, list)) else (int(key[0]), int(key[1]))
        if not 0 <= index < len(self.index):
            raise IndexError(f"pair index {index} out of range 0..{len(self.index) - 1}")
        rng = self.rng(epoch, index)
        si, t = self.index[index]
        seq = self.split.sequences[si]
        k = int(rng.integers(1, min(self.cfg.max_frame_gap, t - 1) + 1))
        tp = t - k
        fa_p, fa_c = self._ann[si].frame(tp), self._ann[si].frame(t)
        aug = self.cfg.augment
        if aug.enabled and aug.output_size > 0 and aug.object_centred_prob > 0:
            keep = fa_c.scores > 0
            b = fa_c.boxes_xyxy[keep]
            tf = pair_transform(rng, seq.width, seq.height, aug, centres_xy=0.5 * (b[:, :2] + b[:, 2:]),
                                weights=self.class_weights[fa_c.classes[keep]])
        else:
            tf = pair_transform(rng, seq.width, seq.height, aug)
        imgs = [_photometric(_warp(read_image(seq.image_paths[f - 1]), tf, self.fill), tf["photo"]) for f in (tp, t)]

        # objects by id over both frames; score-0 annotations are ignored regions, not objects
        keep_p = fa_p.scores > 0
        keep_c = fa_c.scores > 0
        ids = np.union1d(fa_p.ids[keep_p], fa_c.ids[keep_c]).astype(np.int64)
        m = len(ids)
        boxes = np.zeros((m, 2, 4))  # (M, 2, 4)
        present = np.zeros((m, 2), dtype=bool)
        classes = np.zeros(m, dtype=np.int64)
        for f, fa, keep in ((0, fa_p, keep_p), (1, fa_c, keep_c)):
            pos = np.searchsorted(ids, fa.ids[keep])
            boxes[pos, f] = fa.boxes_xyxy[keep]
            present[pos, f] = True
            if f == 0:
                classes[pos] = fa.classes[keep] - 1
        pos_c = np.searchsorted(ids, fa_c.ids[keep_c])
        classes[pos_c] = fa_c.classes[keep_c] - 1  # the current frame's class wins
        ignored = np.concatenate([fa_c.ignored_xyxy, fa_c.others_xyxy, fa_c.boxes_xyxy[~keep_c]], axis=0)

        out_w, out_h = tf["out_w"], tf["out_h"]
        args = (tf["s"], tf["ox"], tf["oy"], tf["flip"], out_w)
        extra_ignored = []
        for f in (0, 1):
            if m == 0:
                break
            b = _transform_boxes(boxes[:, f], *args)  # (M, 4)
            area = np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None)
            c = b.copy()
            c[:, 0::2] = np.clip(c[:, 0::2], 0, out_w)
            c[:, 1::2] = np.clip(c[:, 1::2], 0, out_h)
            cw, ch = c[:, 2] - c[:, 0], c[:, 3] - c[:, 1]
            carea = np.clip(cw, 0, None) * np.clip(ch, 0, None)
            vis = np.divide(carea, area, out=np.zeros_like(area), where=area > 0)
            ok = (vis >= self.cfg.augment.min_visible_fraction) & (cw >= self.cfg.augment.min_box_size) & (ch >= self.cfg.augment.min_box_size)
            if f == 1:
                lost = present[:, 1] & ~ok & (carea > 0)
                extra_ignored.append(c[lost])
            present[:, f] &= ok
            boxes[:, f] = np.where(present[:, f, None], c, 0.0)
        if len(ignored):
            ig = _transform_boxes(ignored, *args)
            ig[:, 0::2] = np.clip(ig[:, 0::2], 0, out_w)
            ig[:, 1::2] = np.clip(ig[:, 1::2], 0, out_h)
            ignored = ig[(ig[:, 2] > ig[:, 0]) & (ig[:, 3] > ig[:, 1])]
        ignored = np.concatenate([ignored.reshape(-1, 4)] + extra_ignored, axis=0)
        alive = present.any(axis=1)
        images = torch.from_numpy(np.stack(imgs)).permute(0, 3, 1, 2).contiguous()  # (2, H, W, 3) -> (2, 3, H, W)
        return {
            "images": images,
            "boxes_xyxy": torch.from_numpy(boxes[alive]).float(),
            "present": torch.from_numpy(present[alive]),
            "classes": torch.from_numpy(classes[alive]),
            "ids": torch.from_numpy(ids[alive]),
            "ignored_xyxy": torch.from_numpy(ignored).float().reshape(-1, 4),
            "key": (seq.name, tp, t),
        }


def collate_pairs(items: list[dict], size_divisor: int = 32, fill_rgb: tuple[int, int, int] = (124, 116, 104)) -> dict:
    """Batch items: images padded (bottom/right, ``fill_rgb``) to a common size, a multiple of ``size_divisor``.

    Returns ``images`` uint8 Tensor[B, 2, 3, H, W], ``pad_mask`` bool Tensor[B, H, W] (True = real pixels) and
    per-item lists for the targets.
    """
    h = max(it["images"].shape[-2] for it in items)
    w = max(it["images"].shape[-1] for it in items)
    h, w = -(-h // size_divisor) * size_divisor, -(-w // size_divisor) * size_divisor
    imgs = torch.tensor(fill_rgb, dtype=torch.uint8).view(1, 1, 3, 1, 1).repeat(len(items), 2, 1, h, w)
    valid = torch.zeros((len(items), h, w), dtype=torch.bool)
    for i, it in enumerate(items):
        ih, iw = it["images"].shape[-2:]
        imgs[i, :, :, :ih, :iw] = it["images"]
        valid[i, :ih, :iw] = True
    out = {"images": imgs, "pad_mask": valid}
    for k in ("boxes_xyxy", "present", "classes", "ids", "ignored_xyxy", "key"):
        out[k] = [it[k] for it in items]
    return out

"""Decoding the raw FCOSx outputs into paired detections, and (soft-)NMS over paired boxes — pure numpy.

This module must not import torch: the ONNX engine runs it on onnxruntime's numpy outputs.

Shapes: L locations, C = 10 classes, N detections. Raw outputs of one image: ``cls_logits`` (L, C),
``id_logits`` (L, 1), ``reg`` (L, 8) distances (l, t, r, b) of the t-1 box then of the t box from the same location
in padded-input pixels, ``ctr`` (L, 1). ``points`` (L, 2) xy and ``strides`` (L,) from ``MTTJDT.locations``.

Scores: ``sigmoid(cls)`` of the best class per location, ``sqrt(sigmoid(cls) * sigmoid(ctr))`` when the model
trains a quality output (BM's centre-ness, or the IoU prediction of ``ModelConfig.iou_quality``). Suppression (M3, Algorithm 1 line 16) is Gaussian soft-NMS over paired boxes: the overlap
of two pairs is the mean of their IoU at t-1 and at t; each remaining pair's score is multiplied by
``exp(-overlap**2 / sigma)`` when a higher pair is kept, and a pair whose overlap with a kept pair exceeds the
overlap threshold (paper: 0.7) is taken to be the same object and removed. The alternative (BM) is plain NMS.
Both run per class.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

__all__ = [
    "FrameMeta",
    "PostprocessConfig",
    "PairedDetections",
    "distance2bbox",
    "paired_overlap",
    "nms_paired",
    "soft_nms_paired",
    "decode_paired",
    "sigmoid",
]


@dataclass(frozen=True)
class FrameMeta:
    """How a frame was turned into the network input: resized by (scale_x, scale_y), then padded bottom/right."""

    orig_height: int
    orig_width: int
    scale_x: float = 1.0
    scale_y: float = 1.0
    pad_bottom: int = 0
    pad_right: int = 0

    def to_original(self, boxes_xyxy: np.ndarray) -> np.ndarray:
        """Input-pixel boxes (..., 4) -> original-image pixels, clipped to the image."""
        b = np.array(boxes_xyxy, dtype=np.float64, copy=True)
        b[..., 0::2] = np.clip(b[..., 0::2] / self.scale_x, 0, self.orig_width)
        b[..., 1::2] = np.clip(b[..., 1::2] / self.scale_y, 0, self.orig_height)
        return b


@dataclass(frozen=True)
class PostprocessConfig:
    """Decoding and suppression settings (inference only; not stored in checkpoints)."""

    #: Candidates below this score are dropped before and after suppression. Low on purpose: ByteTrack/ChainingX
    #: use low-score detections (0.1 < s < track threshold); raising it removes them and speeds NMS up.
    score_threshold: float = 0.05
    #: At most this many highest-scoring candidates enter suppression (FCOS: 1000). Raising it costs time.
    pre_nms_top_k: int = 1000
    #: At most this many detections per frame are returned.
    max_detections: int = 300
    #: M3: "soft" = Gaussian soft-NMS over paired boxes (the paper's), "hard" = plain NMS (BM).
    nms: Literal["soft", "hard"] = "soft"
    #: Plain NMS: a pair overlapping a kept pair by more than this is removed (FCOS: 0.6). Lower = fewer duplicates
    #: but more merged neighbours.
    nms_iou_threshold: float = 0.6
    #: Soft-NMS Gaussian width sigma (Bodla et al.: 0.5). Larger = gentler decay of overlapping pairs.
    soft_nms_sigma: float = 0.5
    #: Soft-NMS: overlap above which two pairs are the same object and the lower one is removed (paper: 0.7).
    soft_nms_overlap_threshold: float = 0.7
    #: How two pairs' overlap is measured: "mean" of the IoUs at t-1 and t, their "min", or only the "current" frame.
    pair_overlap: Literal["mean", "min", "current"] = "mean"
    #: Multiply the quality output into scores, ``sqrt(cls * sigmoid(ctr))`` (``ModelConfig.uses_quality``: BM's
    #: centre-ness or the IoU prediction of ``iou_quality``); leave False for M1 models without ``iou_quality``.
    use_quality: bool = False
    #: Suppress across classes (one object, one class) instead of per class.
    class_agnostic: bool = False
    #: Detections whose frame-t box is smaller than this (width or height, original pixels) are dropped.
    min_box_size: float = 1.0
    #: Per-class minimum score after suppression, one value per model class (VisDrone categories 1..10 in order);
    #: empty = none (the paper's single threshold). A detection of class c below ``class_score_thresholds[c-1]``
    #: is dropped, so above the tracker's threshold (0.3) a class's tracks are born and kept only from surer
    #: detections, and a value above 1 drops the class. Not in the paper: chosen per packaged model on a
    #: validation split (``mttjdt.train.thresholds``) to trade recall for precision where a class's precision
    #: is low. Raising a value removes more detections of that class.
    class_score_thresholds: tuple[float, ...] = ()

    def __post_init__(self):
        if not 0.0 <= self.score_threshold < 1.0:
            raise ValueError("score_threshold must lie in [0, 1)")
        if self.class_score_thresholds and min(self.class_score_thresholds) < 0:
            raise ValueError("class_score_thresholds must be >= 0")
        if self.pre_nms_top_k < 1 or self.max_detections < 1:
            raise ValueError("pre_nms_top_k and max_detections must be >= 1")
        if self.soft_nms_sigma <= 0:
            raise ValueError("soft_nms_sigma must be > 0")
        for name in ("nms_iou_threshold", "soft_nms_overlap_threshold"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in (0, 1]")


@dataclass(frozen=True)
class PairedDetections:
    """Detections of one frame pair, in original-image pixels.

    ``boxes_xyxy`` (N, 2, 4): axis 1 = (t-1, t); ``scores`` (N,); ``classes`` (N,) VisDrone category ids 1..10;
    ``id_scores`` (N,) the ID-verification probability that both boxes are one target. Sorted by score, descending.
    """

    boxes_xyxy: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    id_scores: np.ndarray
    extras: dict = field(default_factory=dict, compare=False, repr=False)

    def __len__(self) -> int:
        return len(self.scores)

    @property
    def previous_xyxy(self) -> np.ndarray:
        """The t-1 boxes, (N, 4)."""
        return self.boxes_xyxy[:, 0]

    @property
    def current_xyxy(self) -> np.ndarray:
        """The t boxes, (N, 4)."""
        return self.boxes_xyxy[:, 1]

    @staticmethod
    def empty() -> "PairedDetections":
        return PairedDetections(np.zeros((0, 2, 4)), np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(0))


def sigmoid(x: np.ndarray) -> np.ndarray:
    """Numerically stable logistic function (float64)."""
    x = np.asarray(x, dtype=np.float64)
    out = np.empty_like(x)
    pos = x >= 0
    out[pos] = 1.0 / (1.0 + np.exp(-x[pos]))
    ex = np.exp(x[~pos])
    out[~pos] = ex / (1.0 + ex)
    return out


def distance2bbox(points: np.ndarray, distances: np.ndarray) -> np.ndarray:
    """Points (L, 2) xy and distances (L, 4) (l, t, r, b) -> boxes (L, 4) xyxy."""
    p = np.asarray(points, dtype=np.float64)
    d = np.asarray(distances, dtype=np.float64)
    return np.stack([p[:, 0] - d[:, 0], p[:, 1] - d[:, 1], p[:, 0] + d[:, 2], p[:, 1] + d[:, 3]], axis=1)


def _iou_one_to_many(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    iw = np.clip(np.minimum(box[2], boxes[:, 2]) - np.maximum(box[0], boxes[:, 0]), 0, None)
    ih = np.clip(np.minimum(box[3], boxes[:, 3]) - np.maximum(box[1], boxes[:, 1]), 0, None)
    inter = iw * ih
    area_a = max(box[2] - box[0], 0) * max(box[3] - box[1], 0)
    area_b = np.clip(boxes[:, 2] - boxes[:, 0], 0, None) * np.clip(boxes[:, 3] - boxes[:, 1], 0, None)
    union = area_a + area_b - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def paired_overlap(pair: np.ndarray, pairs: np.ndarray, mode: str = "mean") -> np.ndarray:
    """Overlap of one paired box (2, 4) with many (M, 2, 4): (M,) by ``mode`` ("mean", "min", "current")."""
    cur = _iou_one_to_many(pair[1], pairs[:, 1])
    if mode == "current":
        return cur
    prev = _iou_one_to_many(pair[0], pairs[:, 0])
    if mode == "mean":
        return 0.5 * (prev + cur)
    if mode == "min":
        return np.minimum(prev, cur)
    raise ValueError(f"unknown pair_overlap {mode!r}")


def nms_paired(pairs_xyxy: np.ndarray, scores: np.ndarray, iou_threshold: float, mode: str = "mean") -> np.ndarray:
    """Plain greedy NMS over paired boxes (N, 2, 4); returns kept indices, highest score first."""
    order = np.argsort(-np.asarray(scores), kind="stable")
    keep = []
    while order.size:
        i = order[0]
        keep.append(i)
        if order.size == 1:
            break
        ov = paired_overlap(pairs_xyxy[i], pairs_xyxy[order[1:]], mode)
        order = order[1:][ov <= iou_threshold]
    return np.asarray(keep, dtype=np.int64)


def soft_nms_paired(
    pairs_xyxy: np.ndarray,
    scores: np.ndarray,
    sigma: float = 0.5,
    overlap_threshold: float = 0.7,
    score_threshold: float = 0.05,
    mode: str = "mean",
) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian soft-NMS over paired boxes (N, 2, 4): returns (kept indices, their decayed scores), by score.

    Each step keeps the highest remaining pair; every other remaining pair with overlap ``o`` gets its score
    multiplied by ``exp(-o**2 / sigma)``, or is removed when ``o > overlap_threshold`` (same object); pairs decayed
    below ``score_threshold`` are dropped. The input scores are not modified.
    """
    s = np.array(scores, dtype=np.float64, copy=True)
    idx = np.arange(len(s))
    keep, kept_scores = [], []
    while idx.size:
        j = int(np.argmax(s[idx]))
        i = idx[j]
        keep.append(i)
        kept_scores.append(s[i])
        idx = np.delete(idx, j)
        if not idx.size:
            break
        ov = paired_overlap(pairs_xyxy[i], pairs_xyxy[idx], mode)
        s[idx] = s[idx] * np.exp(-(ov**2) / sigma)
        alive = (ov <= overlap_threshold) & (s[idx] >= score_threshold)
        idx = idx[alive]
    return np.asarray(keep, dtype=np.int64), np.asarray(kept_scores, dtype=np.float64)


def _squeeze(a: np.ndarray, name: str, width: int | None) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim == 3:
        if a.shape[0] != 1:
            raise ValueError(f"decode_paired: {name} has a batch of {a.shape[0]}; decode one image at a time")
        a = a[0]
    if a.ndim != 2 or (width is not None and a.shape[1] != width):
        raise ValueError(f"decode_paired: {name} must be (L, {width or 'C'}), got {a.shape}")
    return a


def decode_paired(
    raw: dict,
    points: np.ndarray,
    strides: np.ndarray | None = None,
    cfg: PostprocessConfig | None = None,
    meta: FrameMeta | None = None,
) -> PairedDetections:
    """Raw outputs of one image (see module docstring) -> :class:`PairedDetections` in original pixels.

    ``strides`` is accepted for API symmetry (distances are already in pixels); ``meta`` None = no resize/pad.
    """
    cfg = cfg or PostprocessConfig()
    cls = _squeeze(raw["cls_logits"], "cls_logits", None)  # (L, C)
    reg = _squeeze(raw["reg"], "reg", 8)  # (L, 8)
    n_loc = cls.shape[0]
    id_logits = _squeeze(raw["id_logits"], "id_logits", 1)[:, 0] if "id_logits" in raw else np.zeros(n_loc)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)  # (L, 2)
    if reg.shape[0] != n_loc or points.shape[0] != n_loc:
        raise ValueError(f"decode_paired: {n_loc} locations in cls_logits, {reg.shape[0]} in reg, {points.shape[0]} points")
    # best class per location
    best = np.argmax(cls, axis=1)  # (L,)
    best_logit = cls[np.arange(n_loc), best]
    scores = sigmoid(best_logit)
    if cfg.use_quality:
        ctr = _squeeze(raw["ctr"], "ctr", 1)[:, 0]
        scores = np.sqrt(scores * sigmoid(ctr))
    cand = np.flatnonzero(scores > cfg.score_threshold)
    if cand.size > cfg.pre_nms_top_k:
        cand = cand[np.argsort(-scores[cand], kind="stable")[: cfg.pre_nms_top_k]]
    thr = None
    if cfg.class_score_thresholds:
        thr = np.asarray(cfg.class_score_thresholds, dtype=np.float64)
        if thr.shape[0] != cls.shape[1]:
            raise ValueError(f"class_score_thresholds has {thr.shape[0]} values for {cls.shape[1]} classes")
        # Exact shortcut: suppression only lowers scores, and a candidate below its class threshold can only decay
        # pairs that score lower still (they are taken in score order), which the threshold drops anyway; so such
        # candidates cannot change what survives. Dropping them before suppression saves most of its loop.
        cand = cand[scores[cand] >= thr[best[cand]]]
    if cand.size == 0:
        return PairedDetections.empty()
    p = points[cand]
    d = reg[cand].astype(np.float64)
    pairs = np.stack([distance2bbox(p, d[:, 0:4]), distance2bbox(p, d[:, 4:8])], axis=1)  # (n, 2, 4)
    if meta is not None:
        pairs = meta.to_original(pairs)
    sc, cl, ids = scores[cand], best[cand], sigmoid(id_logits[cand])
    wh = pairs[:, 1, 2:] - pairs[:, 1, :2]
    ok = (wh[:, 0] >= cfg.min_box_size) & (wh[:, 1] >= cfg.min_box_size)
    pairs, sc, cl, ids = pairs[ok], sc[ok], cl[ok], ids[ok]
    groups = [np.arange(len(sc))] if cfg.class_agnostic else [np.flatnonzero(cl == c) for c in np.unique(cl)]
    keep_all, score_all = [], []
    for g in groups:
        if cfg.nms == "soft":
            k, s = soft_nms_paired(pairs[g], sc[g], cfg.soft_nms_sigma, cfg.soft_nms_overlap_threshold,
                                   cfg.score_threshold, cfg.pair_overlap)
        else:
            k = nms_paired(pairs[g], sc[g], cfg.nms_iou_threshold, cfg.pair_overlap)
            s = sc[g][k]
        keep_all.append(g[k])
        score_all.append(s)
    keep = np.concatenate(keep_all) if keep_all else np.zeros(0, dtype=np.int64)
    final = np.concatenate(score_all) if score_all else np.zeros(0)
    if thr is not None:
        sure = final >= thr[cl[keep]]
        keep, final = keep[sure], final[sure]
    order = np.argsort(-final, kind="stable")[: cfg.max_detections]
    keep, final = keep[order], final[order]
    return PairedDetections(
        boxes_xyxy=pairs[keep],
        scores=final,
        classes=cl[keep].astype(np.int64) + 1,
        id_scores=ids[keep],
    )

"""Detection quality on a held-out split: per-class AP50, mAP50, precision/recall, pair-link accuracy.

The matching (:func:`match_detections`) runs the cached streaming path (backbone once per frame) over a split
and returns one row per detection (frame, class, score, matched or not) plus the ground-truth counts per
class; :func:`evaluate_detections` turns them into AP numbers and :mod:`mttjdt.train.thresholds` into
per-class score thresholds. Detections centred in ignored regions (category 0 and 11, score-0 boxes) are
dropped; matching is greedy by score at ``iou_threshold`` per class (class-aware) and over all classes
(class-agnostic).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["DetectionMatches", "match_detections", "match_cached_detections", "evaluate_detections",
           "summarize_matches", "average_precision", "greedy_match"]


def average_precision(scores: np.ndarray, tp: np.ndarray, n_gt: int) -> float:
    """VOC all-point interpolated AP from detection scores, their TP flags, and the number of GT objects."""
    if n_gt == 0:
        return float("nan")
    order = np.argsort(-np.asarray(scores), kind="stable")
    tp = np.asarray(tp, dtype=np.float64)[order]
    fp = 1 - tp
    ctp, cfp = np.cumsum(tp), np.cumsum(fp)
    rec = ctp / n_gt
    prec = ctp / np.maximum(ctp + cfp, 1e-12)
    mrec = np.concatenate([[0.0], rec, [1.0]])
    mpre = np.concatenate([[0.0], prec, [0.0]])
    for i in range(len(mpre) - 2, -1, -1):
        mpre[i] = max(mpre[i], mpre[i + 1])
    idx = np.flatnonzero(mrec[1:] != mrec[:-1])
    return float(np.sum((mrec[idx + 1] - mrec[idx]) * mpre[idx + 1]))


def greedy_match(det_xyxy: np.ndarray, scores: np.ndarray, gt_xyxy: np.ndarray, thr: float) -> np.ndarray:
    """For each detection (in input order), the index of the GT it matches greedily by score, or -1."""
    from mttjdt.geometry import iou_matrix

    res = np.full(len(det_xyxy), -1, dtype=np.int64)
    if len(det_xyxy) == 0 or len(gt_xyxy) == 0:
        return res
    iou = iou_matrix(det_xyxy, gt_xyxy)
    used = np.zeros(len(gt_xyxy), dtype=bool)
    for i in np.argsort(-scores, kind="stable"):
        cand = np.where(used, -1.0, iou[i])
        j = int(np.argmax(cand))
        if cand[j] >= thr:
            res[i] = j
            used[j] = True
    return res


@dataclass(frozen=True)
class DetectionMatches:
    """Every detection of a split, matched. D detections; classes are VisDrone categories 1..10."""

    classes: np.ndarray  # (D,) int64
    scores: np.ndarray  # (D,) float
    tp_class: np.ndarray  # (D,) bool: matched a GT of its own class (class-aware, greedy per class)
    tp_agnostic: np.ndarray  # (D,) bool: matched a GT of any class (greedy over all detections)
    link_ok: np.ndarray  # (D,) int8: 1/0 = its t-1 box matches/misses its object's t-1 GT; -1 = not checked
    num_gt: dict[int, int]  # GT boxes per class
    iou_threshold: float

    @property
    def total_gt(self) -> int:
        return int(sum(self.num_gt.values()))


def _model_frames(model, seq, post_cfg, num_frames: int, frame_step: int):
    """``(t, t_prev, boxes (N, 2, 4), scores, classes)`` per frame pair of ``seq``, from the streaming network."""
    import torch

    from mttjdt.model import preprocess_frame
    from mttjdt.model.postprocess import decode_paired

    prev = None
    device = next(model.parameters()).device
    with torch.no_grad():
        for t in range(1, num_frames + 1, frame_step):
            x, meta = preprocess_frame(seq.image(t), model.cfg)
            x = x.to(device)
            feats = model.extract(x)
            if prev is None:
                prev = (feats, t)
                continue
            raw = model.head(prev[0], feats)
            tprev = prev[1]
            prev = (feats, t)
            pts, strd = model.locations(x.shape[-2:])
            dets = decode_paired({k: v[0].float().cpu().numpy() for k, v in raw.items()}, pts, strd, post_cfg, meta)
            yield t, tprev, dets.boxes_xyxy, dets.scores, dets.classes


def _cached_frames(det_path: Path, num_frames: int):
    """The same tuples from a detection cache written by ``mttjdt track`` (frame 1 has no pair: skipped, as
    in :func:`_model_frames`)."""
    from mttjdt.infer.stream import load_detection_cache

    for t, d in load_detection_cache(det_path):
        if 1 < t <= num_frames:
            yield t, t - 1, d.boxes_xyxy, d.scores, d.classes


def match_detections(model, split_dir: str | Path, post_cfg=None, iou_threshold: float = 0.5,
                     max_frames_per_sequence: int = 0, frame_step: int = 1,
                     link_score_threshold: float = 0.3) -> DetectionMatches:
    """Run ``model`` over the split (streaming, cached features) and match every frame's detections.

    ``link_score_threshold``: the t-1 box of each class-agnostic TP detection with at least this score is checked
    against the same object's t-1 GT box (``link_ok``).
    """
    from mttjdt.data.visdrone import open_split
    from mttjdt.model import postprocess_config_for

    post_cfg = post_cfg or postprocess_config_for(model.cfg)
    model.eval()
    split = open_split(split_dir)

    def frames(seq, n):
        return _model_frames(model, seq, post_cfg, n, frame_step)

    return _match(split, frames, iou_threshold, max_frames_per_sequence, link_score_threshold)


def match_cached_detections(split_dir: str | Path, det_dir: str | Path, iou_threshold: float = 0.5,
                            max_frames_per_sequence: int = 0, link_score_threshold: float = 0.3) -> DetectionMatches:
    """Like :func:`match_detections`, from the ``<seq>.dets.npz`` caches that ``mttjdt track`` wrote into
    ``det_dir`` (no network run). A sequence without a cache is an InputError."""
    from mttjdt.data.visdrone import open_split
    from mttjdt.errors import InputError

    split = open_split(split_dir)
    det_dir = Path(det_dir)
    for seq in split.sequences:
        if not (det_dir / f"{seq.name}.dets.npz").is_file():
            raise InputError(f"no detection cache for sequence {seq.name}", det_dir / f"{seq.name}.dets.npz")

    def frames(seq, n):
        return _cached_frames(det_dir / f"{seq.name}.dets.npz", n)

    return _match(split, frames, iou_threshold, max_frames_per_sequence, link_score_threshold)


def _match(split, frames_of, iou_threshold: float, max_frames_per_sequence: int,
           link_score_threshold: float) -> DetectionMatches:
    from mttjdt.geometry import box_centers, iou_matrix

    cls_l, sc_l, tpc_l, tpa_l, link_l = [], [], [], [], []
    n_gt_cls: dict[int, int] = {}
    for seq in split.sequences:
        ann = seq.annotations()
        n = seq.num_frames if not max_frames_per_sequence else min(seq.num_frames, max_frames_per_sequence)
        for t, tprev, boxes, ds, dc in frames_of(seq, n):
            fa, fa_prev = ann.frame(t), ann.frame(tprev)
            keep_gt = fa.scores > 0
            gtb, gtc, gti = fa.boxes_xyxy[keep_gt], fa.classes[keep_gt], fa.ids[keep_gt]
            ign = np.concatenate([fa.ignore_regions_xyxy, fa.boxes_xyxy[~keep_gt]], axis=0)
            db, dprev = boxes[:, 1], boxes[:, 0]  # (N, 2, 4) -> frame t and frame t-1 boxes (N, 4)
            if len(ign) and len(db):
                c = box_centers(db)
                inside = ((c[:, None, 0] >= ign[None, :, 0]) & (c[:, None, 0] <= ign[None, :, 2])
                          & (c[:, None, 1] >= ign[None, :, 1]) & (c[:, None, 1] <= ign[None, :, 3])).any(1)
                db, ds, dc, dprev = db[~inside], ds[~inside], dc[~inside], dprev[~inside]
            for c_ in np.unique(gtc):
                n_gt_cls[int(c_)] = n_gt_cls.get(int(c_), 0) + int((gtc == c_).sum())
            tpc = np.zeros(len(db), dtype=bool)
            for c_ in np.unique(np.concatenate([dc, gtc])).astype(int):
                di, gi = np.flatnonzero(dc == c_), np.flatnonzero(gtc == c_)
                tpc[di] = greedy_match(db[di], ds[di], gtb[gi], iou_threshold) >= 0
            tpa = greedy_match(db, ds, gtb, iou_threshold)
            link = np.full(len(db), -1, dtype=np.int8)
            pv = fa_prev.scores > 0
            prev_by_id = dict(zip(fa_prev.ids[pv].tolist(), fa_prev.boxes_xyxy[pv]))
            for d_i in np.flatnonzero((tpa >= 0) & (ds >= link_score_threshold)):
                gid = int(gti[tpa[d_i]])
                if gid in prev_by_id:
                    link[d_i] = int(iou_matrix(dprev[d_i:d_i + 1], prev_by_id[gid][None])[0, 0] >= iou_threshold)
            cls_l.append(np.asarray(dc, dtype=np.int64))
            sc_l.append(np.asarray(ds, dtype=np.float64))
            tpc_l.append(tpc)
            tpa_l.append(tpa >= 0)
            link_l.append(link)

    def cat(parts, dtype):
        return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype=dtype)

    return DetectionMatches(classes=cat(cls_l, np.int64), scores=cat(sc_l, np.float64), tp_class=cat(tpc_l, bool),
                            tp_agnostic=cat(tpa_l, bool), link_ok=cat(link_l, np.int8), num_gt=n_gt_cls,
                            iou_threshold=float(iou_threshold))


def evaluate_detections(
    model,
    split_dir: str | Path,
    post_cfg=None,
    iou_threshold: float = 0.5,
    score_threshold: float = 0.3,
    max_frames_per_sequence: int = 0,
    frame_step: int = 1,
) -> dict[str, Any]:
    """Detection quality of frame-t boxes on a held-out split: class-aware AP at ``iou_threshold`` per class and
    their mean over the classes present (``ap50``, a class with GT and no detection counts 0), class-agnostic
    AP, precision/recall at ``score_threshold`` (class-agnostic matching), and how often the t-1 box of a TP
    detection matches the same object's t-1 GT (``pair_link_acc``)."""
    m = match_detections(model, split_dir, post_cfg, iou_threshold, max_frames_per_sequence, frame_step,
                         link_score_threshold=score_threshold)
    return summarize_matches(m, score_threshold)


def summarize_matches(m: DetectionMatches, score_threshold: float = 0.3) -> dict[str, Any]:
    """The numbers of :func:`evaluate_detections` from matched detections."""
    aps = {}
    for c, n in m.num_gt.items():
        if n > 0:
            sel = m.classes == c
            aps[int(c)] = average_precision(m.scores[sel], m.tp_class[sel], n) if sel.any() else 0.0
    hi = m.scores >= score_threshold
    tp_at = int((m.tp_agnostic & hi).sum())
    fp_at = int((~m.tp_agnostic & hi).sum())
    checked = m.link_ok >= 0
    return {
        "ap50": float(np.mean(list(aps.values()))) if aps else float("nan"),
        "ap50_per_class": {int(k): round(v, 4) for k, v in sorted(aps.items())},
        "ap50_agnostic": average_precision(m.scores, m.tp_agnostic, m.total_gt),
        "precision": tp_at / max(tp_at + fp_at, 1),
        "recall": tp_at / max(m.total_gt, 1),
        "pair_link_acc": float((m.link_ok[checked] == 1).sum() / max(int(checked.sum()), 1)),
        "num_gt": m.total_gt,
        "score_threshold": score_threshold,
        "iou_threshold": m.iou_threshold,
    }

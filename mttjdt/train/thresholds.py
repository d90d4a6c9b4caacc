"""Per-class detection thresholds chosen on a validation split (never on the split that is reported).

MOTA counts every false positive and every miss alike, so a class whose detections above the tracker's
threshold are mostly wrong lowers it, while AP does not see it. For each class this picks, from a grid, the
minimum score that maximises an objective of that class's detections on a validation split (frame-level,
class-aware greedy matching at IoU 0.5, ignored regions removed):

- ``"f1"`` (default): ``2 TP / (2 TP + FP + FN)``, the detection-level analogue of IDF1, which balances precision
  and recall;
- ``"mota"``: ``TP - FP``, the per-class MOTA numerator before the tracker (a class whose every threshold leaves
  more false than true positives is dropped).

Why F1 by default (measured, docs/model-study.md): on a 10-minute model the MOTA objective raised held-out MOTA
from 0.6% to 14.5% but cut IDF1 from 34.2% to 26.2% (recall 31% -> 18%: tracks are born only from sure
detections, and a track whose detections dip below the threshold breaks); the F1 objective gave MOTA 13.0% at
IDF1 32.6%. The result is a ``PostprocessConfig.class_score_thresholds`` tuple, stored with the model
(checkpoint ``extra["postprocess"]``, the packaged model's card, an export's ``model.json``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mttjdt.train.detection_eval import DetectionMatches

__all__ = ["ThresholdConfig", "choose_class_thresholds", "tune_class_thresholds", "thresholds_for_checkpoint"]


@dataclass(frozen=True)
class ThresholdConfig:
    """How per-class thresholds are chosen."""

    #: What a class's threshold maximises on the validation split: "f1" (2TP / (2TP + FP + FN), keeps IDF1) or
    #: "mota" (TP - FP, the most MOTA, at a cost in recall and IDF1). See the module docstring.
    objective: Literal["f1", "mota"] = "f1"
    #: Candidate thresholds, ascending. The lowest should be the tracker's detection threshold (paper: 0.3):
    #: below it a postprocess threshold changes nothing the tracker starts tracks from.
    grid: tuple[float, ...] = (0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9)
    #: The value that drops a class (above any score).
    drop_value: float = 1.01
    #: The value written when the lowest grid value wins (or evidence is too thin): no per-class filtering, so
    #: the class keeps its low-score detections for the tracker's second association.
    keep_value: float = 0.0
    #: Objective "mota": allow dropping a class whose best threshold still has more FP than TP. False keeps the best
    #: grid value.
    allow_drop: bool = True
    #: Classes with fewer validation detections than this at the lowest grid value keep the lowest value (too
    #: little evidence to move it). Raising it moves fewer thresholds.
    min_detections: int = 20

    def __post_init__(self):
        if not self.grid or list(self.grid) != sorted(self.grid) or min(self.grid) < 0:
            raise ValueError("grid must be a non-empty ascending list of scores >= 0")
        if self.drop_value <= 1.0:
            raise ValueError("drop_value must be > 1 (above every score)")


def choose_class_thresholds(matches: DetectionMatches, num_classes: int,
                            cfg: ThresholdConfig = ThresholdConfig()) -> tuple[tuple[float, ...], list[dict[str, Any]]]:
    """``(thresholds, report)``: one threshold per model class (VisDrone categories 1..num_classes in order)
    and one report row per class (threshold, TP/FP at the lowest grid value and at the chosen one)."""
    thresholds, report = [], []
    grid = np.asarray(cfg.grid, dtype=np.float64)
    for c in range(1, num_classes + 1):
        sel = matches.classes == c
        s, tp = matches.scores[sel], matches.tp_class[sel]
        # (G,) true and false positives at each grid threshold
        tps = np.array([(tp & (s >= g)).sum() for g in grid])
        fps = np.array([(~tp & (s >= g)).sum() for g in grid])
        gt = int(matches.num_gt.get(c, 0))
        if cfg.objective == "mota":
            gain = (tps - fps).astype(np.float64)
        else:
            gain = 2.0 * tps / np.maximum(2 * tps + fps + (gt - tps), 1)
        base = {"class": c, "gt": int(matches.num_gt.get(c, 0)), "tp_at_base": int(tps[0]), "fp_at_base": int(fps[0])}
        best = int(np.argmax(gain))  # first maximum = the lowest threshold among ties (keeps recall)
        if tps[0] + fps[0] < cfg.min_detections:
            thr, k, why = cfg.keep_value, 0, "few detections"
        elif cfg.objective == "mota" and cfg.allow_drop and gain[best] < 0:
            thr, k, why = cfg.drop_value, None, "more FP than TP at every threshold"
        elif best == 0:
            thr, k, why = cfg.keep_value, 0, "the lowest threshold is best"
        else:
            thr, k, why = float(grid[best]), best, "max TP - FP" if cfg.objective == "mota" else "max F1"
        report.append({**base, "threshold": thr, "tp": int(tps[k]) if k is not None else 0,
                       "fp": int(fps[k]) if k is not None else 0, "why": why})
        thresholds.append(thr)
    return tuple(thresholds), report


def tune_class_thresholds(model, split_dir: str | Path, post_cfg=None, cfg: ThresholdConfig = ThresholdConfig(),
                          max_frames_per_sequence: int = 0) -> tuple[tuple[float, ...], list[dict[str, Any]]]:
    """Run ``model`` on the validation split ``split_dir`` and choose its per-class thresholds (see module doc).
    ``post_cfg`` must not carry class thresholds already (they would hide the detections being judged)."""
    import dataclasses

    from mttjdt.train.detection_eval import match_detections
    from mttjdt.model import postprocess_config_for

    post_cfg = post_cfg or postprocess_config_for(model.cfg)
    post_cfg = dataclasses.replace(post_cfg, class_score_thresholds=())
    matches = match_detections(model, split_dir, post_cfg, iou_threshold=0.5,
                               max_frames_per_sequence=max_frames_per_sequence)
    return choose_class_thresholds(matches, model.cfg.num_classes, cfg)


def thresholds_for_checkpoint(weights: str | Path, tune_split: str | Path, work_dir: str | Path,
                              precision: str = "auto",
                              cfg: ThresholdConfig = ThresholdConfig(), tracker_preset: str = "mttjdt",
                              progress: bool = False, input_scale: float | None = None,
                              ) -> tuple[tuple[float, ...], list[dict[str, Any]]]:
    """Choose per-class thresholds for a checkpoint (a path or packaged name) on ``tune_split``: it is tracked
    frame by frame without class thresholds (the way ``mttjdt track`` runs: ``precision``
    ``auto`` = bf16 where native, else fp32), the detection
    caches go to ``work_dir`` (reused when the same model runs again), and the thresholds come from them.
    ``input_scale``: run the network at this input scale instead of the checkpoint's (the scale the model will
    be packaged with). Also writes ``work_dir/thresholds.json``."""
    import json

    from mttjdt.data.visdrone import open_split
    from mttjdt.train.detection_eval import match_cached_detections
    from mttjdt.infer.stream import OnlineTracker, TorchBackend, config_fingerprint, track_sources
    from mttjdt.infer.sources import from_sequence
    from mttjdt.fileio import atomic_write_text
    from mttjdt.model import load_checkpoint, postprocess_config_for
    from mttjdt.model.zoo import resolve_weights
    from mttjdt.tracking import preset

    path = resolve_weights(weights)
    model, model_cfg, _ = load_checkpoint(path)
    if input_scale is not None:  # validated like any config field: a bad value is one InputError, before tracking
        from mttjdt.config import from_dict, to_dict
        from mttjdt.model.config import ModelConfig

        model_cfg = from_dict(ModelConfig, {**to_dict(model_cfg), "input_scale": float(input_scale)},
                              where="--input-scale: ")
    post_cfg = postprocess_config_for(model_cfg)  # untuned: every detection is judged
    backend = TorchBackend(model, model_cfg, precision=precision)
    online = OnlineTracker(backend, post_cfg, preset(tracker_preset))
    fp = config_fingerprint(model_cfg, post_cfg, extra={"weights": str(path), "mtime": path.stat().st_mtime,
                                                        "precision": backend.choice.precision})
    work_dir = Path(work_dir)
    track_sources([from_sequence(s) for s in open_split(tune_split).sequences], online, work_dir, fp,
                  progress=progress)
    thresholds, report = choose_class_thresholds(match_cached_detections(tune_split, work_dir),
                                                 model_cfg.num_classes, cfg)
    atomic_write_text(work_dir / "thresholds.json",
                      json.dumps({"tune_split": str(tune_split), "thresholds": thresholds, "report": report},
                                 indent=2) + "\n")
    return thresholds, report

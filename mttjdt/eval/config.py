"""The evaluator's settings: one frozen dataclass, every threshold a named, documented field."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["EvalConfig", "TRACKEVAL_ALPHAS"]

#: TrackEval's HOTA localisation thresholds, bit for bit: ``np.arange(0.05, 0.99, 0.05)`` (19 values).
TRACKEVAL_ALPHAS: tuple[float, ...] = tuple(float(a) for a in np.arange(0.05, 0.99, 0.05))


@dataclass(frozen=True)
class EvalConfig:
    """Thresholds of both protocols. The defaults are the official toolkits' values; change them only to experiment.

    iou_threshold: a GT box and a result box may match (CLEAR-MOT, ID measures, motmetrics) iff their IoU is at
        least this (the VisDrone toolkit tests ``1 - IoU <= 0.5``, motmetrics ``1 - IoU <= max_iou``). Raising it
        demands tighter boxes: fewer matches, more FP and FN.
    ignore_coverage: (visdrone) a GT or result box is dropped when the fraction of its (rounded) area covered by the
        frame's ignored regions (categories 0 and 11) is at least this; it is kept iff the fraction is below.
        Lowering it drops more boxes near ignored regions.
    mostly_tracked: a GT track tracked in more than this fraction of its frames is MT (the toolkit's ``> 0.8``;
        exactly 0.8 follows the toolkit's quirk, see ``mttjdt.eval.metrics.track_labels``).
    mostly_lost: a GT track tracked in less than this fraction of its frames is ML.
    tie_break: (visdrone) the toolkit adds ``tie_break * k`` to the k-th admissible pair of each frame's assignment
        problem so that equal costs resolve the same way every time; reproduced so that matches are the toolkit's.
    hota_alphas: the localisation thresholds HOTA averages over (TrackEval's 0.05, 0.10, ..., 0.95).
    mot_pedestrian_class: (mot, MOT16/17/20 ground truth) the only class scored.
    mot_distractor_classes: (mot) result boxes matched (IoU >= 0.5, optimal assignment) to GT boxes of these classes
        are removed before scoring, as TrackEval does for MOT17 (person on vehicle, static person, distractor,
        reflection).
    mot_distractor_iou: (mot) the IoU at which a result box counts as matched to a distractor.
    """

    iou_threshold: float = 0.5
    ignore_coverage: float = 0.5
    mostly_tracked: float = 0.8
    mostly_lost: float = 0.2
    tie_break: float = 1e-9
    hota_alphas: tuple[float, ...] = field(default=TRACKEVAL_ALPHAS)
    mot_pedestrian_class: int = 1
    mot_distractor_classes: tuple[int, ...] = (2, 7, 8, 12)
    mot_distractor_iou: float = 0.5

    def __post_init__(self):
        for name in ("iou_threshold", "ignore_coverage", "mostly_tracked", "mostly_lost", "mot_distractor_iou"):
            v = getattr(self, name)
            if not 0.0 <= float(v) <= 1.0:
                raise ValueError(f"EvalConfig.{name}: expected a value in [0, 1], got {v!r}")
        if self.mostly_lost > self.mostly_tracked:
            raise ValueError(
                f"EvalConfig: mostly_lost ({self.mostly_lost}) must not exceed mostly_tracked ({self.mostly_tracked})"
            )
        if self.tie_break < 0:
            raise ValueError(f"EvalConfig.tie_break: expected >= 0, got {self.tie_break!r}")
        if len(self.hota_alphas) == 0 or not all(0.0 < a <= 1.0 for a in self.hota_alphas):
            raise ValueError(f"EvalConfig.hota_alphas: expected values in (0, 1], got {self.hota_alphas!r}")

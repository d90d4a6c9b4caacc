"""Per-class thresholds: the TP - FP rule on hand-made matches, ties, drops, too few detections."""

import numpy as np
import pytest

from mttjdt.train.detection_eval import DetectionMatches, average_precision
from mttjdt.train.thresholds import ThresholdConfig, choose_class_thresholds


def _matches(rows, num_gt):
    cls, sc, tp = (np.array(v) for v in zip(*rows)) if rows else (np.zeros(0), np.zeros(0), np.zeros(0))
    return DetectionMatches(classes=cls.astype(np.int64), scores=sc.astype(float), tp_class=tp.astype(bool),
                            tp_agnostic=tp.astype(bool), link_ok=np.full(len(cls), -1, np.int8), num_gt=num_gt,
                            iou_threshold=0.5)


def test_rule_by_hand():
    cfg = ThresholdConfig(grid=(0.3, 0.5, 0.7), min_detections=1, objective="mota")
    rows = (
        # class 1: at 0.3: 3 TP, 3 FP (gain 0); at 0.5: 3 TP, 1 FP (2); at 0.7: 1 TP, 0 FP (1) -> 0.5
        [(1, 0.35, 0), (1, 0.4, 0), (1, 0.55, 1), (1, 0.6, 1), (1, 0.65, 0), (1, 0.8, 1)]
        # class 2: all true: the lowest threshold (ties keep recall)
        + [(2, 0.31, 1), (2, 0.9, 1)]
        # class 3: FP everywhere -> dropped
        + [(3, 0.4, 0), (3, 0.95, 0), (3, 0.96, 0), (3, 0.8, 1)]
    )
    thr, report = choose_class_thresholds(_matches(rows, {1: 4, 2: 2, 3: 1}), num_classes=4, cfg=cfg)
    assert thr[:3] == (0.5, cfg.keep_value, cfg.drop_value)  # class 2 keeps its low-score detections
    assert thr[3] == cfg.keep_value and report[3]["why"] == "few detections"  # class 4: no detections at all
    assert report[0]["tp"] == 3 and report[0]["fp"] == 1 and report[0]["tp_at_base"] == 3 and report[0]["fp_at_base"] == 3
    assert report[2]["why"].startswith("more FP")
    keep = ThresholdConfig(grid=(0.3, 0.5, 0.7), min_detections=1, allow_drop=False, objective="mota")
    thr2, _ = choose_class_thresholds(_matches(rows, {1: 4, 2: 2, 3: 1}), num_classes=4, cfg=keep)
    assert thr2[2] == 0.5  # gains -2 / -1 / -1 at 0.3 / 0.5 / 0.7: the first maximum


def test_few_detections_keep_the_base_and_bad_grids_refused():
    rows = [(1, 0.9, 0)] * 3
    thr, _ = choose_class_thresholds(_matches(rows, {1: 5}), num_classes=1, cfg=ThresholdConfig(min_detections=20))
    assert thr == (0.0,)
    with pytest.raises(ValueError):
        ThresholdConfig(grid=(0.5, 0.3))
    with pytest.raises(ValueError):
        ThresholdConfig(drop_value=1.0)


def test_average_precision_by_hand():
    # ranks: TP, FP, TP with 4 GT -> recall 0.25, 0.25, 0.5; precision 1, 0.5, 0.667 -> AP = 0.25*1 + 0.25*0.667
    assert average_precision(np.array([0.9, 0.8, 0.7]), np.array([1, 0, 1]), 4) == pytest.approx(0.25 + 0.25 * 2 / 3)
    assert np.isnan(average_precision(np.zeros(0), np.zeros(0), 0))


def test_f1_objective_by_hand():
    """Class 1 with 5 GT: at 0.3 TP 4 FP 6 -> F1 8/15 = 0.533; at 0.5 TP 3 FP 1 -> 6/10 = 0.6; at 0.7 TP 1 FP 0 ->
    2/6 = 0.333: 0.5. The MOTA objective (TP - FP: -2 / 2 / 1) picks 0.5 too; class 2 separates them:
    5 GT, at 0.3 TP 3 FP 3 (F1 0.545, TP-FP 0), at 0.5 TP 1 FP 0 (F1 0.333, TP-FP 1)."""
    rows = ([(1, 0.35, 1), (1, 0.4, 0), (1, 0.41, 0), (1, 0.42, 0), (1, 0.43, 0), (1, 0.44, 0), (1, 0.55, 1),
             (1, 0.6, 1), (1, 0.65, 0), (1, 0.8, 1)]
            + [(2, 0.31, 1), (2, 0.32, 1), (2, 0.33, 0), (2, 0.34, 0), (2, 0.35, 0), (2, 0.6, 1)])
    m = _matches(rows, {1: 5, 2: 5})
    f1, rep = choose_class_thresholds(m, 2, ThresholdConfig(grid=(0.3, 0.5, 0.7), min_detections=1))
    mota, _ = choose_class_thresholds(m, 2, ThresholdConfig(grid=(0.3, 0.5, 0.7), min_detections=1, objective="mota"))
    assert f1 == (0.5, 0.0) and mota == (0.5, 0.5)
    assert rep[0]["why"] == "max F1" and rep[1]["why"] == "the lowest threshold is best"

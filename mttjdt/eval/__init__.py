"""Evaluation of tracker output: the official VisDrone2019-MOT protocol and the MOTChallenge protocol (no torch).

Entry points: :func:`evaluate` (a GT folder and a results folder), :func:`evaluate_sequence` (arrays of one
sequence), :func:`event_log` (per-frame matches, misses, false positives and ID switches for the viewer).
"""

from mttjdt.eval.api import PROTOCOLS, EvalResult, SequenceResult, evaluate, evaluate_sequence
from mttjdt.eval.config import EvalConfig
from mttjdt.eval.events import event_log
from mttjdt.eval.metrics import METRIC_KEYS, Counts, metrics_from_counts

__all__ = [
    "PROTOCOLS",
    "EvalConfig",
    "EvalResult",
    "SequenceResult",
    "evaluate",
    "evaluate_sequence",
    "event_log",
    "METRIC_KEYS",
    "Counts",
    "metrics_from_counts",
]

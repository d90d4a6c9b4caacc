"""Evaluation of tracker output: the official VisDrone2019-MOT protocol and the MOTChallenge protocol (no torch).

Entry points
- :func:`evaluate` ``(gt_root, pred_dir, protocol="visdrone", classes="all", config=None) -> EvalResult``:
  a GT folder (VisDrone ``annotations/`` + ``sequences/``, or MOTChallenge ``<seq>/gt/gt.txt``) and a folder of
  result files ``<seq>.txt``. A missing result file is empty output (warning); a result file for an unknown
  sequence, or a malformed line (file and line named), is an :class:`~mttjdt.errors.InputError`.
- :func:`evaluate_sequence` ``(gt_rows, res_rows, width, height, protocol, classes, config) -> SequenceResult``.
- :func:`event_log` ``(gt_rows, res_rows, width, height, protocol="visdrone", classes="all") -> DataFrame``:
  per frame matches (gt_id -> track_id), misses, false positives, ID switches (prev_track_id -> track_id).
- ``attribution``: a cause for every miss, false positive and ID switch of an event log; ``repair``: those errors
  repaired on ground-truth identity (each removes exactly its errors), what ``mttjdt analyze --errors`` costs them by.

Protocols
- ``visdrone``: the official toolkit (Task 4b), rule for rule, quirks included (see ``mttjdt.eval.visdrone``):
  ignored regions (categories 0 and 11) drop GT and result boxes they cover by >= 50% (MATLAB rounding, the
  toolkit's pixel windows); results after the last GT frame dropped; GT tracks split where the category changes;
  matching per category, categories without GT in a sequence skipped (their results are not FP); keep the
  previous match, then an optimal assignment at IoU >= 0.5 with the toolkit's tie-break; an ID switch only if the
  GT was present in the previous frame; MT/PT/ML with the toolkit's row-count comparison (some tracks get no
  label); FM counting annotation gaps; IDF1 from a global trajectory matching; totals summed over
  (sequence, category). Per-class blocks report undefined rates as 0, as the toolkit prints them.
- ``mot``: MOTChallenge as py-motmetrics computes it (its accumulator and metrics; our IoU distances), with
  TrackEval's MOT17 distractor removal; on VisDrone files each category is scored on its own, no VisDrone rule.
HOTA, DetA, AssA, LocA follow TrackEval (mean over alphas 0.05..0.95) in both protocols.
"""

from mttjdt.eval.api import PROTOCOLS, EvalResult, SequenceResult, evaluate, evaluate_sequence
from mttjdt.eval.config import EvalConfig
from mttjdt.eval.events import EVENT_COLUMNS, event_log
from mttjdt.eval.metrics import METRIC_KEYS, Counts, metrics_from_counts

__all__ = [
    "PROTOCOLS",
    "EvalConfig",
    "EvalResult",
    "SequenceResult",
    "evaluate",
    "evaluate_sequence",
    "event_log",
    "EVENT_COLUMNS",
    "METRIC_KEYS",
    "Counts",
    "metrics_from_counts",
]

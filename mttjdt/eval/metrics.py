"""Small pure metric functions and the additive count record both protocols produce.

Every protocol reduces one (sequence, class) pair to a :class:`Counts` record of sums. Totals over sequences and
classes are the element-wise sum of records (a micro average, as the VisDrone toolkit's ``evaluateBenchmark`` and
motmetrics' ``generate_overall`` compute them; HOTA's association and localisation terms are TP-weighted sums, as
TrackEval combines sequences), and :func:`metrics_from_counts` turns any record into the metric dict.

Metric keys (rates as fractions 0..1, counts as ints): see :data:`METRIC_KEYS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

__all__ = [
    "METRIC_KEYS",
    "COUNT_KEYS",
    "Counts",
    "metrics_from_counts",
    "mota",
    "motp_overlap",
    "recall",
    "precision",
    "id_scores",
    "track_labels",
    "fragmentations",
]

#: The paper's Table 3 column order, then the extra columns.
METRIC_KEYS: tuple[str, ...] = (
    "IDF1", "IDP", "IDR", "Rcll", "Prcn", "GT", "MT", "ML", "FP", "FN", "IDSW", "MOTA", "MOTP", "num_objects",
    "PT", "FM", "HOTA", "DetA", "AssA", "LocA",
)
#: Keys whose values are integer counts.
COUNT_KEYS: frozenset[str] = frozenset({"GT", "MT", "PT", "ML", "FP", "FN", "IDSW", "FM", "num_objects"})


@dataclass
class Counts:
    """Additive sums of one (sequence, class) pair, or of any set of them.

    Shapes: A = number of HOTA alphas. ``hota_*`` arrays are ``(A,)``; ``hota_assa_w``/``hota_loca_w`` are AssA and
    LocA multiplied by HOTA_TP (TrackEval's weights for combining).
    """

    num_objects: int = 0  # GT boxes
    num_predictions: int = 0  # result boxes
    matches: int = 0  # CLEAR TP (motmetrics: MATCH + SWITCH events)
    fp: int = 0
    fn: int = 0
    idsw: int = 0
    dist_sum: float = 0.0  # sum of (1 - IoU) over matches
    gt_tracks: int = 0
    mt: int = 0
    pt: int = 0
    ml: int = 0
    fm: int = 0
    idtp: int = 0
    idfp: int = 0
    idfn: int = 0
    hota_tp: np.ndarray | None = None  # (A,)
    hota_fn: np.ndarray | None = None  # (A,)
    hota_fp: np.ndarray | None = None  # (A,)
    hota_assa_w: np.ndarray | None = None  # (A,)
    hota_loca_w: np.ndarray | None = None  # (A,)

    def __add__(self, other: "Counts") -> "Counts":
        out = {}
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if a is None:
                out[f.name] = None if b is None else np.array(b, dtype=float)
            elif b is None:
                out[f.name] = np.array(a, dtype=float) if isinstance(a, np.ndarray) else a
            else:
                out[f.name] = a + b
        return Counts(**out)

    @staticmethod
    def total(records) -> "Counts":
        out = Counts()
        for r in records:
            out = out + r
        return out


def _div(num: float, den: float) -> float:
    """``num / den``, NaN when ``den`` is 0 (the caller decides what a NaN rate means)."""
    return float(num) / float(den) if den else math.nan


def mota(num_misses: int, num_false_positives: int, num_switches: int, num_objects: int) -> float:
    """MOTA = 1 - (FN + FP + IDSW) / GT boxes; NaN without GT boxes."""
    return 1.0 - _div(num_misses + num_false_positives + num_switches, num_objects) if num_objects else math.nan


def motp_overlap(dist_sum: float, num_matches: int) -> float:
    """MOTP as an overlap: 1 - mean(1 - IoU) over matches (the toolkit's formula); 0 without matches (toolkit)."""
    return 1.0 - dist_sum / num_matches if num_matches else 0.0


def recall(num_matches: int, num_objects: int) -> float:
    return _div(num_matches, num_objects)


def precision(num_matches: int, num_false_positives: int) -> float:
    """TP / (TP + FP); 0 without any result box (the toolkit forces a NaN precision to 0)."""
    den = num_matches + num_false_positives
    return num_matches / den if den else 0.0


def id_scores(idtp: int, num_objects: int, num_predictions: int) -> tuple[float, float, float]:
    """(IDF1, IDP, IDR) as Ristani et al.: IDF1 = 2 IDTP / (GT + PRED); IDP = IDTP / PRED (0 without
    predictions, as the toolkit); IDR = IDTP / GT."""
    idf1 = _div(2 * idtp, num_objects + num_predictions)
    idp = idtp / num_predictions if num_predictions else 0.0
    idr = _div(idtp, num_objects)
    return idf1, idp, idr


def track_labels(
    tracked: np.ndarray,
    lengths: np.ndarray,
    last_result_frame: float,
    mostly_tracked: float = 0.8,
    mostly_lost: float = 0.2,
) -> np.ndarray:
    """The VisDrone toolkit's MT/PT/ML label of each GT track: ``(N,)`` int, 1 = MT, 2 = PT, 3 = ML, 0 = none.

    ``tracked``: matched frames per track (N,); ``lengths``: GT rows per track (N,); ``last_result_frame``: the
    largest frame number among the class's result boxes (-inf when there are none).
    With r = tracked / length: r < mostly_lost is ML; else, if last_result_frame >= length (a frame number compared
    with a *row count*: the toolkit's quirk) and r <= mostly_tracked, PT; else r >= mostly_tracked is MT; a track
    that meets none of these (r in [mostly_lost, mostly_tracked) and last_result_frame < length) gets no label, so
    MT + PT + ML can be less than GT.
    """
    tracked = np.asarray(tracked, dtype=np.float64)
    lengths = np.asarray(lengths, dtype=np.float64)
    r = np.divide(tracked, lengths, out=np.zeros_like(tracked), where=lengths > 0)
    labels = np.zeros(len(r), dtype=np.int64)
    ml = r < mostly_lost
    pt = ~ml & (last_result_frame >= lengths) & (r <= mostly_tracked)
    mt = ~ml & ~pt & (r >= mostly_tracked)
    labels[ml] = 3
    labels[pt] = 2
    labels[mt] = 1
    return labels


def fragmentations(track_keys: np.ndarray, frames: np.ndarray) -> int:
    """Toolkit FM: per GT track, the number of tracked-to-untracked transitions between its first and last tracked
    frame, i.e. (number of runs of consecutive tracked frame numbers) - 1; summed over tracks.

    ``track_keys``/``frames``: one entry per *tracked* GT box ``(K,)``; an annotation gap between two tracked
    frames counts as a fragmentation, since the toolkit's tracked-matrix has a 0 there.
    """
    track_keys = np.asarray(track_keys, dtype=np.int64)
    frames = np.asarray(frames, dtype=np.int64)
    if len(frames) < 2:
        return 0
    order = np.lexsort((frames, track_keys))
    k, f = track_keys[order], frames[order]
    same = k[1:] == k[:-1]
    return int(np.count_nonzero(same & (f[1:] - f[:-1] > 1)))


def metrics_from_counts(c: Counts, nan_to_zero: bool = False) -> dict[str, float | int]:
    """The metric dict (keys :data:`METRIC_KEYS`) of a count record.

    ``nan_to_zero``: report undefined rates (no GT, no predictions) as 0, as the toolkit's per-class blocks do.
    """
    idf1, idp, idr = id_scores(c.idtp, c.num_objects, c.num_predictions)
    out: dict[str, float | int] = {
        "IDF1": idf1,
        "IDP": idp,
        "IDR": idr,
        "Rcll": recall(c.matches, c.num_objects),
        "Prcn": precision(c.matches, c.fp),
        "GT": int(c.gt_tracks),
        "MT": int(c.mt),
        "ML": int(c.ml),
        "FP": int(c.fp),
        "FN": int(c.fn),
        "IDSW": int(c.idsw),
        "MOTA": mota(c.fn, c.fp, c.idsw, c.num_objects),
        "MOTP": motp_overlap(c.dist_sum, c.matches),
        "num_objects": int(c.num_objects),
        "PT": int(c.pt),
        "FM": int(c.fm),
    }
    out.update(hota_from_counts(c))
    if nan_to_zero:
        out = {k: (0.0 if isinstance(v, float) and math.isnan(v) else v) for k, v in out.items()}
    return out


def hota_from_counts(c: Counts) -> dict[str, float]:
    """HOTA, DetA, AssA, LocA as TrackEval reports them: the mean over alphas of the per-alpha values, where
    DetA = TP / max(1, TP + FN + FP), AssA = (TP-weighted AssA) / max(1, TP), HOTA = sqrt(DetA * AssA) and
    LocA = max(1e-10, TP-weighted LocA) / max(1e-10, TP)."""
    if c.hota_tp is None:
        return {"HOTA": math.nan, "DetA": math.nan, "AssA": math.nan, "LocA": math.nan}
    tp, fn, fp = c.hota_tp, c.hota_fn, c.hota_fp
    det_a = tp / np.maximum(1.0, tp + fn + fp)
    ass_a = c.hota_assa_w / np.maximum(1.0, tp)
    loc_a = np.maximum(1e-10, c.hota_loca_w) / np.maximum(1e-10, tp)
    hota = np.sqrt(det_a * ass_a)
    return {
        "HOTA": float(np.mean(hota)),
        "DetA": float(np.mean(det_a)),
        "AssA": float(np.mean(ass_a)),
        "LocA": float(np.mean(loc_a)),
    }

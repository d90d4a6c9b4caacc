"""The evaluator's entry points: :func:`evaluate` (folders), :func:`evaluate_sequence` (arrays), :class:`EvalResult`."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mttjdt.data.categories import category_name, class_set
from mttjdt.errors import InputError
from mttjdt.eval.config import EvalConfig
from mttjdt.eval.io import open_gt, result_files
from mttjdt.eval.metrics import COUNT_KEYS, METRIC_KEYS, Counts, metrics_from_counts
from mttjdt.fileio import atomic_write

__all__ = ["PROTOCOLS", "SequenceResult", "EvalResult", "evaluate", "evaluate_sequence", "check_rows"]

PROTOCOLS = ("visdrone", "mot")
_EMPTY = np.zeros((0, 10))


def check_rows(rows, name: str) -> np.ndarray:
    """``rows`` as a float64 ``(M, 10)`` array (M may be 0); anything else is an InputError naming ``name``."""
    a = np.asarray(rows, dtype=np.float64)
    if a.size == 0:
        return a.reshape(0, 10)  # (0, 10)
    if a.ndim != 2 or a.shape[1] != 10:
        raise InputError(f"{name}: expected an array of shape (M, 10), got shape {a.shape}")
    if not np.isfinite(a).all():
        raise InputError(f"{name}: expected finite values")
    return a


def _check_protocol(protocol: str, classes: str):
    if protocol not in PROTOCOLS:
        raise InputError(f"unknown protocol {protocol!r}: expected one of {list(PROTOCOLS)}")
    try:
        return class_set(classes)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def _class_label(cls: int, gt_format: str) -> str:
    return "pedestrian" if gt_format == "motchallenge" else category_name(cls)


@dataclass(frozen=True)
class SequenceResult:
    """The scores of one sequence: one :class:`Counts` per evaluated class (classes with GT; ``mot``: also those
    with output only)."""

    counts_per_class: dict[int, Counts]
    gt_format: str = "visdrone"

    @property
    def counts(self) -> Counts:
        return Counts.total(self.counts_per_class.values())

    @property
    def metrics(self) -> dict[str, float | int]:
        """The sequence's metrics, summed over its classes (the toolkit's per-sequence block)."""
        return metrics_from_counts(self.counts)

    @property
    def per_class(self) -> dict[str, dict[str, float | int]]:
        return {_class_label(c, self.gt_format): metrics_from_counts(v, nan_to_zero=True)
                for c, v in sorted(self.counts_per_class.items())}


def evaluate_sequence(gt_rows, res_rows, width: int | None, height: int | None, protocol: str = "visdrone",
                      classes: str = "all", config: EvalConfig | None = None, gt_format: str = "visdrone"
                      ) -> SequenceResult:
    """Score one sequence.

    ``gt_rows``: (M, 10) annotation rows ``frame,id,x,y,w,h,score,category,truncation,occlusion`` (VisDrone) or
    MOTChallenge GT rows (``gt_format="motchallenge"``: frame,id,x,y,w,h,consider,class,visibility,-1);
    ``res_rows``: (R, 10) result rows ``frame,id,x,y,w,h,score,category,-1,-1``; ``width``/``height``: the image
    size (needed by the visdrone protocol's ignore mask).
    """
    config = config or EvalConfig()
    cls = _check_protocol(protocol, classes)
    gt = check_rows(gt_rows, "gt_rows")
    res = check_rows(res_rows, "res_rows")
    if gt_format not in ("visdrone", "motchallenge"):
        raise InputError(f"unknown gt_format {gt_format!r}: expected 'visdrone' or 'motchallenge'")
    if protocol == "visdrone":
        from mttjdt.eval.sequence import class_counts
        from mttjdt.eval.visdrone import prepare_visdrone

        if gt_format != "visdrone":
            raise InputError("the visdrone protocol needs VisDrone ground truth (categories 0..11)")
        if width is None or height is None or width < 1 or height < 1:
            raise InputError(f"the visdrone protocol needs the image size, got {width}x{height}")
        p = prepare_visdrone(gt, res, int(width), int(height), cls, config)
        return SequenceResult(class_counts(p, config)[0], gt_format)
    from mttjdt.eval.mot import mot_class_counts, prepare_mot

    p = prepare_mot(gt, res, cls, gt_format, config)
    counts, _ = mot_class_counts(p, config)
    return SequenceResult(counts, gt_format)


def _json_value(key: str, v):
    if key in COUNT_KEYS:
        return int(v)
    v = float(v)
    return v if math.isfinite(v) else None


@dataclass(frozen=True)
class EvalResult:
    """Scores of a whole folder: per sequence, per class, OVERALL (micro averages over (sequence, class))."""

    protocol: str
    classes: str
    sequences: dict[str, SequenceResult]
    gt_format: str = "visdrone"
    config: EvalConfig = field(default_factory=EvalConfig)

    @property
    def overall(self) -> dict[str, float | int]:
        return metrics_from_counts(Counts.total(r.counts for r in self.sequences.values()))

    @property
    def per_sequence(self) -> dict[str, dict[str, float | int]]:
        return {name: r.metrics for name, r in self.sequences.items()}

    @property
    def per_class(self) -> dict[str, dict[str, float | int]]:
        by_class: dict[int, list[Counts]] = {}
        for r in self.sequences.values():
            for c, v in r.counts_per_class.items():
                by_class.setdefault(c, []).append(v)
        return {_class_label(c, self.gt_format): metrics_from_counts(Counts.total(v), nan_to_zero=True)
                for c, v in sorted(by_class.items())}

    def to_dict(self) -> dict:
        """``{"OVERALL": {...}, "<seq>": {...}, "per_class": {...}}``; rates as fractions, counts as ints, an
        undefined rate as null."""
        def clean(m):
            return {k: _json_value(k, m[k]) for k in METRIC_KEYS}

        out = {"OVERALL": clean(self.overall)}
        for name, m in self.per_sequence.items():
            out[name] = clean(m)
        out["per_class"] = {c: clean(m) for c, m in self.per_class.items()}
        return out

    def table(self):
        """A pandas DataFrame: rows = sequences then OVERALL, columns = :data:`METRIC_KEYS` (paper order)."""
        import pandas as pd

        rows = dict(self.per_sequence)
        rows["OVERALL"] = self.overall
        df = pd.DataFrame.from_dict(rows, orient="index")[list(METRIC_KEYS)]
        for k in COUNT_KEYS:
            df[k] = df[k].astype("int64")
        return df

    def write_json(self, path: str | Path, extra: dict | None = None) -> None:
        """The scores as JSON (atomically); ``extra``: more top-level keys about the run (e.g. its engine)."""
        with atomic_write(path) as fh:
            json.dump({**self.to_dict(), **(extra or {})}, fh, indent=2, allow_nan=False)
            fh.write("\n")

    def write_csv(self, path: str | Path) -> None:
        """One row per sequence, OVERALL, then one per class (``class:<name>``); rates as fractions."""
        import pandas as pd

        df = self.table()
        pc = pd.DataFrame.from_dict(self.per_class, orient="index")
        if len(pc):
            pc = pc[list(METRIC_KEYS)]
            pc.index = [f"class:{c}" for c in pc.index]
            df = pd.concat([df, pc])
        df.index.name = "sequence"
        with atomic_write(path) as fh:
            df.to_csv(fh)


def _fast_reader_for(paths) -> None:
    """Load pandas up front when the files to read are large together (``mttjdt.data.textrows.PANDAS_MIN_BYTES``):
    the text reader then takes pandas' C reader for every one of them, which pays its import back."""
    import sys

    from mttjdt.data.textrows import PANDAS_MIN_BYTES

    if "pandas" in sys.modules:
        return
    total = 0
    for p in paths:
        try:
            total += Path(p).stat().st_size if p is not None else 0
        except OSError:
            pass
    if total >= PANDAS_MIN_BYTES:
        import pandas  # noqa: F401 - the reader looks for it


def evaluate(gt_root, pred_dir, protocol: str = "visdrone", classes: str = "all",
             config: EvalConfig | None = None) -> EvalResult:
    """Score a results folder against a GT folder (VisDrone or MOTChallenge layout, see ``mttjdt.eval.io``).

    A sequence without a result file counts as empty output (warning); a result file for an unknown sequence and a
    malformed line (file and line named) are errors.
    """
    config = config or EvalConfig()
    _check_protocol(protocol, classes)
    gts = open_gt(gt_root, need_size=protocol == "visdrone")
    files = result_files(pred_dir, gts.names)
    _fast_reader_for(list(files.values()) + [s.gt_path for s in gts.sequences])
    out = {}
    for seq in gts.sequences:
        gt = gts.read_gt(seq)
        path = files[seq.name]
        res = gts.read_result(path) if path is not None else _EMPTY
        out[seq.name] = evaluate_sequence(gt, res, seq.width, seq.height, protocol, classes, config,
                                          gt_format=gts.gt_format)
    return EvalResult(protocol, classes, out, gts.gt_format, config)

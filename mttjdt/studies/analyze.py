"""Failure analysis in the paper's way (Section V-A, Table 3 and Fig. 7): which sequence characteristics go with
poor tracking?

Given a split with ground truth and a folder of tracker results, :func:`analyze` writes into ``OUT/``:

* ``table3.md`` / ``table3.csv`` — per sequence and OVERALL, in the layout of the paper's Table 3 (IDF1 IDP IDR
  Rcll Prcn GT MT ML FP FN IDSW MOTA MOTP # objects; rates in percent), with the paper's own Table 3 in
  ``table3.md`` below it, labelled as the paper's.
* ``characteristics.csv`` — per sequence: the characteristics (size, center_move, density, brightness, people,
  vehicles, occlusion, SCDB) with MOTA and IDF1 (raw values), and ``..._norm`` columns: each min-max normalised
  over the sequences to [0, 1] (a constant column becomes 0.5).
* ``fig7a.png`` — the normalised characteristics and MOTA/IDF1 per sequence (the paper's Fig. 7a).
* ``fig7b.png`` — MOTA and IDF1 against normalised SCDB with least-squares lines and Pearson r (Fig. 7b).
* ``fits.csv`` — the linear fit (slope, intercept on the normalised characteristic, Pearson r, p-value, n) of MOTA
  and IDF1 against every characteristic, SCDB first.

Characteristics are computed by :mod:`mttjdt.data.characteristics`; metrics by :mod:`mttjdt.eval`. Both can be
handed in instead (``characteristics=`` a DataFrame, ``evaluation=`` an :class:`Evaluation`), which is how the
tests feed hand-made numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping, Sequence

import numpy as np
import pandas as pd

from mttjdt.studies.paper_tables import PAPER_TABLE3_COLUMNS, PAPER_TABLE3_LABEL, RATE_METRICS, paper_table3
from mttjdt.errors import InputError
from mttjdt.fileio import atomic_write, atomic_write_text

__all__ = [
    "CHARACTERISTICS",
    "FIG7_METRICS",
    "TABLE3_COLUMNS",
    "AnalyzeConfig",
    "Evaluation",
    "LinearFit",
    "AnalyzeResult",
    "normalise",
    "linear_fit",
    "fit_table",
    "table3",
    "format_table3_md",
    "analyze",
]

#: Per-sequence characteristics of Fig. 7 (SCDB = size x center_move x density x brightness).
CHARACTERISTICS: tuple[str, ...] = ("size", "center_move", "density", "brightness", "people", "vehicles",
                                    "occlusion", "SCDB")
#: The metrics Fig. 7 plots against them.
FIG7_METRICS: tuple[str, ...] = ("MOTA", "IDF1")
#: Table 3's columns.
TABLE3_COLUMNS: tuple[str, ...] = PAPER_TABLE3_COLUMNS

# Names under which an evaluator may report a Table 3 quantity (first match wins).
_ALIASES: dict[str, tuple[str, ...]] = {
    "IDF1": ("IDF1", "idf1"),
    "IDP": ("IDP", "idp"),
    "IDR": ("IDR", "idr"),
    "Rcll": ("Rcll", "recall", "Recall"),
    "Prcn": ("Prcn", "precision", "Precision"),
    "GT": ("GT", "num_unique_objects", "gt_tracks", "GT_IDs"),
    "MT": ("MT", "mostly_tracked"),
    "ML": ("ML", "mostly_lost"),
    "FP": ("FP", "num_false_positives"),
    "FN": ("FN", "num_misses"),
    "IDSW": ("IDSW", "IDs", "num_switches"),
    "MOTA": ("MOTA", "mota"),
    "MOTP": ("MOTP", "motp"),
    "# objects": ("# objects", "num_objects", "GT_boxes", "gt_boxes", "num_gt", "GT_dets"),
}


@dataclass(frozen=True)
class AnalyzeConfig:
    """Settings of :func:`analyze`."""

    #: Evaluation protocol: "visdrone" (official toolkit rules) or "mot".
    protocol: Literal["visdrone", "mot"] = "visdrone"
    #: Scored classes: "all" (the paper's 10) or "challenge" (the toolkit's 5).
    classes: Literal["all", "challenge"] = "all"
    #: The characteristic the headline fit (Fig. 7b) is against.
    fit_against: str = "SCDB"
    #: Image resolution of the PNGs (dots per inch).
    dpi: int = 110

    def __post_init__(self):
        if self.protocol not in ("visdrone", "mot"):
            raise ValueError(f"protocol: expected 'visdrone' or 'mot', got {self.protocol!r}")
        if self.classes not in ("all", "challenge"):
            raise ValueError(f"classes: expected 'all' or 'challenge', got {self.classes!r}")
        if self.fit_against not in CHARACTERISTICS:
            raise ValueError(f"fit_against: expected one of {list(CHARACTERISTICS)}, got {self.fit_against!r}")


@dataclass(frozen=True)
class Evaluation:
    """What the analysis needs from an evaluation: overall and per-sequence metrics (rates as fractions)."""

    overall: Mapping[str, Any]
    #: sequence -> metric -> value
    per_sequence: Mapping[str, Mapping[str, Any]]


@dataclass(frozen=True)
class LinearFit:
    """Least-squares line ``y = slope * x + intercept`` and the Pearson correlation of x and y."""

    x: str
    y: str
    slope: float
    intercept: float
    r: float
    p_value: float
    n: int


@dataclass
class AnalyzeResult:
    """What :func:`analyze` produced."""

    out_dir: Path
    table3: pd.DataFrame
    characteristics: pd.DataFrame
    fits: pd.DataFrame
    files: list[Path] = field(default_factory=list)


def normalise(df: pd.DataFrame) -> pd.DataFrame:
    """Min-max normalise every column to [0, 1] over the rows; a constant (or single-row) column becomes 0.5 and
    NaNs stay NaN."""
    out = df.astype(float).copy()
    for c in out.columns:
        col = out[c]
        lo, hi = col.min(skipna=True), col.max(skipna=True)
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo <= 0:
            out[c] = np.where(col.notna(), 0.5, np.nan)
        else:
            out[c] = (col - lo) / (hi - lo)
    return out


def linear_fit(x: Sequence[float], y: Sequence[float], x_name: str = "x", y_name: str = "y") -> LinearFit:
    """Fit ``y`` on ``x`` by least squares over the pairs where both are finite.

    Fewer than 2 pairs, or a constant x, give NaN slope/intercept; r and p need 3 pairs and non-constant x and y.
    """
    from scipy import stats

    xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(xa) & np.isfinite(ya)
    xa, ya = xa[ok], ya[ok]
    n = int(len(xa))
    nan = float("nan")
    if n < 2 or np.ptp(xa) == 0:
        return LinearFit(x_name, y_name, nan, nan, nan, nan, n)
    slope, intercept = np.polyfit(xa, ya, 1)
    r = p = nan
    if n >= 3 and np.ptp(ya) > 0:
        res = stats.pearsonr(xa, ya)
        r, p = float(res.statistic), float(res.pvalue)
    return LinearFit(x_name, y_name, float(slope), float(intercept), r, p, n)


def fit_table(df: pd.DataFrame, xs: Sequence[str], ys: Sequence[str]) -> pd.DataFrame:
    """One :class:`LinearFit` per (x, y) pair of columns of ``df`` (the x columns as given, e.g. normalised)."""
    rows = [vars(linear_fit(df[x], df[y], x, y)) for x in xs if x in df for y in ys if y in df]
    return pd.DataFrame(rows, columns=["x", "y", "slope", "intercept", "r", "p_value", "n"])


def _pick(metrics: Mapping[str, Any], name: str) -> float:
    for a in _ALIASES[name]:
        if a in metrics and metrics[a] is not None:
            try:
                return float(metrics[a])
            except (TypeError, ValueError):
                continue
    return float("nan")


def table3(evaluation: Evaluation, order: Sequence[str] | None = None) -> pd.DataFrame:
    """Per-sequence rows (``order``, default sorted) + "OVERALL", Table 3's columns; rates in percent."""
    names = list(order) if order is not None else sorted(evaluation.per_sequence)
    rows = {}
    for name, metrics in [(n, evaluation.per_sequence[n]) for n in names] + [("OVERALL", evaluation.overall)]:
        rows[name] = {c: _pick(metrics, c) * (100.0 if c in RATE_METRICS else 1.0) for c in TABLE3_COLUMNS}
    df = pd.DataFrame.from_dict(rows, orient="index")[list(TABLE3_COLUMNS)]
    df.index.name = "sequence"
    return df


def _cell(v: float, c: str) -> str:
    if v is None or not math.isfinite(v):
        return "—"
    return f"{v:.1f}%" if c in RATE_METRICS else f"{v:,.0f}"


def _md(df: pd.DataFrame, first: str) -> str:
    lines = [f"| {first} | " + " | ".join(df.columns) + " |", "|---|" + "|".join("---:" for _ in df.columns) + "|"]
    for name, row in df.iterrows():
        lines.append(f"| {name} | " + " | ".join(_cell(row[c], c) for c in df.columns) + " |")
    return "\n".join(lines)


def format_table3_md(table: pd.DataFrame, title: str = "Per-sequence evaluation (this workbench's run)",
                     notes: Sequence[str] = ()) -> str:
    """``table3.md``: ours in Table 3's layout, then the paper's Table 3, labelled as the paper's."""
    parts = [f"# {title}", ""] + [f"- {n}" for n in notes] + ["", _md(table, "Datasets"), "",
             "## The paper's Table 3 (for reference — NOT our numbers)", "", PAPER_TABLE3_LABEL, "",
             _md(paper_table3(), "Datasets"), ""]
    return "\n".join(parts)


def characteristics_for(split_dir: Path) -> pd.DataFrame:
    """Per-sequence characteristics of a split from :mod:`mttjdt.data.characteristics` (index = sequence)."""
    from mttjdt.data.characteristics import characterize_split

    return characterize_split(split_dir, progress=False)


def evaluate_for(split_dir: Path, pred_dir: Path, protocol: str, classes: str) -> Evaluation:
    """Evaluate ``pred_dir`` against the split with :func:`mttjdt.eval.evaluate`."""
    from mttjdt.eval import evaluate

    res = evaluate(split_dir, pred_dir, protocol=protocol, classes=classes)
    per = res.per_sequence
    if isinstance(per, pd.DataFrame):
        per = per.to_dict(orient="index")
    return Evaluation(dict(res.overall), {str(k): dict(v) for k, v in dict(per).items()})


def analyze(
    data_dir: str | Path,
    pred_dir: str | Path,
    out_dir: str | Path,
    cfg: AnalyzeConfig = AnalyzeConfig(),
    characteristics: pd.DataFrame | None = None,
    evaluation: Evaluation | None = None,
) -> AnalyzeResult:
    """Table 3 and Fig. 7 for the results in ``pred_dir`` on the split ``data_dir`` (see the module docstring)."""
    data_dir, pred_dir, out = Path(data_dir), Path(pred_dir), Path(out_dir)
    if evaluation is None or characteristics is None:
        if not (data_dir / "sequences").is_dir() or not (data_dir / "annotations").is_dir():
            raise InputError("expected a split folder with sequences/ and annotations/ (ground truth)", data_dir)
    if evaluation is None:
        if not pred_dir.is_dir() or not any(pred_dir.glob("*.txt")):
            raise InputError("expected a folder of tracker results <sequence>.txt", pred_dir)
        evaluation = evaluate_for(data_dir, pred_dir, cfg.protocol, cfg.classes)
    if characteristics is None:
        characteristics = characteristics_for(data_dir)
    chars = characteristics.copy()
    chars.index = chars.index.astype(str)
    missing = [c for c in CHARACTERISTICS if c not in chars.columns]
    if missing:
        raise InputError(f"characteristics lack column(s) {missing}; have {list(chars.columns)}")
    seqs = [s for s in chars.index if s in evaluation.per_sequence]
    if not seqs:
        raise InputError(f"no sequence has both characteristics and results: characteristics for "
                         f"{list(chars.index)[:5]}, results for {list(evaluation.per_sequence)[:5]}", pred_dir)
    out.mkdir(parents=True, exist_ok=True)

    t3 = table3(evaluation, order=seqs)
    joined = chars.loc[seqs, list(CHARACTERISTICS)].astype(float)
    for m in FIG7_METRICS:
        joined[m] = t3.loc[seqs, m]  # percent
    norm = normalise(joined)
    table = joined.join(norm.add_suffix("_norm"))
    table.insert(0, "index", np.arange(1, len(seqs) + 1))
    table.index.name = "sequence"
    xs = [cfg.fit_against] + [c for c in CHARACTERISTICS if c != cfg.fit_against]
    # fit the metric (in %) on the normalised characteristic; r is the same as on the raw one
    fits = fit_table(pd.concat([norm[list(CHARACTERISTICS)], joined[list(FIG7_METRICS)]], axis=1), xs,
                     FIG7_METRICS)

    files = []
    with atomic_write(out / "table3.csv") as fh:
        t3.to_csv(fh, float_format="%.6g")
    files.append(out / "table3.csv")
    notes = [f"results: `{pred_dir}`; ground truth: `{data_dir}`",
             f"protocol: {cfg.protocol}; classes: {cfg.classes}; GT = ground-truth tracks, # objects = GT boxes"]
    atomic_write_text(out / "table3.md", format_table3_md(t3, notes=notes))
    files.append(out / "table3.md")
    with atomic_write(out / "characteristics.csv") as fh:
        table.to_csv(fh, float_format="%.6g")
    files.append(out / "characteristics.csv")
    with atomic_write(out / "fits.csv") as fh:
        fits.to_csv(fh, index=False, float_format="%.6g")
    files.append(out / "fits.csv")
    files += _plot_fig7(norm, joined, fits, out, cfg)
    return AnalyzeResult(out, t3, table, fits, files)


def _plot_fig7(norm: pd.DataFrame, raw: pd.DataFrame, fits: pd.DataFrame, out: Path, cfg: AnalyzeConfig) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    n = len(norm)
    x = np.arange(1, n + 1)
    # (a) normalised characteristics and metrics per sequence
    fig, ax = plt.subplots(figsize=(max(6.0, 0.45 * n + 3), 4.2))
    for c in CHARACTERISTICS:
        if c == "SCDB":
            continue
        ax.plot(x, norm[c], marker=".", lw=1, alpha=0.8, label=c)
    for m, style in zip(FIG7_METRICS, ("k-o", "k--s")):
        ax.plot(x, norm[m], style, lw=2, ms=4, label=m)
    ax.set_xticks(x)
    ax.set_xlabel("sequence (see characteristics.csv for names)")
    ax.set_ylabel("normalised score (min-max over sequences)")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title("(a) sequence characteristics vs MOTA and IDF1")
    ax.legend(fontsize=7, ncol=2, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    pa = out / "fig7a.png"
    with atomic_write(pa, "wb") as fh:
        fig.savefig(fh, format="png", dpi=cfg.dpi)
    plt.close(fig)

    # (b) MOTA and IDF1 against normalised SCDB, with the fits
    key = cfg.fit_against
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    xs = norm[key].to_numpy(dtype=float)
    for m, color, marker in zip(FIG7_METRICS, ("#4c72b0", "#dd8452"), ("o", "s")):
        ys = raw[m].to_numpy(dtype=float)
        f = fits[(fits["x"] == key) & (fits["y"] == m)].iloc[0]
        label = f"{m}: r = {f['r']:.2f}" if math.isfinite(f["r"]) else f"{m}: r undefined"
        ax.scatter(xs, ys, color=color, marker=marker, label=label, zorder=3)
        if math.isfinite(f["slope"]):
            gx = np.linspace(0.0, 1.0, 2)
            ax.plot(gx, f["slope"] * gx + f["intercept"], color=color, lw=1.5)
    ax.set_xlabel(f"{key} (normalised)")
    ax.set_ylabel("%")
    ax.set_title(f"(b) MOTA and IDF1 against {key}, linear fit")
    ax.legend(fontsize=8)
    fig.tight_layout()
    pb = out / "fig7b.png"
    with atomic_write(pb, "wb") as fh:
        fig.savefig(fh, format="png", dpi=cfg.dpi)
    plt.close(fig)
    return [pa, pb]

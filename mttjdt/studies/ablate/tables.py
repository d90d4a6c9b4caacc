"""The ablation's metrics and tables: picking the metrics from an evaluator's output, mean ± std per configuration
(:func:`summarize_runs`), and the Markdown of ``table.md`` and ``tracker_table.md``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np
import pandas as pd

from mttjdt.studies.paper_tables import (
    PAPER_TABLE2_COLUMNS,
    PAPER_TABLE2_LABEL,
    RATE_METRICS,
    paper_table2,
)

if TYPE_CHECKING:
    from mttjdt.studies.ablate.backbone import BackboneInit
    from mttjdt.studies.ablate.plan import AblationConfig

__all__ = ["METRICS", "LOWER_IS_BETTER", "REFERENCE_CONFIG", "SPREAD_FACTOR", "MARK_UP", "MARK_DOWN", "pick_metrics",
           "summarize_runs", "differences_to_reference", "format_cell", "arrow", "md_table", "format_differences_md",
           "format_table_md", "format_tracker_table_md"]

#: The metrics of the ablation tables, in the paper's column order (+ HOTA, which the paper does not report).
METRICS: tuple[str, ...] = PAPER_TABLE2_COLUMNS + ("HOTA",)
#: Metrics where lower is better (the arrow in the tables).
LOWER_IS_BETTER: frozenset[str] = frozenset({"FN", "FP", "IDSW"})

#: The configuration the others are compared with in ``table.md``'s difference table.
REFERENCE_CONFIG = "BM"
#: A difference to the reference is marked when |mean_cfg - mean_ref| > SPREAD_FACTOR * max(std_cfg, std_ref).
SPREAD_FACTOR = 2.0
#: Marks of a marked difference: the configuration's mean is above / below the reference's.
MARK_UP, MARK_DOWN = "▲", "▼"

# Names under which an evaluator may report a metric (first match wins).
_METRIC_ALIASES: dict[str, tuple[str, ...]] = {
    "MOTA": ("MOTA", "mota"),
    "MOTP": ("MOTP", "motp"),
    "IDF1": ("IDF1", "idf1"),
    "Prcn": ("Prcn", "precision", "Precision"),
    "Rcll": ("Rcll", "recall", "Recall"),
    "IDP": ("IDP", "idp"),
    "IDR": ("IDR", "idr"),
    "FN": ("FN", "num_misses", "CLR_FN"),
    "FP": ("FP", "num_false_positives", "CLR_FP"),
    "IDSW": ("IDSW", "IDs", "num_switches", "IDSWs"),
    "HOTA": ("HOTA", "hota"),
}


def pick_metrics(overall: Mapping[str, Any]) -> dict[str, float]:
    """The ablation metrics from an evaluator's overall dict (rates as fractions); missing ones are NaN."""
    out = {}
    for m in METRICS:
        val = next((overall[a] for a in _METRIC_ALIASES[m] if a in overall and overall[a] is not None), float("nan"))
        out[m] = float(val)
    return out


def summarize_runs(runs: pd.DataFrame, order: Sequence[str] | None = None, key: str = "config") -> pd.DataFrame:
    """Mean and sample std (ddof=1; NaN for one repeat) per configuration of every metric in ``runs``.

    Rates (fractions in ``runs``) come out in percent, counts as they are. Columns: ``repeats``, then for each
    metric ``<m>`` and ``<m>_std``; index ``key`` in ``order`` (default: first appearance).
    """
    order = list(order) if order is not None else list(dict.fromkeys(runs[key]))
    cols = {"repeats": runs.groupby(key).size()}
    for m in METRICS:
        if m not in runs:
            continue
        vals = runs[m].astype(float) * (100.0 if m in RATE_METRICS else 1.0)
        g = vals.groupby(runs[key])
        cols[m] = g.mean()
        cols[f"{m}_std"] = g.std(ddof=1)
    table = pd.DataFrame(cols).reindex(order)
    table.index.name = key
    table["repeats"] = table["repeats"].fillna(0).astype(int)
    return table


def differences_to_reference(table: pd.DataFrame, reference: str = REFERENCE_CONFIG,
                             factor: float = SPREAD_FACTOR) -> pd.DataFrame | None:
    """Each configuration's mean difference to ``reference``, and whether it exceeds the spread over seeds.

    ``table``: as :func:`summarize_runs` (``<m>`` mean, ``<m>_std`` sample std). Returns one row per configuration
    other than ``reference`` (table order) with ``<m>`` = mean - reference's mean (same units as ``table``) and
    ``<m>_marked`` = ``|<m>| > factor * max(std, reference's std)``; False wherever either std is missing or not
    finite (one seed) or a mean is missing. None when ``reference`` is not a row of ``table``.
    """
    if reference not in table.index:
        return None
    ref = table.loc[reference]
    others = table.drop(index=reference)
    cols = {}
    for m in METRICS:
        if m not in table:
            continue
        diff = others[m].astype(float) - float(ref[m])
        std_col = f"{m}_std"
        std = others[std_col].astype(float) if std_col in table else pd.Series(np.nan, index=others.index)
        ref_std = float(ref[std_col]) if std_col in table else float("nan")
        spread = np.maximum(std.to_numpy(), ref_std)  # NaN where either is NaN
        finite = np.isfinite(diff.to_numpy()) & np.isfinite(spread)
        cols[m] = diff
        cols[f"{m}_marked"] = pd.Series(finite & (np.abs(diff.to_numpy()) > factor * np.where(finite, spread, 0.0)),
                                        index=others.index)
    out = pd.DataFrame(cols, index=others.index)
    out.index.name = table.index.name
    return out


def _format_difference(diff: float, marked: bool, metric: str) -> str:
    """``"+16.0"`` (a count: ``"+12"``); ``"**+16.0** ▲"`` when marked; ``"0"`` when equal; ``"—"`` when missing."""
    if diff is None or not math.isfinite(diff):
        return "—"
    if diff == 0:
        return "0"
    if metric in RATE_METRICS or abs(diff - round(diff)) >= 1e-9:
        text = f"{diff:+,.1f}"
    else:
        text = f"{diff:+,.0f}"
    return f"**{text}** {MARK_UP if diff > 0 else MARK_DOWN}" if marked else text


def format_differences_md(table: pd.DataFrame, reference: str = REFERENCE_CONFIG,
                          factor: float = SPREAD_FACTOR) -> str | None:
    """The difference table of ``table.md``: a caption with the marking rule, the table
    (:func:`differences_to_reference`), and what a mark means. None when ``reference`` is not a row of ``table``."""
    diffs = differences_to_reference(table, reference, factor)
    if diffs is None:
        return None
    head = "| Models | " + " | ".join(f"{m} {arrow(m)}" for m in METRICS if m in diffs) + " |"
    sep = "|---|" + "|".join("---:" for m in METRICS if m in diffs) + "|"
    lines = [head, sep]
    for name, row in diffs.iterrows():
        cells = [_format_difference(float(row[m]), bool(row[f"{m}_marked"]), m) for m in METRICS if m in diffs]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join([
        f"### Difference to {reference}",
        "",
        f"Each configuration's mean minus {reference}'s mean (rates in percentage points). A difference is marked"
        f" (bold, {MARK_UP} above / {MARK_DOWN} below {reference}) when |mean_cfg − mean_{reference}| >"
        f" {factor:g} × max(std_cfg, std_{reference}), std = the sample std over seeds shown above; with one seed"
        " nothing is marked.",
        "",
        *lines,
        "",
        f"{MARK_UP}/{MARK_DOWN}: the change is larger than {factor:g} times the seed-to-seed spread of either"
        " configuration — a rough screen over few seeds, not a significance test with a p-value. Whether it is an"
        " improvement is the column's arrow (↑ higher is better, ↓ lower is better).",
    ])


def format_cell(value: float, std: float | None, metric: str) -> str:
    """One table cell: ``"26.0 ± 2.0"`` for a rate (percent, one decimal), ``"1,234 ± 10.0"`` for a count; ``"—"``
    for a missing value; no ``± ...`` when ``std`` is None or not finite."""
    if value is None or not math.isfinite(value):
        return "—"
    if metric in RATE_METRICS:
        text = f"{value:.1f}"
        if std is not None and math.isfinite(std):
            text += f" ± {std:.1f}"
        return text
    text = f"{value:,.0f}" if abs(value - round(value)) < 1e-9 else f"{value:,.1f}"
    if std is not None and math.isfinite(std):
        text += f" ± {std:,.1f}"
    return text


def arrow(m: str) -> str:
    """``"↓"`` for a metric where lower is better, else ``"↑"``."""
    return "↓" if m in LOWER_IS_BETTER else "↑"


def md_table(df: pd.DataFrame, metrics: Sequence[str], first: str, with_std: bool) -> str:
    """A Markdown table of ``df`` (one row per index entry; first column header ``first``), one column per metric,
    with ``± <metric>_std`` in each cell when ``with_std``."""
    head = f"| {first} | " + " | ".join(f"{m} {arrow(m)}" for m in metrics) + " |"
    sep = "|---|" + "|".join("---:" for _ in metrics) + "|"
    lines = [head, sep]
    for name, row in df.iterrows():
        cells = [format_cell(row.get(m, float("nan")), row.get(f"{m}_std") if with_std else None, m) for m in metrics]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def format_table_md(table: pd.DataFrame, cfg: AblationConfig, train_dir: Path | str | None = None,
                    eval_dir: Path | str | None = None, tracker_table: pd.DataFrame | None = None,
                    runs: pd.DataFrame | None = None, backbone: BackboneInit | None = None,
                    effects_md: str | None = None) -> str:
    """``table.md``: our ablation (mean ± std), each configuration's difference to BM with the differences beyond
    the spread over seeds marked (:func:`format_differences_md`), then the paper's Table 2 clearly labelled, then
    notes. ``backbone``: where every configuration's backbone started from (a line of the header); ``effects_md``:
    the paired module-effects section (:func:`mttjdt.studies.ablate.effects.format_effects_md`), after the
    difference table."""
    steps = ""
    if runs is not None and "train_steps" in runs and runs["train_steps"].notna().any():
        per = runs.groupby("config", sort=False)["train_steps"].apply(
            lambda v: "/".join(str(int(x)) for x in v if x == x))
        steps = "- optimizer steps reached (per seed): " + ", ".join(f"{c} {per[c]}" for c in table.index if c in per)
    reps = f"mean ± sample std over {cfg.repeats} seeds ({', '.join(map(str, cfg.seeds))})" if cfg.repeats > 1 \
        else f"one run, seed {cfg.seed} (use --repeats K for mean ± std)"
    parts = [
        "# Ablation study (this workbench's run)",
        "",
        f"- training data: `{train_dir}`; evaluated on: `{eval_dir}`" if train_dir is not None else None,
        f"- evaluation restricted to the first {cfg.eval_frames} frames of every sequence" if cfg.eval_frames else None,
        f"- budget per configuration: {cfg.budget.label}; {reps}",
        steps or None,
        f"- every configuration's backbone started from {backbone.description}" if backbone is not None else None,
        f"- protocol: {cfg.protocol}; classes: {cfg.classes}; rates in %",
        "",
        md_table(table, METRICS, "Models", with_std=True),
        "",
    ]
    differences = format_differences_md(table)
    if differences is not None:
        parts += [differences, ""]
    if effects_md is not None:
        parts += [effects_md, ""]
    parts += [
        f"## {PAPER_TABLE2_LABEL.split(' — ')[0]} (for reference — NOT our numbers)",
        "",
        PAPER_TABLE2_LABEL,
        "",
        md_table(paper_table2(), PAPER_TABLE2_COLUMNS, "Models", with_std=False),
        "",
        "The paper's numbers come from real VisDrone2019 video and an ImageNet-initialised model trained on a GPU;"
        " compare directions (which module helps or hurts), not absolute values.",
    ]
    if tracker_table is not None:
        parts += ["", "The tracker-level ablation at fixed detections is in `tracker_table.md`."]
    return "\n".join(p for p in parts if p is not None) + "\n"


def format_tracker_table_md(table: pd.DataFrame, cfg: AblationConfig, source: str,
                            det_dirs: Sequence[Path]) -> str:
    """``tracker_table.md``: every tracker variant on one model's fixed detections."""
    reps = (f"mean ± sample std over the detections of {len(det_dirs)} seeds" if len(det_dirs) > 1
            else f"seed {cfg.seed}")
    return "\n".join([
        "# Tracker-level ablation at fixed detections (this workbench's run)",
        "",
        f"- detections: configuration {source} ({reps}), re-tracked without the network: "
        + ", ".join(f"`{d}`" for d in det_dirs),
        f"- protocol: {cfg.protocol}; classes: {cfg.classes}; rates in %",
        "- `chaining only (M4 off)` is the tracker of the configurations without M4; `ChainingX (mttjdt preset)`"
        " the tracker of those with M4 (paper: buffer 10, detection threshold 0.3); `ByteTrack preset` ignores"
        " the paired boxes (its own thresholds: 0.5 / 0.6, buffer 30).",
        "",
        md_table(table, METRICS, "Tracker", with_std=len(det_dirs) > 1),
        "",
    ])

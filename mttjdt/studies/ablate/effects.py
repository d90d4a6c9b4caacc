"""What each module buys: the effect of switching one module on, measured between two configurations that differ in
that module alone, paired by seed.

A configuration with M3 or M4 shares its trained model with the configuration without it (same seed), so most of
the seed-to-seed spread (the training run) cancels in their per-seed difference; M1 and M2 change the network, and
their per-seed pairs share only the seed's data order and initialisation. :func:`module_effects` reports both views:

* ``paired``: the mean and sample std of the per-seed differences ``d_s = metric(with, s) - metric(without, s)``;
  marked when ``|mean d| > factor * std d`` (the difference is larger than its own spread over seeds);
* ``unpaired``: ``|mean(with) - mean(without)| > factor * max(std(with), std(without))`` (the rule of ``table.md``'s
  difference table: larger than either configuration's spread);
* ``seeds_to_resolve``: how many seeds the paired mean would need for its standard error (``std d / sqrt(n)``) to be
  ``1 / factor`` of the effect, ``ceil((factor * std d / |mean d|)^2)``, assuming the measured spread holds;
* the statistics a finding is judged by: ``ci_low``, ``ci_high``, the 95% interval of the mean paired difference
  (Student's t with n - 1 degrees of freedom), ``p_value`` of the two-sided paired t-test (mean difference 0), and
  ``p_holm``, Holm's step-down correction of the p-values across the modules of the table, metric by metric (each
  metric asks "which of these modules changes it": one family of as many tests as module pairs). A module's
  effect on a metric is a **finding** when ``p_holm < 0.05`` (``finding`` column); otherwise it is not resolved at
  that budget, and its interval says how large it could be.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pandas as pd

from mttjdt.studies.ablate.plan import Modules
from mttjdt.studies.ablate.tables import LOWER_IS_BETTER, RATE_METRICS, SPREAD_FACTOR

__all__ = ["module_pairs", "module_effects", "format_effects_md", "holm", "holm_by", "paired_t", "EFFECT_METRICS",
           "ALPHA"]

#: The family-wise error rate a finding is held to (Holm-corrected p-value below it).
ALPHA = 0.05


def paired_t(d) -> tuple[float, float, float]:
    """``(ci_low, ci_high, p_value)`` of the mean of the paired differences ``d``: the 95% Student-t interval and
    the two-sided t-test of mean 0. NaN with fewer than 2 differences; a zero spread gives a zero-width interval
    and p 0 (or 1 when the mean is 0 too)."""
    from scipy import stats

    d = np.asarray(d, dtype=np.float64)
    n = len(d)
    if n < 2:
        return math.nan, math.nan, math.nan
    mean, sd = float(d.mean()), float(d.std(ddof=1))
    if sd == 0:
        return mean, mean, (1.0 if mean == 0 else 0.0)
    se = sd / math.sqrt(n)
    half = float(stats.t.ppf(0.975, n - 1)) * se
    p = float(2 * stats.t.sf(abs(mean) / se, n - 1))
    return mean - half, mean + half, p


def holm(p_values) -> np.ndarray:
    """Holm's step-down adjusted p-values (same order as given; NaN stays NaN and is not counted in the family):
    the k-th smallest of m is multiplied by m - k + 1, then made non-decreasing and capped at 1."""
    p = np.asarray(p_values, dtype=np.float64)
    out = np.full(len(p), math.nan)
    ok = np.flatnonzero(np.isfinite(p))
    m = len(ok)
    if m == 0:
        return out
    order = ok[np.argsort(p[ok], kind="stable")]
    adj = np.minimum(1.0, np.maximum.accumulate(p[order] * (m - np.arange(m))))
    out[order] = adj
    return out

#: The metrics of the effects table (a subset of the ablation's, the ones the paper's discussion is about).
EFFECT_METRICS: tuple[str, ...] = ("MOTA", "IDF1", "HOTA", "Rcll", "Prcn", "IDSW", "FP", "FN")


def holm_by(table: pd.DataFrame, family: Sequence[str], flag: str = "finding") -> pd.DataFrame:
    """``table`` with ``p_holm`` (:func:`holm` over the ``p_value`` of each family: the rows sharing the values of
    the ``family`` columns) and ``flag`` (p_holm < :data:`ALPHA`) added, in place; returned for chaining."""
    table["p_holm"] = np.nan
    by = family[0] if len(family) == 1 else list(family)  # a scalar key for one column (pandas' own advice)
    for _, idx in table.groupby(by, sort=False).groups.items():
        table.loc[idx, "p_holm"] = holm(table.loc[idx, "p_value"].to_numpy(float))
    table[flag] = table["p_holm"] < ALPHA
    return table


def module_pairs(configs: Sequence[str]) -> list[tuple[str, str, str]]:
    """``(module, without, with)`` for every configuration and every module it switches on whose removal gives
    another of ``configs``; in the order of ``configs``. The paper's five rows give M1 (BM -> BM+M1), M2 (BM+M1 ->
    BM+M1+M2), M3 (BM+M1 -> BM+M1+M3) and M4 (BM+M1+M3 -> BM+M1+M3+M4)."""
    names = set(configs)
    out = []
    for c in configs:
        mods = Modules.parse(c)
        for i in (1, 2, 3, 4):
            key = f"m{i}"
            if getattr(mods, key):
                without = Modules(**{**mods.__dict__, key: False}).name
                if without in names:
                    out.append((f"M{i}", without, c))
    return out


def module_effects(runs: pd.DataFrame, configs: Sequence[str], metrics: Sequence[str] = EFFECT_METRICS,
                   factor: float = SPREAD_FACTOR) -> pd.DataFrame:
    """One row per (module pair, metric): ``module``, ``without``, ``with``, ``metric``, ``n`` (seeds with both),
    ``effect`` (mean paired difference; rates in percentage points), ``paired_std``, ``unpaired_spread`` (max of
    the two configurations' std), ``beyond_paired``, ``beyond_unpaired``, ``better`` (the effect's direction is an
    improvement: up for rates, down for FP/FN/IDSW) and ``seeds_to_resolve``. ``runs``: one row per (config, seed)
    as ``runs.csv`` (rates as fractions)."""
    rows = []
    for module, without, with_ in module_pairs(configs):
        a = runs[runs["config"] == without].set_index("seed")
        b = runs[runs["config"] == with_].set_index("seed")
        seeds = sorted(set(a.index) & set(b.index))
        for m in metrics:
            if m not in runs:
                continue
            scale = 100.0 if m in RATE_METRICS else 1.0
            va = a.loc[seeds, m].astype(float).to_numpy() * scale
            vb = b.loc[seeds, m].astype(float).to_numpy() * scale
            d = vb - va
            n = len(d)
            effect = float(np.mean(d)) if n else math.nan
            sd = float(np.std(d, ddof=1)) if n > 1 else math.nan
            spread = max(float(np.std(va, ddof=1)), float(np.std(vb, ddof=1))) if n > 1 else math.nan
            beyond_p = bool(n > 1 and math.isfinite(sd) and abs(effect) > factor * sd)
            beyond_u = bool(n > 1 and math.isfinite(spread) and abs(effect) > factor * spread)
            if n > 1 and effect != 0 and math.isfinite(sd):
                need = max(2, math.ceil((factor * sd / abs(effect)) ** 2)) if sd > 0 else 2
            else:
                need = math.nan
            better = (effect < 0) if m in LOWER_IS_BETTER else (effect > 0)
            lo, hi, pv = paired_t(d)
            rows.append({"module": module, "without": without, "with": with_, "metric": m, "n": n,
                         "effect": effect, "paired_std": sd, "unpaired_spread": spread, "beyond_paired": beyond_p,
                         "beyond_unpaired": beyond_u, "better": bool(better) if effect == effect and effect != 0
                         else False, "seeds_to_resolve": need, "ci_low": lo, "ci_high": hi, "p_value": pv})
    cols = ["module", "without", "with", "metric", "n", "effect", "paired_std", "unpaired_spread", "beyond_paired",
            "beyond_unpaired", "better", "seeds_to_resolve", "ci_low", "ci_high", "p_value", "p_holm", "finding"]
    return holm_by(pd.DataFrame(rows, columns=cols[:-2]), ["metric"])[cols]


def _cell(r) -> str:
    """``effect [ci_low, ci_high] p_holm``, bold when a finding (p_holm < ALPHA)."""
    if not math.isfinite(r["effect"]):
        return "—"
    rate = r["metric"] in RATE_METRICS

    def num(v, signed=True):
        return (f"{v:+.1f}" if signed else f"{v:.1f}") if rate else (f"{v:+,.0f}" if signed else f"{v:,.0f}")

    text = num(r["effect"])
    if math.isfinite(r["ci_low"]):
        text += f" [{num(r['ci_low'])}, {num(r['ci_high'])}] p {r['p_holm']:.2g}"
    return f"**{text}**" if r["finding"] else text


def format_effects_md(effects: pd.DataFrame, factor: float = SPREAD_FACTOR) -> str | None:
    """The ``table.md`` section: one row per module, one column per metric, ``effect ± paired std``; **bold** beyond
    ``factor`` paired std, † also beyond ``factor`` x either configuration's std. None without pairs."""
    if effects is None or len(effects) == 0:
        return None
    metrics = list(dict.fromkeys(effects["metric"]))
    head = "| Module (without → with) | " + " | ".join(
        f"{m} {'↓' if m in LOWER_IS_BETTER else '↑'}" for m in metrics) + " | seeds to resolve MOTA / IDF1 |"
    lines = [head, "|---|" + "|".join("---:" for _ in metrics) + "|---:|"]
    for (module, without, with_), g in effects.groupby(["module", "without", "with"], sort=False):
        by = g.set_index("metric", drop=False)
        cells = [_cell(by.loc[m]) for m in metrics]
        need = [by.loc[m, "seeds_to_resolve"] if m in by.index else math.nan for m in ("MOTA", "IDF1")]
        need_txt = " / ".join("—" if not math.isfinite(v) else f"{int(v)}" for v in need)
        lines.append(f"| {module} ({without} → {with_}) | " + " | ".join(cells) + f" | {need_txt} |")
    return "\n".join([
        "### What each module buys (paired by seed)",
        "",
        "Per-seed difference of the configuration with the module minus the one without it (same seed; rates in"
        " percentage points): the mean, its 95% interval (Student's t over the seeds) and the paired t-test's"
        " p-value after Holm's correction across the modules (per metric). **Bold**: a finding, p_holm < "
        f"{ALPHA:g}; the rest is not resolved at this budget. M3 and M4 share their reference's trained model, so"
        " their pairs differ only in post-processing or tracking; M1 and M2 are separate trainings. Seeds to"
        f" resolve: seeds for the mean's standard error to fall to 1/{factor:g} of the effect at the measured"
        " spread.",
        "",
        *lines,
    ])

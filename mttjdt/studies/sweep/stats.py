"""Does a factor change the metric, and does it change only itself? The statistics a sceptical reader of a sweep asks
for, computed from the long table of :func:`~mttjdt.studies.sweep.report.collect_sweeps` (``sweeps.csv``: one row
per factor x level x seed x tracker, the level's measured characteristics in ``chr_*`` columns).

* :func:`confounds`: per factor and level, each measured characteristic (mean box area, objects per frame, mean
  brightness, camera speed, object speed in the image, occluded share) against the factor's base level
  (:data:`BASE_LEVEL`); a characteristic the factor does not sweep (:data:`SWEPT`) should stay within
  :data:`CONFOUND_TOLERANCE` of the base (``within`` column). One that does not is a confound: that level changes
  more than its factor. Whether the move is systematic or the scenes' own spread: the paired t-test of level minus
  base over the scene seeds (``p_value``), Holm-corrected across the factor's cells (``p_holm``); ``systematic`` =
  outside the tolerance and ``p_holm`` < 0.05.
* :func:`level_tests`: per factor, metric and tracker, the F-test of "the level changes the metric" in a two-way
  additive model with the scene seed as a block (every level is run on the same seeds): ``F = MS_level /
  MS_residual`` with ``L - 1`` and ``(L - 1)(S - 1)`` degrees of freedom; Holm's correction across the factors (per
  metric and tracker). A factor ranks only when ``p_holm < 0.05``; the others are tied (not resolved).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from mttjdt.studies.ablate.effects import ALPHA, holm, paired_t

__all__ = ["BASE_LEVEL", "SWEPT", "CHARACTERISTICS", "CONFOUND_TOLERANCE", "confounds", "level_tests",
           "ranked_factors"]

#: Each factor's base level: the benchmark's own setting (size 8 px/m is the centre of its 5-11 range; density 50
#: is the nearest level to its mean objects per frame; day light; the slow pan, its most common camera regime; the
#: default occluders; every frame).
BASE_LEVEL: dict[str, str] = {"size": "8", "density": "50", "light": "day", "camera": "slow_pan", "occlusion": "1",
                              "stride": "1"}
#: The measured characteristics a confound table checks: column -> what it is.
CHARACTERISTICS: dict[str, str] = {"chr_size": "mean box area (px²)", "chr_density": "objects per frame",
                                   "chr_brightness": "mean brightness (0-255)",
                                   "chr_camera_shift_px": "camera speed (px/frame)",
                                   "chr_center_move": "object speed in the image (px/frame)",
                                   "chr_occluded_share": "occluded share of the objects"}
#: What each factor sweeps on purpose (not a confound when it moves): size the boxes; density the objects per
#: frame; light the brightness; camera and stride the motion per frame (camera and objects); occlusion the
#: occluded share.
SWEPT: dict[str, frozenset[str]] = {
    "size": frozenset({"chr_size"}), "density": frozenset({"chr_density"}), "light": frozenset({"chr_brightness"}),
    "camera": frozenset({"chr_camera_shift_px", "chr_center_move"}),
    "occlusion": frozenset({"chr_occluded_share"}),
    "stride": frozenset({"chr_camera_shift_px", "chr_center_move"}),
}
#: A characteristic the factor does not sweep may move this much (relative) from the base level.
CONFOUND_TOLERANCE = 0.10


def confounds(sweeps: pd.DataFrame, tolerance: float = CONFOUND_TOLERANCE) -> pd.DataFrame:
    """One row per (factor, level, characteristic): ``value`` (mean over seeds), ``base`` (the base level's),
    ``relative`` (value / base - 1), ``swept`` (the factor moves it on purpose) and ``within`` (swept, or
    |relative| <= ``tolerance``). The characteristics do not depend on the tracker: the first tracker's rows are
    used. A factor without its base level among its levels uses its first level."""
    rows = []
    first = sweeps["tracker"].iloc[0] if len(sweeps) else None
    s = sweeps[sweeps["tracker"] == first]
    for fac, g in s.groupby("factor", sort=False):
        levels = list(dict.fromkeys(g["level"].astype(str)))
        base = BASE_LEVEL.get(fac, levels[0])
        base = base if base in levels else levels[0]
        g = g.assign(level=g["level"].astype(str))
        chars = [c for c in CHARACTERISTICS if c in g]
        means = g.groupby("level", sort=False)[chars].mean()
        per_seed = g.groupby(["level", "seed"], sort=False)[chars].mean()
        first = len(rows)
        for lv in levels:
            for c in means.columns:
                v, b = float(means.loc[lv, c]), float(means.loc[base, c])
                rel = v / b - 1 if b != 0 else (0.0 if v == 0 else math.inf)
                swept = c in SWEPT.get(fac, frozenset())
                p = math.nan
                if lv != base and not swept:
                    a, bb = per_seed.loc[lv, c], per_seed.loc[base, c]
                    common = a.index.intersection(bb.index)
                    p = paired_t((a.loc[common] - bb.loc[common]).to_numpy(float))[2]
                rows.append({"factor": fac, "level": lv, "base_level": base, "characteristic": c,
                             "what": CHARACTERISTICS[c], "value": v, "base": b, "relative": rel, "swept": swept,
                             "within": bool(swept or abs(rel) <= tolerance), "p_value": p})
        if len(rows) > first:  # Holm across the factor's tested cells
            adj = holm([r["p_value"] for r in rows[first:]])
            for r, q in zip(rows[first:], adj):
                r["p_holm"] = float(q)
                r["systematic"] = bool(not r["within"] and q < ALPHA)
    return pd.DataFrame(rows, columns=["factor", "level", "base_level", "characteristic", "what", "value", "base",
                                       "relative", "swept", "within", "p_value", "p_holm", "systematic"])


def _f_test(y: np.ndarray) -> tuple[float, float, int, int]:
    """``(F, p, df_level, df_resid)`` of the level effect in ``y`` (levels x seeds), seeds as blocks."""
    from scipy import stats

    n_l, n_s = y.shape
    grand = y.mean()
    lev = y.mean(axis=1, keepdims=True)
    blk = y.mean(axis=0, keepdims=True)
    ss_level = n_s * float(((lev - grand) ** 2).sum())
    ss_res = float(((y - lev - blk + grand) ** 2).sum())
    df_l, df_r = n_l - 1, (n_l - 1) * (n_s - 1)
    if df_l < 1 or df_r < 1:
        return math.nan, math.nan, df_l, df_r
    if ss_res == 0:
        return (math.inf, 0.0, df_l, df_r) if ss_level > 0 else (math.nan, 1.0, df_l, df_r)
    f = (ss_level / df_l) / (ss_res / df_r)
    return f, float(stats.f.sf(f, df_l, df_r)), df_l, df_r


def level_tests(sweeps: pd.DataFrame, metrics=("MOTA", "IDF1", "DetA", "AssA")) -> pd.DataFrame:
    """One row per (tracker, metric, factor): ``levels``, ``seeds`` (those every level has), ``range`` (best
    minus worst level mean; rates in percentage points), ``best``, ``worst``, ``F``, ``df_level``, ``df_resid``,
    ``p_value``, ``p_holm`` (Holm across the factors of that tracker and metric) and ``significant``."""
    from mttjdt.studies.ablate.effects import holm_by

    rows = []
    for (tracker, fac), g in sweeps.groupby(["tracker", "factor"], sort=False):
        g = g.assign(level=g["level"].astype(str))
        levels = list(dict.fromkeys(g["level"]))
        seeds = sorted(set.intersection(*[set(g[g["level"] == lv]["seed"]) for lv in levels]))
        for m in metrics:
            if m not in g:
                continue
            piv = g[g["seed"].isin(seeds)].pivot_table(index="level", columns="seed", values=m, aggfunc="mean")
            piv = piv.loc[levels]
            y = piv.to_numpy(float) * 100.0  # (levels, seeds), percentage points
            f, p, dfl, dfr = _f_test(y)
            means = y.mean(axis=1)
            rows.append({"tracker": tracker, "metric": m, "factor": fac, "levels": len(levels), "seeds": len(seeds),
                         "range": float(means.max() - means.min()), "best": levels[int(np.argmax(means))],
                         "worst": levels[int(np.argmin(means))], "F": f, "df_level": dfl, "df_resid": dfr,
                         "p_value": p})
    out = pd.DataFrame(rows)
    if len(out) == 0:
        return out
    return holm_by(out, ["tracker", "metric"], "significant")


def ranked_factors(tests: pd.DataFrame, tracker: str, metric: str) -> tuple[list[str], list[str]]:
    """``(ranked, tied)``: the factors whose level test is significant, by range (largest first), and the rest
    (not resolved: no order among them)."""
    t = tests[(tests["tracker"] == tracker) & (tests["metric"] == metric)]
    sig = t[t["significant"]].sort_values("range", ascending=False)["factor"].tolist()
    rest = t[~t["significant"]]["factor"].tolist()
    return sig, rest

"""The sweeps' statistics: the level test is the two-way (level + seed block) F-test computed by hand, Holm runs
across the factors, a confound is a characteristic the factor does not sweep that moves by more than 10%."""

from __future__ import annotations

import math

import pandas as pd
import pytest
from scipy import stats

from mttjdt.studies.sweep.stats import confounds, level_tests, ranked_factors


def _rows(factor, table, tracker="mttjdt", chars=None):
    """table: level -> per-seed MOTA (fractions); chars: level -> dict of chr_* values."""
    out = []
    for lv, vals in table.items():
        for s, v in enumerate(vals):
            r = {"factor": factor, "level": lv, "seed": s, "tracker": tracker, "MOTA": v, "IDF1": v, "DetA": v,
                 "AssA": v}
            r.update((chars or {}).get(lv, {}))
            out.append(r)
    return out


def test_the_level_test_is_the_blocked_f_test_by_hand():
    # 3 levels x 2 seeds, in points: level means 20, 30, 40; seed 1 is 2 points above seed 0 except one noise
    y = {"a": [0.19, 0.21], "b": [0.29, 0.31], "c": [0.40, 0.40]}
    t = level_tests(pd.DataFrame(_rows("size", y)), metrics=("MOTA",)).iloc[0]
    v = [[19, 21], [29, 31], [40, 40]]
    grand = sum(sum(r) for r in v) / 6
    lev = [sum(r) / 2 for r in v]
    blk = [(19 + 29 + 40) / 3, (21 + 31 + 40) / 3]
    ss_l = 2 * sum((m - grand) ** 2 for m in lev)
    ss_r = sum((v[i][j] - lev[i] - blk[j] + grand) ** 2 for i in range(3) for j in range(2))
    f = (ss_l / 2) / (ss_r / 2)
    assert (t["F"], t["df_level"], t["df_resid"]) == (pytest.approx(f), 2, 2)
    assert t["p_value"] == pytest.approx(stats.f.sf(f, 2, 2))
    assert (t["range"], t["best"], t["worst"]) == (pytest.approx(20.0), "c", "a")


def test_holm_across_factors_and_the_ranking_orders_only_significant_ones():
    strong = {"a": [0.10, 0.11, 0.10], "b": [0.50, 0.51, 0.50], "c": [0.90, 0.91, 0.90]}  # huge, clean
    weak = {"a": [0.30, 0.50, 0.40], "b": [0.45, 0.35, 0.40]}  # nothing but noise
    runs = pd.DataFrame(_rows("size", strong) + _rows("light", weak))
    t = level_tests(runs, metrics=("MOTA",)).set_index("factor")
    p = t["p_value"]
    assert t.loc["size", "p_holm"] == pytest.approx(min(1, 2 * min(p)))
    assert t.loc["light", "p_holm"] == pytest.approx(min(1, max(2 * min(p), max(p))))
    ranked, tied = ranked_factors(t.reset_index(), "mttjdt", "MOTA")
    assert ranked == ["size"] and tied == ["light"]


def test_a_characteristic_the_factor_does_not_sweep_is_a_confound_beyond_10_percent():
    chars = {"1": {"chr_size": 1000.0, "chr_density": 50.0, "chr_brightness": 100.0},
             "2": {"chr_size": 500.0, "chr_density": 54.0, "chr_brightness": 100.0}}
    c = confounds(pd.DataFrame(_rows("stride", {"1": [0.5, 0.5], "2": [0.4, 0.4]}, chars=chars)))
    c = c.set_index(["level", "characteristic"])
    assert c.loc[("2", "chr_size"), "relative"] == pytest.approx(-0.5) and not c.loc[("2", "chr_size"), "within"]
    assert c.loc[("2", "chr_density"), "within"]  # +8%
    assert c.loc[("1", "chr_size"), "base_level"] == "1"
    # the swept characteristic may move: box size under the size factor
    s = confounds(pd.DataFrame(_rows("size", {"8": [0.5], "4": [0.4]}, chars={
        "8": {"chr_size": 600.0}, "4": {"chr_size": 200.0}}))).set_index(["level", "characteristic"])
    assert s.loc[("4", "chr_size"), "swept"] and s.loc[("4", "chr_size"), "within"]


def test_one_seed_gives_no_test():
    t = level_tests(pd.DataFrame(_rows("size", {"a": [0.1], "b": [0.2]})), metrics=("MOTA",)).iloc[0]
    assert math.isnan(t["p_value"]) and not t["significant"]

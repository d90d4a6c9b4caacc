"""What each module buys: the module pairs of the paper's configurations and the paired / unpaired marks, with
hand-computed differences."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from mttjdt.studies.ablate import PAPER_CONFIGS
from mttjdt.studies.ablate.effects import format_effects_md, module_effects, module_pairs


def test_the_paper_configurations_pair_each_module_with_the_row_without_it():
    assert module_pairs(PAPER_CONFIGS) == [("M1", "BM", "BM+M1"), ("M2", "BM+M1", "BM+M1+M2"),
                                           ("M3", "BM+M1", "BM+M1+M3"), ("M4", "BM+M1+M3", "BM+M1+M3+M4")]
    assert module_pairs(["BM+M1", "BM+M3"]) == []  # they differ in two modules
    assert module_pairs(["BM"]) == []


def _runs(values):
    return pd.DataFrame([{"config": c, "seed": s, "MOTA": v, "IDSW": 100 * v}
                         for c, vals in values.items() for s, v in enumerate(vals)])


def test_a_shared_seed_offset_cancels_in_the_paired_difference():
    # seeds differ by a lot (0.10 / 0.20 / 0.30), the module adds 0.02 +- 0.001 on every seed
    runs = _runs({"BM+M1+M3": [0.10, 0.20, 0.30], "BM+M1+M3+M4": [0.121, 0.219, 0.320]})
    e = module_effects(runs, ["BM+M1+M3", "BM+M1+M3+M4"], metrics=("MOTA", "IDSW"))
    mota = e[e.metric == "MOTA"].iloc[0]
    assert (mota["module"], mota["n"]) == ("M4", 3)
    d = [2.1, 1.9, 2.0]  # percentage points
    assert mota["effect"] == pytest.approx(2.0)
    sd = math.sqrt(sum((x - 2.0) ** 2 for x in d) / 2)
    assert mota["paired_std"] == pytest.approx(sd)
    assert mota["unpaired_spread"] == pytest.approx(10.0, abs=0.1)  # the seed-to-seed std of either config
    assert mota["beyond_paired"] and not mota["beyond_unpaired"]
    assert mota["better"]
    assert mota["seeds_to_resolve"] == 2
    idsw = e[e.metric == "IDSW"].iloc[0]
    assert idsw["effect"] == pytest.approx(2.0) and not idsw["better"]  # more ID switches is worse


def test_an_effect_inside_its_spread_is_not_marked_and_says_how_many_seeds_would_resolve_it():
    runs = _runs({"BM": [0.30, 0.32], "BM+M1": [0.31, 0.32]})  # differences 1.0 and 0.0 points
    mota = module_effects(runs, ["BM", "BM+M1"], metrics=("MOTA",)).iloc[0]
    assert mota["effect"] == pytest.approx(0.5)
    assert mota["paired_std"] == pytest.approx(math.sqrt(0.5))
    assert not mota["beyond_paired"] and not mota["beyond_unpaired"]
    assert mota["seeds_to_resolve"] == math.ceil((2 * math.sqrt(0.5) / 0.5) ** 2)  # 8


def test_one_seed_marks_nothing_and_the_markdown_shows_the_marks():
    one = module_effects(_runs({"BM": [0.3], "BM+M1": [0.5]}), ["BM", "BM+M1"], metrics=("MOTA",)).iloc[0]
    assert one["effect"] == pytest.approx(20.0) and math.isnan(one["paired_std"]) and not one["beyond_paired"]
    runs = _runs({"BM+M1+M3": [0.10, 0.20, 0.30], "BM+M1+M3+M4": [0.121, 0.219, 0.320]})
    md = format_effects_md(module_effects(runs, ["BM+M1+M3", "BM+M1+M3+M4"], metrics=("MOTA",)))
    # d = 2.1, 1.9, 2.0: se = 0.1 / sqrt 3; with 2 degrees of freedom the t quantile and the p-value have closed
    # forms: t_0.975 = 0.95 sqrt(2 / (1 - 0.95^2)), two-sided p = 1 - t / sqrt(2 + t^2)
    se = 0.1 / math.sqrt(3)
    half = 0.95 * math.sqrt(2 / (1 - 0.95 ** 2)) * se
    t = 2.0 / se
    p = 1 - t / math.sqrt(2 + t * t)
    assert f"| M4 (BM+M1+M3 → BM+M1+M3+M4) | **+2.0 [{2 - half:+.1f}, {2 + half:+.1f}] p {p:.2g}** | 2 / — |" in md
    assert format_effects_md(module_effects(runs, ["BM+M1+M3"])) is None


def test_the_interval_the_p_value_and_holms_correction_by_hand():
    from mttjdt.studies.ablate.effects import holm, paired_t

    lo, hi, p = paired_t([1.0, 3.0, 2.0])  # mean 2, sd 1, 2 degrees of freedom
    se = 1 / math.sqrt(3)
    q = 0.95 * math.sqrt(2 / (1 - 0.95 ** 2))
    assert (lo, hi) == (pytest.approx(2 - q * se), pytest.approx(2 + q * se))
    t = 2 / se
    assert p == pytest.approx(1 - t / math.sqrt(2 + t * t))
    assert all(math.isnan(v) for v in paired_t([1.0]))
    assert paired_t([0.5, 0.5]) == (0.5, 0.5, 0.0) and paired_t([0.0, 0.0])[2] == 1.0
    # Holm: sorted 0.01, 0.03, 0.04, 0.5 -> x4, x3, x2, x1 = 0.04, 0.09, 0.08 -> 0.09 (monotone), 0.5
    assert holm([0.01, 0.04, 0.03, 0.5]).tolist() == pytest.approx([0.04, 0.09, 0.09, 0.5])
    out = holm([0.2, float("nan"), 0.9])  # NaN is not a test of the family
    assert math.isnan(out[1]) and out[[0, 2]].tolist() == pytest.approx([0.4, 0.9])
    assert holm([0.6, 0.7]).tolist() == [1.0, 1.0]  # 1.2 capped at 1; 0.7 raised to keep the order


def test_holm_runs_across_the_modules_of_one_metric():
    runs = _runs({"BM": [0.30, 0.40, 0.50], "BM+M1": [0.31, 0.42, 0.50], "BM+M1+M3": [0.40, 0.50, 0.61]})
    e = module_effects(runs, ["BM", "BM+M1", "BM+M1+M3"], metrics=("MOTA",)).set_index("module")
    assert {"ci_low", "ci_high", "p_value", "p_holm", "finding"} <= set(e.columns)
    p1, p3 = e.loc["M1", "p_value"], e.loc["M3", "p_value"]
    lo, hi = sorted([p1, p3])
    adj = [min(1, 2 * lo), min(1, max(2 * lo, hi))]
    assert sorted(e["p_holm"]) == pytest.approx(adj)
    assert bool(e.loc["M3", "finding"]) == (e.loc["M3", "p_holm"] < 0.05)

"""What each part of ChainingX buys: each variant differs from the preset in exactly the part it switches off, and
the effects are ChainingX minus the variant, paired by run, with hand-computed intervals and Holm's correction."""

from __future__ import annotations

import dataclasses
import math

import pandas as pd
import pytest

from mttjdt.errors import InputError
from mttjdt.studies.tracker_parts import PART_VARIANTS, part_effects, variant_config
from mttjdt.tracking.config import preset


def _diff(a, b):
    return {f.name for f in dataclasses.fields(a) if getattr(a, f.name) != getattr(b, f.name)}


def test_each_variant_switches_off_one_part_of_the_preset():
    full = preset("mttjdt")
    assert variant_config("ChainingX") == full
    low = variant_config("no low-score association")
    assert _diff(low, full) == {"low_score_thresh"} and low.low_score_thresh == full.high_score_thresh
    assert _diff(variant_config("no lost-track buffer"), full) == {"track_buffer"}
    assert variant_config("no lost-track buffer").track_buffer == 0
    assert _diff(variant_config("no chain cue"), full) == {"chain_mode"}
    assert variant_config("no chain cue").chain_mode == "none"
    m4 = variant_config("chaining only (M4 off)")
    assert (m4.chain_mode, m4.track_buffer, m4.low_score_thresh) == ("chain_only", 0, full.high_score_thresh)
    assert set(PART_VARIANTS) == {"ChainingX", "no low-score association", "no lost-track buffer", "no chain cue",
                                  "chaining only (M4 off)"}
    with pytest.raises(InputError, match="unknown tracker variant"):
        variant_config("no kalman")


def _runs():
    rows = []
    # 3 runs; ChainingX IDF1 0.80 / 0.70 / 0.60, IDSW 10 / 20 / 30; each variant a known amount worse
    worse = {"no low-score association": (0.01, 0.02, 0.03), "no lost-track buffer": (0.10, 0.10, 0.10),
             "no chain cue": (0.0, 0.0, 0.0), "chaining only (M4 off)": (0.2, 0.1, 0.3)}
    for k, (idf1, idsw) in enumerate(((0.80, 10), (0.70, 20), (0.60, 30))):
        rows.append({"benchmark": "b", "variant": "ChainingX", "sequence": f"s{k}", "seed": 0, "IDF1": idf1,
                     "MOTA": 0.5, "HOTA": 0.5, "IDSW": idsw})
        for v, w in worse.items():
            rows.append({"benchmark": "b", "variant": v, "sequence": f"s{k}", "seed": 0, "IDF1": idf1 - w[k],
                         "MOTA": 0.5, "HOTA": 0.5, "IDSW": idsw + 100 * w[k]})
    return pd.DataFrame(rows)


def test_the_effects_are_paired_differences_with_their_interval_and_holm():
    e = part_effects(_runs())
    idf1 = e[e["metric"] == "IDF1"].set_index("effect_of")
    low = idf1.loc["low-score association"]
    assert (low["n"], low["effect"]) == (3, pytest.approx(2.0))  # 1, 2, 3 points: mean 2, sd 1
    q = 0.95 * math.sqrt(2 / (1 - 0.95 ** 2))  # t_0.975 with 2 degrees of freedom
    assert (low["ci_low"], low["ci_high"]) == (pytest.approx(2 - q / math.sqrt(3)), pytest.approx(2 + q / math.sqrt(3)))
    t = 2 / (1 / math.sqrt(3))
    assert low["p_value"] == pytest.approx(1 - t / math.sqrt(2 + t * t))
    buf = idf1.loc["lost-track buffer"]
    assert buf["effect"] == pytest.approx(10.0) and buf["p_value"] == 0.0 and bool(buf["finding"])
    cue = idf1.loc["chain cue"]
    assert cue["effect"] == 0 and cue["p_value"] == 1.0 and not cue["finding"] and cue["ahead"] == 0
    # Holm over the four p-values of the metric: the smallest x4, the next x3, ...
    ps = idf1["p_value"].to_numpy()
    order = sorted(range(4), key=lambda i: ps[i])
    adj, run = [0.0] * 4, 0.0
    for k, i in enumerate(order):
        run = max(run, min(1.0, ps[i] * (4 - k)))
        adj[i] = run
    assert idf1["p_holm"].tolist() == pytest.approx(adj)
    # ID switches: fewer is better, the effect is ChainingX minus the variant
    sw = e[(e["metric"] == "IDSW") & (e["effect_of"] == "lost-track buffer")].iloc[0]
    assert sw["effect"] == pytest.approx(-10.0) and sw["ahead"] == 3 and sw["behind"] == 0


def test_no_runs_no_effects():
    assert len(part_effects(pd.DataFrame(columns=["benchmark", "variant", "sequence", "seed", "IDF1", "MOTA",
                                                   "HOTA", "IDSW"]))) == 0

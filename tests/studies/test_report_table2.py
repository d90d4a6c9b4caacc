"""The ablation_table report block and scripts/ablation_merge.py: Table 2 from seeds run apart, checked on hand-made
runs whose means, spreads and part-to-part test are computed here by hand."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from mttjdt.studies.report_table2 import ablation_table_block

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ("BM", "BM+M1", "BM+M1+M2", "BM+M1+M3", "BM+M1+M3+M4")


def _runs(seeds, mota_of):
    """One row per (config, seed); MOTA = mota_of(config, seed) (a fraction), the other metrics fixed."""
    rows = []
    for c in CONFIGS:
        for s in seeds:
            rows.append({"config": c, "repeat": s - seeds[0], "seed": s, "MOTA": mota_of(c, s), "MOTP": 0.78,
                         "IDF1": 0.5, "Prcn": 0.6, "Rcll": 0.5, "IDP": 0.5, "IDR": 0.5, "FN": 100.0, "FP": 50.0,
                         "IDSW": 10.0 + s, "HOTA": 0.4})
    return pd.DataFrame(rows)


def _part(folder: Path, runs: pd.DataFrame) -> Path:
    folder.mkdir(parents=True)
    runs.to_csv(folder / "runs.csv", index=False)
    return folder


def _merge(out: Path, *parts: str):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "ablation_merge.py"), str(out), *parts],
                          capture_output=True, text=True, cwd=ROOT)


def test_merged_seeds_give_one_table_and_a_part_check(tmp_path):
    # M1 adds 0.10 MOTA on seeds 0-2 and 0.04 on seeds 3-4 (paired differences 10, 10, 10 | 4, 4 points)
    def mota(c, s):
        base = 0.20 + 0.01 * s
        return base + ((0.10 if s < 3 else 0.04) if "M1" in c else 0.0)

    a = _part(tmp_path / "a", _runs([0, 1, 2], mota))
    b = _part(tmp_path / "b", _runs([3, 4], mota))
    done = _merge(tmp_path / "out", f"amx={a}", f"avx2={b}")
    assert done.returncode == 0, done.stderr
    runs = pd.read_csv(tmp_path / "out" / "runs.csv")
    assert len(runs) == 25 and list(runs[runs["config"] == "BM"]["part"]) == ["amx"] * 3 + ["avx2"] * 2
    eff = pd.read_csv(tmp_path / "out" / "effects.csv").set_index(["module", "metric"])
    # the M1 effect over all five seeds: mean of 10, 10, 10, 4, 4 = 7.6 points
    assert eff.loc[("M1", "MOTA"), "effect"] == pytest.approx(7.6) and eff.loc[("M1", "MOTA"), "n"] == 5
    bp = pd.read_csv(tmp_path / "out" / "effects_by_part.csv").set_index(["module", "metric", "part"])
    assert bp.loc[("M1", "MOTA", "amx"), "effect"] == pytest.approx(10.0)
    assert bp.loc[("M1", "MOTA", "avx2"), "effect"] == pytest.approx(4.0)
    # zero spread within each part: Welch's t is infinite, p = 0; M2 (no effect in either part) has nan spread 0/0
    assert bp.loc[("M1", "MOTA", "amx"), "part_p"] == pytest.approx(0.0, abs=1e-12)

    md = ablation_table_block({"t": tmp_path / "out"})
    # BM's MOTA over seeds 0..4: 20, 21, 22, 23, 24 -> 22.0 ± 1.6 (sample std sqrt(2.5))
    assert f"| BM | 22.0 ± {math.sqrt(2.5):.1f} |" in md
    # BM+M1: 30, 31, 32, 27, 28 -> mean 29.6, squared deviations sum to 17.2, sample std sqrt(17.2 / 4) = 2.1
    assert f"| BM+M1 | 29.6 ± {math.sqrt(17.2 / 4):.1f} |" in md
    assert "M2 MOTA +0.0 vs +0.0 (no spread to test)" in md  # 0 / 0: no test, said so
    assert "`amx`: seeds 0, 1, 2; `avx2`: seeds 3, 4" in md
    # FN 100 at recall 0.5 in every row: 200 ground-truth boxes each
    assert "Every run was scored against the same 200 ground-truth boxes" in md
    assert "M1 MOTA +10.0 vs +4.0" in md and "**Parts that disagree** (Welch p < 0.05, uncorrected): M1 MOTA" in md
    # the zero-spread disagreement (p 0) survives Holm's correction; the untestable 0 / 0 cells are not counted
    assert "After Holm's correction across the 1 test: M1 MOTA (p_holm " in md


def test_a_seed_in_two_parts_is_refused(tmp_path):
    a = _part(tmp_path / "a", _runs([0, 1], lambda c, s: 0.2))
    b = _part(tmp_path / "b", _runs([1, 2], lambda c, s: 0.2))
    done = _merge(tmp_path / "out", f"a={a}", f"b={b}")
    assert done.returncode != 0 and "count twice" in done.stderr
    assert not (tmp_path / "out" / "runs.csv").exists()


def test_welch_p_of_two_parts_matches_the_textbook_formula(tmp_path):
    # M1's paired differences: 8, 10, 12 points (seeds 0-2) and 1, 5 (seeds 3-4)
    d1, d2 = {0: 0.08, 1: 0.10, 2: 0.12}, {3: 0.01, 4: 0.05}

    def mota(c, s):
        return 0.2 + ({**d1, **d2}[s] if "M1" in c else 0.0)

    a = _part(tmp_path / "a", _runs([0, 1, 2], mota))
    b = _part(tmp_path / "b", _runs([3, 4], mota))
    assert _merge(tmp_path / "out", f"a={a}", f"b={b}").returncode == 0
    bp = pd.read_csv(tmp_path / "out" / "effects_by_part.csv").set_index(["module", "metric", "part"])
    from scipy import stats

    m1, v1, n1 = 10.0, 4.0, 3  # mean, sample variance, n
    m2, v2, n2 = 3.0, 8.0, 2
    se2 = v1 / n1 + v2 / n2
    t = (m1 - m2) / math.sqrt(se2)
    df = se2 ** 2 / ((v1 / n1) ** 2 / (n1 - 1) + (v2 / n2) ** 2 / (n2 - 1))
    assert bp.loc[("M1", "MOTA", "a"), "part_p"] == pytest.approx(2 * stats.t.sf(t, df), rel=1e-4)


def test_runs_scored_against_different_ground_truth_are_flagged(tmp_path):
    runs = _runs([0, 1], lambda c, s: 0.2)
    runs.loc[runs["seed"] == 1, "FN"] = 150.0  # at recall 0.5: 300 boxes instead of 200
    _part(tmp_path / "out", runs)
    from mttjdt.studies.ablate.tables import summarize_runs

    summarize_runs(runs, CONFIGS).to_csv(tmp_path / "out" / "table.csv")
    md = ablation_table_block({"t": tmp_path / "out"})
    assert "**The runs were not scored against the same ground truth**: FN / (1 - Rcll) takes the values 200, 300" in md


def test_parts_with_one_seed_are_said_to_be_untested(tmp_path):
    a = _part(tmp_path / "a", _runs([0, 1, 2], lambda c, s: 0.2 + 0.01 * s + (0.1 if "M1" in c else 0)))
    b = _part(tmp_path / "b", _runs([3], lambda c, s: 0.25 + (0.05 if "M1" in c else 0)))
    assert _merge(tmp_path / "out", f"x={a}", f"y={b}").returncode == 0
    md = ablation_table_block({"t": tmp_path / "out"})
    assert "`x`: seeds 0, 1, 2; `y`: seed 3" in md and "M1 MOTA +10.0 vs +5.0 (no spread to test)" in md
    assert "**Not tested yet**" in md and "No effect differs" not in md

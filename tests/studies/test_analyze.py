"""The failure analysis (Table 3 layout, Fig. 7): normalisation, the linear fit and its correlation, the tables and
plots from hand-made characteristics and metrics, and (when the data and eval packages are there) a real run."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from mttjdt.studies.analyze import (
    CHARACTERISTICS,
    TABLE3_COLUMNS,
    AnalyzeConfig,
    Evaluation,
    analyze,
    fit_table,
    linear_fit,
    normalise,
    table3,
)
from mttjdt.studies.paper_tables import PAPER_TABLE3_LABEL
from mttjdt.errors import InputError


def test_normalise_min_max_constant_and_nan():
    df = pd.DataFrame({"a": [2.0, 4.0, 6.0], "b": [5.0, 5.0, 5.0], "c": [1.0, np.nan, 3.0]})
    n = normalise(df)
    assert n["a"].tolist() == [0.0, 0.5, 1.0]
    assert n["b"].tolist() == [0.5, 0.5, 0.5]
    assert n["c"].iloc[0] == 0.0 and np.isnan(n["c"].iloc[1]) and n["c"].iloc[2] == 1.0
    assert df["a"].tolist() == [2.0, 4.0, 6.0]  # input untouched


def test_linear_fit_exact_line_and_hand_computed_correlation():
    f = linear_fit([0, 1, 2, 3], [1, 3, 5, 7])
    assert f.slope == pytest.approx(2.0) and f.intercept == pytest.approx(1.0) and f.r == pytest.approx(1.0)
    x, y = np.array([1.0, 2.0, 3.0, 4.0, 5.0]), np.array([2.0, 1.0, 4.0, 3.0, 5.0])
    f = linear_fit(x, y)
    xm, ym = x - x.mean(), y - y.mean()
    assert f.r == pytest.approx((xm * ym).sum() / math.sqrt((xm**2).sum() * (ym**2).sum()))  # 0.8
    assert f.slope == pytest.approx((xm * ym).sum() / (xm**2).sum())
    assert 0 < f.p_value < 1 and f.n == 5
    assert linear_fit([1, 2, 3], [-1, -2, -3]).r == pytest.approx(-1.0)


def test_linear_fit_degenerate_inputs():
    f = linear_fit([1.0, 1.0, 1.0], [1.0, 2.0, 3.0])  # constant x
    assert math.isnan(f.slope) and math.isnan(f.r)
    f = linear_fit([1.0, 2.0, np.nan, 4.0], [2.0, 4.0, 5.0, np.inf])  # non-finite pairs dropped
    assert f.n == 2 and f.slope == pytest.approx(2.0) and math.isnan(f.r)
    f = linear_fit([1.0, 2.0, 3.0], [4.0, 4.0, 4.0])  # constant y: flat line, r undefined
    assert f.slope == pytest.approx(0.0) and math.isnan(f.r)


def test_fit_table_rows_for_every_pair():
    df = pd.DataFrame({"SCDB": [0, 0.5, 1], "size": [1, 0, 0.5], "MOTA": [10, 20, 30], "IDF1": [30, 20, 10]})
    t = fit_table(df, ["SCDB", "size"], ["MOTA", "IDF1"])
    assert list(zip(t["x"], t["y"])) == [("SCDB", "MOTA"), ("SCDB", "IDF1"), ("size", "MOTA"), ("size", "IDF1")]
    assert t.iloc[0]["r"] == pytest.approx(1.0) and t.iloc[1]["r"] == pytest.approx(-1.0)
    assert t.iloc[0]["slope"] == pytest.approx(20.0)


def _evaluation(names, motas):
    per = {}
    for n, m in zip(names, motas):
        per[n] = dict(MOTA=m, MOTP=0.7, IDF1=m + 0.1, IDP=0.6, IDR=0.4, Rcll=0.5, Prcn=0.8, GT=10, MT=3, ML=2,
                      FP=5, FN=50, IDSW=2, num_objects=100)
    overall = dict(MOTA=float(np.mean(motas)), MOTP=0.7, IDF1=float(np.mean(motas)) + 0.1, IDP=0.6, IDR=0.4,
                   Rcll=0.5, Prcn=0.8, GT=10 * len(names), MT=3 * len(names), ML=2 * len(names), FP=5 * len(names),
                   FN=50 * len(names), IDSW=2 * len(names), num_objects=100 * len(names))
    return Evaluation(overall, per)


def test_table3_layout_percent_and_overall_row():
    ev = _evaluation(["s2", "s1"], [0.3, 0.1])
    t = table3(ev)
    assert list(t.columns) == list(TABLE3_COLUMNS)
    assert list(t.index) == ["s1", "s2", "OVERALL"]
    assert t.loc["s1", "MOTA"] == pytest.approx(10.0) and t.loc["s2", "IDF1"] == pytest.approx(40.0)
    assert t.loc["OVERALL", "GT"] == 20 and t.loc["s1", "# objects"] == 100


def _chars(names, scdb):
    rng = np.random.default_rng(0)
    df = pd.DataFrame({c: rng.uniform(1, 10, len(names)) for c in CHARACTERISTICS}, index=names)
    df["SCDB"] = scdb
    return df


def test_analyze_writes_table3_fig7_and_the_scdb_fit(tmp_path):
    names = [f"seq{i}" for i in range(6)]
    scdb = np.array([1.0, 3.0, 2.0, 6.0, 5.0, 4.0])
    motas = 0.05 + 0.05 * scdb  # MOTA (%) = 5 + 5 * SCDB: a perfect positive correlation
    res = analyze(tmp_path / "unused", tmp_path / "unused", tmp_path / "out",
                  characteristics=_chars(names, scdb), evaluation=_evaluation(names, motas))
    out = tmp_path / "out"
    for name in ("table3.md", "table3.csv", "characteristics.csv", "fits.csv", "fig7a.png", "fig7b.png"):
        assert (out / name).is_file(), name
    assert (out / "fig7b.png").read_bytes()[:4] == b"\x89PNG"
    fits = pd.read_csv(out / "fits.csv")
    assert fits.iloc[0]["x"] == "SCDB" and fits.iloc[0]["y"] == "MOTA"
    assert fits.iloc[0]["r"] == pytest.approx(1.0)
    # slope is per unit of normalised SCDB: MOTA spans 5*1+5 .. 5*6+5 = 10 .. 35 %
    assert fits.iloc[0]["slope"] == pytest.approx(25.0) and fits.iloc[0]["intercept"] == pytest.approx(10.0)
    assert set(fits["x"]) == set(CHARACTERISTICS) and set(fits["y"]) == {"MOTA", "IDF1"}
    ch = pd.read_csv(out / "characteristics.csv", index_col=0)
    assert list(ch.index) == names and ch["index"].tolist() == list(range(1, 7))
    assert ch["SCDB_norm"].min() == 0.0 and ch["SCDB_norm"].max() == 1.0
    assert ch["MOTA"].tolist() == pytest.approx((100 * motas).tolist())
    md = (out / "table3.md").read_text()
    ours, paper = md.split("NOT our numbers")
    assert "| seq0 | 20.0% |" in ours and "| OVERALL |" in ours
    assert PAPER_TABLE3_LABEL in paper and "uav0000188_00000_v" in paper
    assert list(res.table3.index)[-1] == "OVERALL"


def test_analyze_rejects_disjoint_sequences_and_missing_columns(tmp_path):
    with pytest.raises(InputError, match="no sequence"):
        analyze(tmp_path, tmp_path, tmp_path / "o", characteristics=_chars(["a", "b"], [1.0, 2.0]),
                evaluation=_evaluation(["c"], [0.1]))
    with pytest.raises(InputError, match="lack column"):
        analyze(tmp_path, tmp_path, tmp_path / "o", characteristics=pd.DataFrame({"size": [1.0]}, index=["c"]),
                evaluation=_evaluation(["c"], [0.1]))
    with pytest.raises(InputError, match="split folder"):
        analyze(tmp_path / "nope", tmp_path, tmp_path / "o")


def test_config_validation():
    with pytest.raises(ValueError):
        AnalyzeConfig(protocol="kitti")
    with pytest.raises(ValueError):
        AnalyzeConfig(fit_against="colour")

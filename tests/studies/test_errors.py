"""``mttjdt analyze --errors`` end to end on a tiny synthetic split: the per-cause table sums to the evaluator's
totals, the costs are the evaluator's own scores of the fixed results, and the network's candidates are used when a
model is given."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mttjdt.cli import main
from mttjdt.data.synth import generate_split
from mttjdt.data.synth_config import SynthConfig
from mttjdt.data.visdrone import open_split, write_results
from mttjdt.eval import evaluate
from mttjdt.studies.errors import analyze_errors


@pytest.fixture(scope="module")
def split(tmp_path_factory):
    root = tmp_path_factory.mktemp("errors")
    data = root / "val"
    generate_split(data, SynthConfig(num_sequences=1, num_frames=10, width=320, height=192, split_name="val",
                                     pixels_per_metre=(9.0, 11.0)), seed=4, progress=False)
    # results: the ground truth with every 4th row dropped, boxes jittered, one id switch, a few stray boxes
    rng = np.random.default_rng(0)
    pred = root / "pred"
    for seq in open_split(data).sequences:
        rows = seq.annotations().rows
        rows = rows[(rows[:, 7] >= 1) & (rows[:, 7] <= 10)]
        keep = np.arange(len(rows)) % 4 != 0
        r = rows[keep].copy()
        r[:, 2:4] += rng.normal(0, 1.5, (len(r), 2))
        first = int(r[0, 1])
        r[(r[:, 1] == first) & (r[:, 0] > 5), 1] = 10_000  # switch
        xyxy = np.stack([r[:, 2], r[:, 3], r[:, 2] + r[:, 4], r[:, 3] + r[:, 5]], 1)
        stray = np.array([[f, 20_000 + f, 5, 5, 25, 25] for f in range(1, 11)], float)
        frames = np.concatenate([r[:, 0], stray[:, 0]])
        ids = np.concatenate([r[:, 1], stray[:, 1]])
        boxes = np.concatenate([xyxy, stray[:, 2:6]])
        write_results(pred / f"{seq.name}.txt", frames, ids, boxes, np.full(len(frames), 0.9),
                      np.concatenate([r[:, 7], np.full(10, 4)]))
    return data, pred


def test_the_per_cause_table_sums_to_the_evaluators_totals(split, tmp_path):
    data, pred = split
    res = analyze_errors(data, pred, tmp_path / "out", progress=False)
    truth = evaluate(data, pred).overall
    t = pd.read_csv(tmp_path / "out" / "errors_by_cause.csv")
    per = t[t["cause"] != "(all)"].groupby("kind")["count"].sum().to_dict()
    assert per == {"FN": truth["FN"], "FP": truth["FP"], "IDSW": truth["IDSW"]}
    assert truth["IDSW"] >= 1 and truth["FP"] >= 10
    assert res.base["MOTA"] == pytest.approx(truth["MOTA"]) and res.base["IDF1"] == pytest.approx(truth["IDF1"])
    allfp = t[(t.kind == "FP") & (t.cause == "(all)")].iloc[0]
    assert allfp["dMOTA"] == pytest.approx(truth["FP"] / truth["num_objects"], abs=1e-6)  # exactly FP / GT
    errors = pd.read_csv(tmp_path / "out" / "errors.csv")
    assert len(errors) == truth["FN"] + truth["FP"] + truth["IDSW"]
    assert {"sequence", "frame", "kind", "cause"} <= set(errors.columns)
    assert (tmp_path / "out" / "errors_by_cause.png").stat().st_size > 1000
    # the repair table: its rows sum exactly to 1 - MOTA, per class too; every error repaired gives MOTA 1
    rep = pd.read_csv(tmp_path / "out" / "repairs.csv")
    per_class = evaluate(data, pred).per_class
    for scope, g in rep.groupby("scope"):
        b = truth if scope == "all" else per_class[scope]
        rows = g[g["repair"] != "all"]
        assert rows["dMOTA"].sum() == pytest.approx(1 - b["MOTA"], abs=1e-5), scope
        allr = g[g["repair"] == "all"].iloc[0]
        assert (allr["MOTA"], allr["IDF1"]) == (pytest.approx(1.0), pytest.approx(1.0))
        assert allr["count"] == b["FN"] + b["FP"] + b["IDSW"]
    fam = rep[(rep["scope"] == "all") & ~rep["repair"].isin(["all", "interaction"])]
    assert fam["count"].sum() == truth["FN"] + truth["FP"] + truth["IDSW"]
    sw = fam[fam["repair"] == "id_switch"].iloc[0]
    assert sw["dMOTA"] == pytest.approx(truth["IDSW"] / truth["num_objects"], abs=1e-6)
    by_class = pd.read_csv(tmp_path / "out" / "causes_by_class.csv")
    assert by_class["count"].sum() == len(errors)
    assert "| FP |" in (tmp_path / "out" / "errors_by_cause.md").read_text()


def test_with_a_model_the_candidates_decide_between_nms_threshold_and_never_detected(split, tmp_path, capsys):
    data, pred = split
    assert main(["analyze", "--errors", "--data", str(data), "--pred", str(pred), "--out", str(tmp_path / "m"),
                 "--weights", "mttjdt-synth-w32-v3", "--threads", "1"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("engine: ")
    errors = pd.read_csv(tmp_path / "m" / "errors.csv")
    fn = errors[errors.kind == "FN"]["cause"]
    assert not fn.str.startswith("not_in_detections").any()  # the candidates were looked at
    assert fn.str.startswith("never_detected").any() or fn.isin(["removed_by_nms", "below_threshold",
                                                                  "birth_delay", "lost_track"]).any()


def test_cli_errors_bad_input(split, tmp_path, capsys):
    data, pred = split
    assert main(["analyze", "--data", str(data), "--pred", str(pred), "--out", str(tmp_path / "x"),
                 "--dets", str(tmp_path)]) == 2
    assert "--errors" in capsys.readouterr().err
    assert main(["analyze", "--errors", "--data", str(data), "--pred", str(pred), "--out", str(tmp_path / "y"),
                 "--dets", str(tmp_path / "none")]) == 2
    assert "--dets" in capsys.readouterr().err

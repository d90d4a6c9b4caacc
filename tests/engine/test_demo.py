"""The main job end to end on the tiny benchmark, and its resumption; the metrics table format."""

import json
from pathlib import Path

import pandas as pd
import pytest

from mttjdt.engine.demo import DemoConfig, _markdown, run_demo


def test_markdown_prints_rates_in_percent_and_counts_as_integers():
    table = pd.DataFrame({"MOTA": [0.3125], "FP": [1234.0], "IDF1": [float("nan")]}, index=["seq"])
    assert _markdown(table).splitlines() == [
        "| sequence | MOTA | FP | IDF1 |",
        "|---|---|---|---|",
        "| seq | 31.2% | 1,234 | - |",
    ]


@pytest.mark.slow
def test_demo_runs_every_stage_and_a_rerun_reuses_them(tmp_path):
    cfg = DemoConfig(benchmark="tiny", train_seconds=4.0, synth_workers=1)
    logs = []
    summary = run_demo(tmp_path, cfg, progress=False, log=logs.append)
    for key in ("metrics_md", "metrics_json", "checkpoint", "recording"):
        assert Path(summary[key]).is_file(), key
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert set(metrics) >= {"OVERALL", "per_class"} and "MOTA" in metrics["OVERALL"]
    assert any(p.suffix == ".txt" for p in (tmp_path / "results").iterdir())
    model_mtime = (tmp_path / "train" / "model.pt").stat().st_mtime_ns
    result_mtimes = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "results").glob("*.txt")}

    logs.clear()
    again = run_demo(tmp_path, cfg, progress=False, log=logs.append)
    assert any("reusing" in line for line in logs)
    assert (tmp_path / "train" / "model.pt").stat().st_mtime_ns == model_mtime
    assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "results").glob("*.txt")} == result_mtimes
    assert again["overall"] == summary["overall"]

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
    """The default demo: the packaged model tracks as shipped, is fine-tuned (fresh schedule from its weights),
    gets per-class thresholds from the tune split, tracks again; metrics.md shows both models."""
    from mttjdt.model import load_checkpoint
    from mttjdt.model.zoo import default_model_name

    cfg = DemoConfig(benchmark="tiny", train_seconds=4.0, synth_workers=1, tune_sequences=1)
    logs = []
    summary = run_demo(tmp_path, cfg, progress=False, log=logs.append)
    for key in ("metrics_md", "metrics_json", "checkpoint", "recording"):
        assert Path(summary[key]).is_file(), key
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert set(metrics) >= {"OVERALL", "per_class"} and "MOTA" in metrics["OVERALL"]
    assert any(p.suffix == ".txt" for p in (tmp_path / "results").iterdir())
    assert any(p.suffix == ".txt" for p in (tmp_path / "results_packaged").iterdir())
    md = (tmp_path / "metrics.md").read_text()
    name = default_model_name()
    assert f"packaged model `{name}` as shipped" in md and f"fine-tuned from {name}" in md
    assert summary["packaged"]["name"] == name
    _, _, extra = load_checkpoint(tmp_path / "train" / "model.pt")
    assert len(extra["postprocess"]["class_score_thresholds"]) == 10 and extra["ema"] is True
    assert extra["init_weights"].endswith(f"{name}.pt")
    model_mtime = (tmp_path / "train" / "model.pt").stat().st_mtime_ns
    result_mtimes = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "results").glob("*.txt")}

    logs.clear()
    again = run_demo(tmp_path, cfg, progress=False, log=logs.append)
    assert any("reusing" in line for line in logs)
    assert (tmp_path / "train" / "model.pt").stat().st_mtime_ns == model_mtime
    assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "results").glob("*.txt")} == result_mtimes
    assert again["overall"] == summary["overall"]


@pytest.mark.slow
def test_demo_from_scratch_has_no_packaged_row(tmp_path):
    cfg = DemoConfig(benchmark="tiny", train_seconds=3.0, synth_workers=1, from_scratch=True, tune_sequences=0,
                     record=False)
    summary = run_demo(tmp_path, cfg, progress=False, log=lambda *_: None)
    assert summary["packaged"] is None and not (tmp_path / "results_packaged").exists()
    md = (tmp_path / "metrics.md").read_text()
    assert "trained from scratch" in md and "packaged model" not in md

"""The main job end to end on the tiny benchmark, and its resumption; the metrics table format."""

import json
from pathlib import Path

import pandas as pd
import pytest

from mttjdt.studies.demo import DemoConfig, _markdown, run_demo


def test_markdown_prints_rates_in_percent_and_counts_as_integers():
    table = pd.DataFrame({"MOTA": [0.3125], "FP": [1234.0], "IDF1": [float("nan")]}, index=["seq"])
    assert _markdown(table).splitlines() == [
        "| sequence | MOTA | FP | IDF1 |",
        "|---|---|---|---|",
        "| seq | 31.2% | 1,234 | - |",
    ]


def test_fine_tune_budget_keeps_the_demo_within_its_total():
    """The fine-tuning budget is what the total leaves after the measured stages: all of train_seconds where
    tracking is fast (AMX: 360 val frames in 28 s), less where it is slow (AVX2 fp32: 124 s), never below the
    floor."""
    from mttjdt.studies.demo import fine_tune_budget

    cfg = DemoConfig()  # total 840 s, at most 600 s of training, at least 60 s
    assert fine_tune_budget(cfg, elapsed_s=85.0, track_s=28.0, val_frames=360, tune_frames=120) == 600.0
    slow = fine_tune_budget(cfg, elapsed_s=179.0, track_s=124.0, val_frames=360, tune_frames=120)
    after = 1.1 * 124.0 / 360 * 480  # tracking tune + val again, and a tenth for evaluation and recording
    assert slow == pytest.approx(840.0 - 179.0 - after) and 179.0 + slow + after == pytest.approx(840.0)
    assert fine_tune_budget(cfg, elapsed_s=800.0, track_s=124.0, val_frames=360, tune_frames=120) == 60.0
    assert fine_tune_budget(DemoConfig(train_seconds=4.0), 800.0, 124.0, 360, 120) == 4.0
    with pytest.raises(ValueError):
        DemoConfig(total_seconds=-1)


@pytest.mark.slow
def test_demo_runs_every_stage_and_a_rerun_reuses_them(tmp_path):
    """The default demo: the packaged model tracks as shipped, is fine-tuned (fresh schedule from its weights),
    keeps the packaged model's per-class thresholds, tracks again; metrics.md shows both models."""
    from mttjdt.model import load_checkpoint
    from mttjdt.model.zoo import default_model_name

    cfg = DemoConfig(benchmark="tiny", train_seconds=4.0, synth_workers=1, tune_sequences=1)
    logs = []
    summary = run_demo(tmp_path, cfg, progress=False, log=logs.append)
    for key in ("metrics_md", "metrics_json", "checkpoint", "recording"):
        assert Path(summary[key]).is_file(), key
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert set(metrics) >= {"OVERALL", "per_class"} and "MOTA" in metrics["OVERALL"]
    # the engine was chosen from this machine, said first, and recorded with the tracking speed
    from mttjdt.precision import choose_torch

    expected = choose_torch("auto", *load_checkpoint(default_model_name())[:2])
    assert logs[0] == expected.line()
    assert metrics["engine"] == summary["engine"] == expected.to_dict()
    speed = metrics["tracking_speed"]
    stages = sum(v for k, v in speed.items() if k.endswith("_ms") and k not in ("total_ms", "read_ms"))
    assert speed["fps"] > 0 and abs(speed["total_ms"] - stages) < 1e-6
    assert speed["read_ms"] >= 0 and 0 < speed["e2e_fps"] <= speed["fps"]  # the read wait is reported apart
    assert json.loads((tmp_path / "train" / "engine.json").read_text())["precision"] == expected.precision
    # the scores are the result files' (evaluated again here), and the packaged model tracks: floors from what
    # it measured on this benchmark (tiny preset, seed 0: MOTA 0.073, IDF1 0.261, recall 0.163, precision 0.644;
    # random weights score ~0); the fine-tuned one, after seconds of fine-tuning, varies more (recall / precision
    # 0.136 / 0.761 on the AMX kind in bf16, 0.219 / 0.444 restricted to AVX2 in fp32): looser floors
    from mttjdt.eval import evaluate

    val = tmp_path / "data" / "val"
    keys = ("MOTA", "IDF1", "HOTA", "Rcll", "Prcn", "FP", "FN", "IDSW")
    again_scored = evaluate(val, tmp_path / "results", protocol="visdrone", classes="all").overall
    assert [again_scored[k] for k in keys] == pytest.approx([metrics["OVERALL"][k] for k in keys], rel=1e-9)
    shipped = summary["packaged"]["overall"]
    rescored = evaluate(val, tmp_path / "results_packaged", protocol="visdrone", classes="all").overall
    assert [shipped[k] for k in keys] == pytest.approx([rescored[k] for k in keys], rel=1e-9)
    assert shipped["MOTA"] >= 0.05 and shipped["IDF1"] >= 0.20 and shipped["Rcll"] >= 0.12 and shipped["Prcn"] >= 0.5
    assert metrics["OVERALL"]["Rcll"] >= 0.08 and metrics["OVERALL"]["Prcn"] >= 0.3
    md = (tmp_path / "metrics.md").read_text()
    assert f"- {expected.line()}" in md and f"**{speed['fps']:.1f} frames/s**" in md
    name = default_model_name()
    # the model reported is the one with the higher MOTA on the tune split (scored again here from its files)
    sel = summary["selection"]
    for key, res in (("fine_tuned", "tune_results"), ("packaged", "tune_results_packaged")):
        tune_scored = evaluate(tmp_path / "data" / "tune", tmp_path / res, protocol="visdrone", classes="all").overall
        assert tune_scored["MOTA"] == pytest.approx(sel[key]["MOTA"], rel=1e-9), key
    gain = sel["fine_tuned"]["MOTA"] - sel["packaged"]["MOTA"]  # the fine-tune must beat the incumbent clearly
    assert sel["kept"] == ("fine-tuned" if gain >= cfg.min_tune_gain else "packaged")
    reported = "fine-tuned from" if sel["kept"] == "fine-tuned" else "kept (fine-tuning lowered MOTA on the tune"
    assert f"packaged model `{name}` as shipped" in md and reported in md
    # the change against the packaged model on the held-out split, with its sign
    for k in ("MOTA", "IDF1"):
        assert summary["change"][k] == pytest.approx(metrics["OVERALL"][k] - shipped[k], abs=1e-12)
    assert f"MOTA {100 * summary['change']['MOTA']:+.1f}, IDF1 {100 * summary['change']['IDF1']:+.1f}" in md
    assert summary["packaged"]["name"] == name
    _, _, extra = load_checkpoint(tmp_path / "train" / "model.pt")
    assert len(extra["postprocess"]["class_score_thresholds"]) == 10 and extra["ema"] is True
    # the fine-tuned model keeps the packaged model's thresholds (chosen again on a small tune split, they cost
    # the packaged model itself 3 MOTA points on the demo: docs/finetune/)
    assert extra["postprocess"] == load_checkpoint(default_model_name())[2]["postprocess"]
    assert extra["init_weights"].endswith(f"{name}.pt")
    # the default recipe: the backbone fixed, and the model tracked is the midpoint between the fine-tuned and the
    # packaged weights (WiSE-FT): the backbone is the packaged one (an average of equal tensors, to rounding) and
    # the head moved
    import torch

    assert cfg.finetune_freeze == "backbone" and cfg.finetune_mix == 0.5
    assert json.loads((tmp_path / "train" / "config.json").read_text())["freeze"] == "backbone"
    from mttjdt.model.zoo import resolve_weights

    assert extra["interpolated"] == {"mix": 0.5, "start": str(resolve_weights(name))}
    tracked = load_checkpoint(tmp_path / "train" / "model.pt")[0].state_dict()
    shipped_sd = load_checkpoint(default_model_name())[0].state_dict()
    for k, v in tracked.items():
        if k.startswith("backbone.") and v.is_floating_point():
            torch.testing.assert_close(v, shipped_sd[k].float(), rtol=1e-5, atol=1e-6)
    moved = [k for k in tracked if k.startswith("head.") and not torch.equal(tracked[k], shipped_sd[k].float())]
    assert moved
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


@pytest.mark.slow
def test_a_fine_tune_that_hurts_on_the_tune_split_is_not_reported(tmp_path):
    """A learning rate that wrecks the weights in seconds: the tune split says so, and the held-out split is
    reported with the packaged model's own results (the change is exactly zero)."""
    cfg = DemoConfig(benchmark="tiny", train_seconds=4.0, synth_workers=1, tune_sequences=1, finetune_lr=5.0,
                     record=False, train_seed=5, fine_tune_thresholds="tune", finetune_freeze="batchnorm",
                     finetune_mix=1.0)
    summary = run_demo(tmp_path, cfg, progress=False, log=lambda *_: None)
    # fine_tune_thresholds="tune": the thresholds chosen again on the tune split, as from scratch
    from mttjdt.model import load_checkpoint

    extra = load_checkpoint(tmp_path / "train" / "model.pt")[2]
    assert extra["thresholds_from"] == str(tmp_path / "data" / "tune")
    assert len(extra["postprocess"]["class_score_thresholds"]) == 10
    # train_seed draws the fine-tune alone: the benchmark is seed 0's
    train_cfg = json.loads((tmp_path / "train" / "config.json").read_text())
    assert train_cfg["seed"] == 5 and train_cfg["freeze"] == "batchnorm"
    # finetune_freeze="batchnorm": the backbone's BatchNorm statistics and affine maps are the packaged model's
    # (bit for bit before the weight average, which may round them by an ulp), while its convolutions moved
    import torch

    from mttjdt.model.zoo import default_model_name

    tuned = load_checkpoint(tmp_path / "train" / "model.pt")[0].state_dict()
    packaged_model = load_checkpoint(default_model_name())[0]
    packaged = packaged_model.state_dict()
    bn = [k for k in tuned if k.startswith("backbone.") and k.rsplit(".", 1)[1] in ("running_mean", "running_var")]
    assert len(bn) == 2 * sum(isinstance(m, torch.nn.BatchNorm2d) for m in packaged_model.modules()) > 0
    for k in bn + [k.replace("running_mean", "weight") for k in bn if "running_mean" in k]:
        torch.testing.assert_close(tuned[k], packaged[k].float(), rtol=1e-5, atol=1e-6)
    assert not torch.allclose(tuned["backbone.conv1.weight"], packaged["backbone.conv1.weight"].float())
    assert json.loads((tmp_path / "data" / "val" / "synth_manifest.json").read_text())["seed"] == 0
    sel = summary["selection"]
    assert sel["packaged"]["MOTA"] > sel["fine_tuned"]["MOTA"] and sel["kept"] == "packaged"
    assert summary["overall"] == summary["packaged"]["overall"]
    assert summary["change"] == {"MOTA": 0.0, "IDF1": 0.0, "HOTA": 0.0}
    assert summary["checkpoint"].endswith(".pt") and "train" not in Path(summary["checkpoint"]).parts[-2:]
    for p in (tmp_path / "results_packaged").glob("*.txt"):
        assert (tmp_path / "results" / p.name).read_bytes() == p.read_bytes()
    md = (tmp_path / "metrics.md").read_text()
    assert "MOTA +0.0, IDF1 +0.0" in md and "the packaged model is reported" in md

"""The ablation runner: configuration names, budgets, planning, tables, and the resumption bookkeeping (with fake
stages), then one real end-to-end ablation on a tiny synthetic set (tiny model, a few training steps)."""

from __future__ import annotations

import dataclasses
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mttjdt.studies import ablate
from mttjdt.studies.ablate import (
    METRICS,
    PAPER_CONFIGS,
    AblationConfig,
    Budget,
    Modules,
    TrackerVariant,
    format_table_md,
    parse_configs,
    plan_runs,
    run_ablation,
    summarize_runs,
)
from mttjdt.studies.paper_tables import PAPER_TABLE2, PAPER_TABLE2_LABEL, paper_table2, paper_table3
from mttjdt.errors import InputError


# ---------------------------------------------------------------------------------------------------------------
# names, budgets, configs
# ---------------------------------------------------------------------------------------------------------------


def test_module_names_round_trip_and_canonicalise():
    assert Modules.parse("BM") == Modules()
    assert Modules.parse("bm+m3+m1") == Modules(m1=True, m3=True)
    assert Modules.parse("M1+M3").name == "BM+M1+M3"
    for name in PAPER_CONFIGS:
        assert Modules.parse(name).name == name
    assert Modules.parse("BM+M1+M3+M4").model_label == "BM+M1"
    assert Modules.parse("BM+M1+M3+M4").detection_label == "BM+M1+M3"


@pytest.mark.parametrize("bad", ["", "BM+M5", "BM+X", "BM+M1+M1"])
def test_bad_module_names_are_input_errors(bad):
    with pytest.raises(InputError):
        Modules.parse(bad)


def test_parse_configs_keeps_order_and_rejects_duplicates():
    assert parse_configs("BM+M1, BM") == ("BM+M1", "BM")
    with pytest.raises(InputError, match="twice"):
        parse_configs("BM+M1,M1")


@pytest.mark.parametrize("text,steps,minutes", [("300", 300, None), ("5m", None, 5.0), ("5min", None, 5.0),
                                                ("90s", None, 1.5), ("12 steps", 12, None), ("0.5m", None, 0.5)])
def test_budget_parse(text, steps, minutes):
    b = Budget.parse(text)
    assert b.steps == steps and b.minutes == minutes


@pytest.mark.parametrize("bad", ["", "abc", "0", "1.5", "-3", "5h"])
def test_budget_parse_rejects(bad):
    with pytest.raises(InputError):
        Budget.parse(bad)


def test_config_validation():
    with pytest.raises(ValueError):
        AblationConfig(repeats=0)
    with pytest.raises(ValueError):
        AblationConfig(protocol="kitti")
    with pytest.raises(ValueError):
        AblationConfig(configs=("BM",), tracker_ablation_from="BM+M1")
    cfg = AblationConfig(configs=("bm", "m1+m3"), seed=7, repeats=3)
    assert cfg.configs == ("BM", "BM+M1+M3") and cfg.seeds == (7, 8, 9)
    assert cfg.source_config() == "BM+M1+M3"
    assert AblationConfig(configs=("BM", "BM+M1")).source_config() == "BM+M1"


def test_plan_runs_sets_every_module_switch():
    from mttjdt.model.config import ModelConfig
    from mttjdt.tracking.config import preset

    cfg = AblationConfig(repeats=2, seed=3, model_overrides=("fpn_channels=16",))
    specs = plan_runs(cfg, ModelConfig(), _FakeTrainCfg(model=ModelConfig()))
    assert [(s.config, s.seed) for s in specs][:3] == [("BM", 3), ("BM", 4), ("BM+M1", 3)]
    assert len(specs) == 10
    by = {s.config: s for s in specs if s.repeat == 0}
    assert all(s.model_cfg.fpn_channels == 16 and s.train_cfg.model == s.model_cfg for s in specs)
    assert [s.train_cfg.seed for s in specs[:2]] == [3, 4] and specs[0].train_cfg.max_steps == 300
    timed = plan_runs(dataclasses.replace(cfg, budget=Budget(minutes=2)), ModelConfig(), _FakeTrainCfg())
    assert timed[0].train_cfg.time_budget_s == 120.0 and timed[0].train_cfg.max_steps == 0
    bm, m1, m2, m3, m4 = (by[c] for c in PAPER_CONFIGS)
    assert not bm.model_cfg.get_point and bm.post_cfg.use_quality and bm.post_cfg.nms == "hard"
    assert m1.model_cfg.get_point and not m1.post_cfg.use_quality and m1.post_cfg.nms == "hard"
    assert m2.model_cfg.cls_attention and not m1.model_cfg.cls_attention
    assert m3.post_cfg.nms == "soft" and m3.model_cfg == m1.model_cfg
    assert m4.tracker_cfg == preset("mttjdt")
    assert m3.tracker_cfg.chain_mode == "chain_only" and m3.tracker_cfg.track_buffer == 0
    assert m3.tracker_cfg.low_score_thresh == m3.tracker_cfg.high_score_thresh  # no low-score association


def test_paper_tables_are_the_papers():
    t2 = paper_table2()
    assert list(t2.index) == list(PAPER_CONFIGS)
    assert t2.loc["BM+M1+M3+M4", "IDF1"] == 42.3 and t2.loc["BM", "FP"] == 28126
    assert "not ours" in t2.attrs["label"] and "VisDrone2019 val" in PAPER_TABLE2_LABEL
    t3 = paper_table3()
    assert len(t3) == 18 and t3.index[-1] == "OVERALL"
    assert t3.loc["OVERALL", "MOTA"] == 31.2 and t3.loc["uav0000188_00000_v", "MOTA"] == 14.4
    # the per-sequence GT-track counts add up to the overall row, as printed
    assert t3.iloc[:-1]["GT"].sum() == t3.loc["OVERALL", "GT"]


# ---------------------------------------------------------------------------------------------------------------
# tables
# ---------------------------------------------------------------------------------------------------------------


def _runs_frame():
    rows = []
    for cfg, base in (("BM", 0.10), ("BM+M1", 0.25)):
        for r, d in enumerate((-0.01, 0.01, 0.03)):
            row = {"config": cfg, "repeat": r, "seed": r}
            row.update({m: base + d for m in METRICS})
            row.update(FN=100 + 10 * r, FP=50.0, IDSW=5 + r)
            rows.append(row)
    return pd.DataFrame(rows)


def test_summarize_mean_and_sample_std_in_percent():
    t = summarize_runs(_runs_frame(), ["BM+M1", "BM"])
    assert list(t.index) == ["BM+M1", "BM"]
    assert t.loc["BM", "repeats"] == 3
    assert t.loc["BM", "MOTA"] == pytest.approx(100 * np.mean([0.09, 0.11, 0.13]))
    assert t.loc["BM", "MOTA_std"] == pytest.approx(100 * np.std([0.09, 0.11, 0.13], ddof=1))
    assert t.loc["BM+M1", "FN"] == pytest.approx(110.0) and t.loc["BM+M1", "FN_std"] == pytest.approx(10.0)
    assert t.loc["BM", "FP_std"] == 0.0
    one = summarize_runs(_runs_frame().query("repeat == 0"))
    assert one["MOTA_std"].isna().all() and one["MOTA"].notna().all()


def test_markdown_table_has_ours_and_the_papers_labelled():
    t = summarize_runs(_runs_frame())
    md = format_table_md(t, AblationConfig(configs=("BM", "BM+M1"), repeats=3), "train", "val")
    ours, paper = md.split("NOT our numbers")
    assert "| BM+M1 | 26.0 ± 2.0 |" in ours
    assert "110 ± 10.0" in ours
    assert "| BM+M1+M3+M4 | 25.1 | 71.9 | 42.3 |" in paper and "12,104" in paper
    assert PAPER_TABLE2_LABEL in paper


def test_plots_are_written(tmp_path):
    runs = _runs_frame()
    paths = ablate.write_plots(summarize_runs(runs), tmp_path, runs=runs)
    assert sorted(p.name for p in paths) == sorted(f"{m}.png" for m in METRICS)
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)


def test_default_tracker_variants_build_valid_configs():
    from mttjdt.tracking.config import CHAIN_MODES, preset

    vs = ablate.default_tracker_variants()
    names = [v.name for v in vs]
    assert len(names) == len(set(names))
    cfgs = {v.name: v.tracker_config() for v in vs}
    assert cfgs["ByteTrack preset"] == preset("bytetrack")
    assert cfgs["ChainingX (mttjdt preset)"] == preset("mttjdt")
    assert {v.group for v in vs} >= {"preset", "chain_mode", "track_buffer", "threshold"}
    assert {c.chain_mode for n, c in cfgs.items() if n.startswith("ChainingX chain_mode")} == set(CHAIN_MODES)
    assert cfgs["ChainingX det. threshold=0.4"].high_score_thresh == 0.4
    with pytest.raises(InputError):
        TrackerVariant("bad", "x", "mttjdt", (("no_such_field", 1),)).tracker_config()


# ---------------------------------------------------------------------------------------------------------------
# bookkeeping with fake stages: what is computed, what is reused
# ---------------------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _FakeTrainCfg:
    """The fields of TrainConfig that the planner sets."""

    model: object = None
    seed: int = 0
    epochs: int = 0
    max_steps: int = 100
    time_budget_s: float = 0.0
    lr: float = 1e-3


class FakeStages:
    """Writes marker files instead of training/detecting; metrics are a deterministic function of the run."""

    def __init__(self):
        self.calls = Counter()

    def base_configs(self):
        from mttjdt.model.config import ModelConfig

        return ModelConfig(), _FakeTrainCfg(model=ModelConfig())

    def train(self, train_dir, run_dir, spec, budget, resume, progress):
        self.calls["train"] += 1
        (run_dir / ablate.CHECKPOINT_NAME).write_text(json.dumps({"seed": spec.seed, "m1": spec.modules.m1,
                                                                    "m2": spec.modules.m2}))
        return {"steps": budget.steps}

    def detect(self, checkpoint, eval_dir, model_cfg, jobs, progress):
        self.calls["detect"] += 1
        self.calls["detect_outputs"] += len(jobs)
        for out_dir, post in jobs:
            info = json.loads(Path(checkpoint).read_text())
            info["m3"] = post.nms == "soft"
            for seq in ("seqA", "seqB"):
                (out_dir / f"{seq}.dets.npz").write_text(json.dumps(info))

    def track(self, det_dir, out_dir, tracker_cfg, use_chain, frame_rate):
        self.calls["track"] += 1
        for p in sorted(Path(det_dir).glob("*.dets.npz")):
            info = json.loads(p.read_text())
            info["buffer"] = tracker_cfg.track_buffer
            info["chain"] = tracker_cfg.chain_mode
            (out_dir / p.name.replace(".dets.npz", ".txt")).write_text(json.dumps(info))

    def evaluate(self, gt_root, pred_dir, protocol, classes):
        self.calls["evaluate"] += 1
        info = json.loads(sorted(Path(pred_dir).glob("*.txt"))[0].read_text())
        score = 0.1 + 0.1 * info["m1"] - 0.05 * info["m2"] + 0.02 * info["m3"] + 0.01 * info["seed"]
        score += 0.001 * info["buffer"] + (0.03 if info["chain"] == "max" else 0.0)
        out = {m: score for m in METRICS}
        out.update(FN=100, FP=10, IDSW=int(50 - 100 * score))
        out["per_sequence"] = {"seqA": dict(out), "seqB": dict(out)}
        return out


def _fake_split(root: Path) -> Path:
    for seq in ("seqA", "seqB"):
        (root / "sequences" / seq).mkdir(parents=True)
        (root / "sequences" / seq / "0000001.jpg").write_bytes(b"")
        (root / "annotations").mkdir(exist_ok=True)
        (root / "annotations" / f"{seq}.txt").write_text("1,1,0,0,5,5,1,1,0,0\n")
    return root


def _fake_variants():
    return (TrackerVariant("chaining only (M4 off)", "preset", "chaining_only"),
            TrackerVariant("ChainingX track_buffer=30", "track_buffer", "mttjdt", (("track_buffer", 30),)))


def test_bookkeeping_shares_models_and_reuses_everything_on_rerun(tmp_path):
    train, val = _fake_split(tmp_path / "train"), _fake_split(tmp_path / "val")
    cfg = AblationConfig(budget=Budget(steps=5), seed=0, repeats=2)
    stages = FakeStages()
    res = run_ablation(cfg, train, val, tmp_path / "out", stages=stages, progress=False, variants=_fake_variants())
    # 3 distinct networks (BM, BM+M1, BM+M1+M2) x 2 seeds, each run once over the eval split; 4 distinct
    # detection sets x 2 seeds (BM+M1 and BM+M1+M3 decode one pass two ways); 5 x 2 runs
    assert stages.calls["train"] == 6 and res.counts["trained"] == 6 and res.counts["reused_model"] == 0
    assert stages.calls["detect"] == 6 and stages.calls["detect_outputs"] == 8 and res.counts["detected"] == 8
    assert res.counts["tracked"] == 10 and res.counts["retracked"] == 4  # 2 variants x the 2 seeds' detections
    assert list(res.table.index) == list(PAPER_CONFIGS)
    assert (res.table["repeats"] == 2).all()
    for m in METRICS:
        assert np.isfinite(res.table[m]).all() and np.isfinite(res.table[f"{m}_std"]).all()
    # the fake's metric: M1 helps, M2 hurts, M3 and M4 help; seed adds 0.01 -> std of two seeds
    mota = res.table["MOTA"]
    assert mota["BM+M1"] > mota["BM"] and mota["BM+M1+M2"] < mota["BM+M1"] < mota["BM+M1+M3"] < mota["BM+M1+M3+M4"]
    assert res.table.loc["BM", "MOTA_std"] == pytest.approx(100 * 0.01 / math.sqrt(2))
    out = tmp_path / "out"
    for name in ("table.md", "table.csv", "runs.csv", "paper_table2.csv", "tracker_table.md", "tracker_table.csv",
                 "ablation.json", "plots/MOTA.png", "plots/HOTA.png", "plots/trackers.png"):
        assert (out / name).is_file(), name
    csv = pd.read_csv(out / "table.csv", index_col=0)
    assert list(csv.index) == list(PAPER_CONFIGS) and set(METRICS) <= set(csv.columns)
    assert "not ours" in (out / "paper_table2.csv").read_text().splitlines()[0]
    assert list(res.tracker_table.index) == [v.name for v in _fake_variants()]
    tt = res.tracker_table
    assert tt.loc["ChainingX track_buffer=30", "MOTA"] > tt.loc["chaining only (M4 off)", "MOTA"]
    assert tt["group"].tolist() == ["preset", "track_buffer"] and (tt["repeats"] == 2).all()
    assert tt.loc["chaining only (M4 off)", "MOTA_std"] == pytest.approx(100 * 0.01 / math.sqrt(2))

    ckpts = sorted((out / "models").glob("*/model.pt"))
    mtimes = [p.stat().st_mtime_ns for p in ckpts]
    cfg = dataclasses.replace(cfg, plots=False)  # plots are slow; their writing is checked above
    again = FakeStages()
    res2 = run_ablation(cfg, train, val, out, stages=again, progress=False, variants=_fake_variants())
    assert again.calls["train"] == again.calls["detect"] == again.calls["track"] == again.calls["evaluate"] == 0
    assert res2.counts["reused_run"] == 10 and res2.counts["reused_variant"] == 4
    assert [p.stat().st_mtime_ns for p in ckpts] == mtimes
    pd.testing.assert_frame_equal(res.table, res2.table)

    # one more repeat trains only the new seed; another protocol only re-evaluates
    more = FakeStages()
    res3 = run_ablation(dataclasses.replace(cfg, repeats=3), train, val, out, stages=more, progress=False,
                        variants=_fake_variants())
    assert more.calls["train"] == 3 and more.calls["detect_outputs"] == 4 and res3.counts["reused_run"] == 10
    assert res3.counts["retracked"] == 2 and (res3.tracker_table["repeats"] == 3).all()
    other = FakeStages()
    run_ablation(dataclasses.replace(cfg, protocol="mot"), train, val, out, stages=other, progress=False,
                 variants=_fake_variants())
    assert other.calls["train"] == other.calls["detect"] == 0 and other.calls["evaluate"] == 5 * 2 + 2 * 2


def test_interrupted_training_is_resumed_not_restarted(tmp_path):
    train, val = _fake_split(tmp_path / "train"), _fake_split(tmp_path / "val")
    cfg = AblationConfig(configs=("BM+M1",), budget=Budget(steps=5), tracker_ablation=False, plots=False)

    class Crash(FakeStages):
        def train(self, train_dir, run_dir, spec, budget, resume, progress):
            (run_dir / ablate.CHECKPOINT_NAME).write_text("partial")
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_ablation(cfg, train, val, tmp_path / "out", stages=Crash(), progress=False)
    seen = []

    class Resume(FakeStages):
        def train(self, train_dir, run_dir, spec, budget, resume, progress):
            seen.append(resume)
            return super().train(train_dir, run_dir, spec, budget, resume, progress)

    res = run_ablation(cfg, train, val, tmp_path / "out", stages=Resume(), progress=False)
    assert seen == [True] and res.counts["trained"] == 1 and res.tracker_table is None


def test_changed_budget_trains_a_new_model_and_keeps_the_old(tmp_path):
    train, val = _fake_split(tmp_path / "train"), _fake_split(tmp_path / "val")
    cfg = AblationConfig(configs=("BM",), budget=Budget(steps=5), tracker_ablation=False, plots=False)
    run_ablation(cfg, train, val, tmp_path / "out", stages=FakeStages(), progress=False)
    s = FakeStages()
    run_ablation(dataclasses.replace(cfg, budget=Budget(steps=6)), train, val, tmp_path / "out", stages=s,
                 progress=False)
    assert s.calls["train"] == 1 and len(list((tmp_path / "out" / "models").iterdir())) == 2


def test_missing_splits_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="training split"):
        run_ablation(AblationConfig(), tmp_path / "nope", tmp_path / "nope", tmp_path / "out", stages=FakeStages())


# ---------------------------------------------------------------------------------------------------------------
# the real thing: a tiny synthetic split, a tiny model, a few training steps per configuration
# ---------------------------------------------------------------------------------------------------------------


def make_tiny_split(root: Path, n_seq: int, n_frames: int, seed: int, width: int = 128, height: int = 96) -> Path:
    """Bright rectangles ('cars') moving straight over a smooth random background, VisDrone layout, PNG frames."""
    import cv2

    rng = np.random.default_rng(seed)
    for s in range(n_seq):
        name = f"seq{seed}{s:02d}"
        d = root / "sequences" / name
        d.mkdir(parents=True)
        bg = cv2.resize(rng.uniform(60, 120, (height // 8, width // 8, 3)).astype(np.uint8), (width, height))
        n_obj = 3
        pos = rng.uniform([8, 8], [width - 36, height - 28], (n_obj, 2))
        vel = rng.uniform(-2, 2, (n_obj, 2))
        size = rng.integers([14, 10], [22, 16], (n_obj, 2))
        cols = rng.uniform(160, 255, (n_obj, 3))
        lines = []
        for t in range(1, n_frames + 1):
            img = bg.copy()
            for i in range(n_obj):
                x, y = np.round(pos[i] + vel[i] * (t - 1)).astype(int)
                w, h = size[i]
                cv2.rectangle(img, (int(x), int(y)), (int(x + w - 1), int(y + h - 1)), tuple(map(float, cols[i])), -1)
                lines.append(f"{t},{i + 1},{x},{y},{w},{h},1,4,0,0\n")
            cv2.imwrite(str(d / f"{t:07d}.png"), img[:, :, ::-1])
        (root / "annotations").mkdir(exist_ok=True)
        (root / "annotations" / f"{name}.txt").write_text("".join(lines))
    return root


#: A model and a training run small enough for a few seconds per configuration on one thread.
TINY_MODEL = ("backbone_width=8", "fpn_channels=16", "head_convs=1")
TINY_TRAIN = ("batch_size=2", "warmup_steps=0", "lr=0.01", "checkpoint_every=1000", "pairs.augment.output_size=96",
              "pairs.augment.scale_range=1,1", "pairs.augment.photometric_prob=0")


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny")
    return make_tiny_split(root / "train", 2, 6, seed=1), make_tiny_split(root / "val", 1, 5, seed=2)


def test_real_ablation_every_config_finite_then_rerun_reuses(tiny_data, tmp_path):
    train, val = tiny_data
    cfg = AblationConfig(budget=Budget(steps=3), seed=0, model_overrides=TINY_MODEL, train_overrides=TINY_TRAIN,
                         threads=1)
    variants = ablate.default_tracker_variants(buffers=(0, 30), thresholds=(0.3,))
    res = run_ablation(cfg, train, val, tmp_path / "out", progress=False, variants=variants)
    assert res.counts["trained"] == 3 and res.counts["detected"] == 4 and res.counts["tracked"] == 5
    assert len(list((tmp_path / "out" / "detections").glob("*/*.dets.npz"))) == 4
    csv = pd.read_csv(tmp_path / "out" / "table.csv", index_col=0)
    assert list(csv.index) == list(PAPER_CONFIGS)
    for m in METRICS:
        assert np.isfinite(csv[m]).all(), (m, csv[m])
    md = (tmp_path / "out" / "table.md").read_text()
    assert all(f"| {c} |" in md for c in PAPER_CONFIGS) and "NOT our numbers" in md
    assert "- optimizer steps reached (per seed): BM 3, BM+M1 3, BM+M1+M2 3, BM+M1+M3 3, BM+M1+M3+M4 3" in md
    assert len(list((tmp_path / "out" / "plots").glob("*.png"))) == len(METRICS) + 1  # + trackers.png
    tt = pd.read_csv(tmp_path / "out" / "tracker_table.csv", index_col=0)
    assert list(tt.index) == [v.name for v in variants] and np.isfinite(tt["MOTA"]).all()
    # the M4-on configuration's tracker on the M1+M3 detections is the "mttjdt preset" row of the tracker table
    assert tt.loc["ChainingX (mttjdt preset)", "MOTA"] == pytest.approx(csv.loc["BM+M1+M3+M4", "MOTA"])
    assert tt.loc["chaining only (M4 off)", "IDF1"] == pytest.approx(csv.loc["BM+M1+M3", "IDF1"])
    for name in ("model.pt", "stage.json"):
        assert len(list((tmp_path / "out" / "models").glob(f"*/{name}"))) == 3
    # runs_by_sequence.csv: one row per (configuration, seed, sequence), the evaluator's per-sequence scores
    by_seq = pd.read_csv(tmp_path / "out" / "runs_by_sequence.csv")
    (val_seq,) = [p.name for p in (val / "sequences").iterdir()]
    assert len(by_seq) == len(PAPER_CONFIGS) and set(by_seq["sequence"]) == {val_seq}
    runs_csv = pd.read_csv(tmp_path / "out" / "runs.csv")
    for m in ("MOTA", "IDF1", "FP", "IDSW"):  # one sequence: its scores are the overall ones
        assert by_seq[m].tolist() == pytest.approx(runs_csv[m].tolist()), m
    # costs.csv: each training and each network pass, with the machine it ran on (docs/studies.md's cost table)
    from mttjdt.precision import detect_capabilities

    costs = pd.read_csv(tmp_path / "out" / "costs.csv")
    assert list(costs["stage"]) == ["train"] * 3 + ["detect"] * 3
    assert sorted(costs[costs["stage"] == "train"]["label"]) == ["BM", "BM+M1", "BM+M1+M2"]
    assert (costs["wall_s"] > 0).all() and (costs["threads"] == 1).all() and (costs["seed"] == 0).all()
    assert (costs[costs["stage"] == "train"]["steps"] == 3).all()
    assert set(costs["cpu_kind"]) == {detect_capabilities().kind}
    assert all((tmp_path / "out" / f).is_dir() for f in costs["folder"])

    ckpts = sorted((tmp_path / "out" / "models").glob("*/model.pt"))
    before = [p.stat().st_mtime_ns for p in ckpts]
    cfg = dataclasses.replace(cfg, plots=False)
    res2 = run_ablation(cfg, train, val, tmp_path / "out", progress=False, variants=variants)
    assert res2.counts["trained"] == 0 and res2.counts["detected"] == 0 and res2.counts["tracked"] == 0
    assert res2.counts["reused_model"] == 3 and res2.counts["reused_detections"] == 4 and res2.counts["reused_run"] == 5
    assert [p.stat().st_mtime_ns for p in ckpts] == before
    pd.testing.assert_frame_equal(res.table, res2.table)


def test_first_frames_split(tiny_data, tmp_path):
    from mttjdt.data.visdrone import open_split

    _, val = tiny_data
    sub = ablate.first_frames_split(val, tmp_path / "sub", 3)
    split = open_split(sub)
    assert [s.num_frames for s in split.sequences] == [3]
    rows = split.sequences[0].annotations().rows
    assert rows[:, 0].max() == 3 and len(rows) == 3 * 3
    assert split.sequences[0].image(3).shape == (96, 128, 3)
    assert ablate.split_fingerprint(sub) != ablate.split_fingerprint(val)


# ---------------------------------------------------------------------------------------------------------------
# table.md's marks: differences to BM beyond twice the spread over seeds
# ---------------------------------------------------------------------------------------------------------------


def _hand_made_runs():
    """Three seeds per configuration with known means / sample stds (MOTA in %, FN as counts):

    BM 12.0 ± 2.0, FN 110 ± 10; BM+M1 17.0 ± 0.5 (+5.0 > 2 x 2.0: marked), FN 140 ± 0 (+30 > 2 x 10: marked);
    BM+M1+M2 15.0 ± 1.0 (+3.0: not marked); BM+M1+M3 8.0 ± 6.0 (-4.0 < 2 x 6.0: not marked);
    BM+M1+M3+M4 7.5 ± 0.5 (-4.5 > 4.0: marked).
    """
    mota = {"BM": (0.10, 0.12, 0.14), "BM+M1": (0.165, 0.17, 0.175), "BM+M1+M2": (0.14, 0.15, 0.16),
            "BM+M1+M3": (0.02, 0.08, 0.14), "BM+M1+M3+M4": (0.07, 0.075, 0.08)}
    fn = {"BM": (100, 110, 120), "BM+M1": (140, 140, 140)}
    rows = []
    for cfg, values in mota.items():
        for r, v in enumerate(values):
            row = {m: 0.5 for m in METRICS}
            row.update(config=cfg, repeat=r, seed=r, MOTA=v, FN=fn.get(cfg, (110, 110, 110))[r], FP=20, IDSW=3)
            rows.append(row)
    return pd.DataFrame(rows)


def _md_cells(md: str, row: str) -> dict[str, str]:
    """The cells of row ``row`` of the first Markdown table after '### Difference to BM', by column metric."""
    block = md.split("### Difference to BM", 1)[1]
    lines = [ln for ln in block.splitlines() if ln.startswith("|")]
    head = [c.strip().split(" ")[0] for c in lines[0].strip("|").split("|")]
    for ln in lines[2:]:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        if cells[0] == row:
            return dict(zip(head, cells))
    raise AssertionError(f"no row {row!r}")


def test_differences_beyond_twice_the_spread_are_marked():
    table = summarize_runs(_hand_made_runs(), PAPER_CONFIGS)
    assert table.loc["BM", "MOTA"] == pytest.approx(12.0) and table.loc["BM", "MOTA_std"] == pytest.approx(2.0)
    assert table.loc["BM+M1+M3", "MOTA_std"] == pytest.approx(6.0)
    d = ablate.differences_to_reference(table)
    assert list(d.index) == list(PAPER_CONFIGS[1:])
    assert d["MOTA"].tolist() == pytest.approx([5.0, 3.0, -4.0, -4.5])
    assert d["MOTA_marked"].tolist() == [True, False, False, True]
    assert d.loc["BM+M1", "FN"] == 30 and d.loc["BM+M1", "FN_marked"]
    assert not d["IDSW_marked"].any()  # equal means: no difference to mark, even with zero spread

    md = format_table_md(table, AblationConfig(repeats=3), "train", "val")
    ours = md.split("NOT our numbers")[0]
    assert "|mean_cfg − mean_BM| > 2 × max(std_cfg, std_BM)" in ours  # the rule, in the caption
    assert "▲/▼: the change is larger than 2 times the seed-to-seed spread" in ours  # what a mark means
    assert _md_cells(ours, "BM+M1")["MOTA"] == "**+5.0** ▲" and _md_cells(ours, "BM+M1")["FN"] == "**+30** ▲"
    assert _md_cells(ours, "BM+M1+M2")["MOTA"] == "+3.0"
    assert _md_cells(ours, "BM+M1+M3")["MOTA"] == "-4.0"
    assert _md_cells(ours, "BM+M1+M3+M4")["MOTA"] == "**-4.5** ▼"
    assert _md_cells(ours, "BM+M1+M2")["IDSW"] == "0"
    # the difference table comes before the paper's section, so `mttjdt ablate` prints it too
    assert "### Difference to BM" in md.split("\n## ")[0]


def test_marking_rule_boundary_and_one_seed():
    def table(mean, std):
        t = pd.DataFrame({"repeats": [3, 3], "MOTA": [12.0, mean], "MOTA_std": [2.0, std]}, index=["BM", "BM+M1"])
        t.index.name = "config"
        return t

    assert not ablate.differences_to_reference(table(16.0, 1.0)).loc["BM+M1", "MOTA_marked"]  # exactly 2 x 2.0
    assert ablate.differences_to_reference(table(16.5, 1.0)).loc["BM+M1", "MOTA_marked"]
    assert ablate.differences_to_reference(table(7.0, 2.4)).loc["BM+M1", "MOTA_marked"]  # |-5.0| > 2 x 2.4
    assert not ablate.differences_to_reference(table(7.0, 2.5)).loc["BM+M1", "MOTA_marked"]  # the larger std counts
    one = summarize_runs(_hand_made_runs().query("repeat == 0"), PAPER_CONFIGS)
    d = ablate.differences_to_reference(one)
    assert d["MOTA"].notna().all() and not d.filter(like="_marked").any().any()
    md = format_table_md(one, AblationConfig(), "train", "val")
    assert "▲ |" not in md and "▼ |" not in md
    assert ablate.differences_to_reference(one.drop(index="BM")) is None
    assert "Difference to BM" not in format_table_md(one.drop(index="BM"), AblationConfig(configs=PAPER_CONFIGS[1:]))


# ---------------------------------------------------------------------------------------------------------------
# --backbone-weights: an mttjdt checkpoint / packaged model as every configuration's backbone
# ---------------------------------------------------------------------------------------------------------------


def _save_source_model(path: Path, backbone_width: int, seed: int) -> dict:
    """A small mttjdt checkpoint (random weights) with the given backbone width; returns its state dict."""
    import torch

    from mttjdt.model.checkpoint_file import save_checkpoint
    from mttjdt.model.config import ModelConfig
    from mttjdt.model.detector import build_model

    cfg = ModelConfig(backbone_width=backbone_width, fpn_channels=16, head_convs=1)
    torch.manual_seed(seed)
    model = build_model(cfg)
    save_checkpoint(path, model, cfg)
    return {k: v.clone() for k, v in model.state_dict().items()}


def _model_manifests(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / "models").glob("*/stage.json"))]


def test_backbone_checkpoint_sets_every_width_and_its_identity_is_fingerprinted(tmp_path):
    train, val = _fake_split(tmp_path / "train"), _fake_split(tmp_path / "val")
    _save_source_model(tmp_path / "a.pt", backbone_width=8, seed=0)
    _save_source_model(tmp_path / "b.pt", backbone_width=8, seed=1)  # same architecture, other weights
    out = tmp_path / "out"
    cfg = AblationConfig(configs=("BM", "BM+M1"), budget=Budget(steps=5), tracker_ablation=False, plots=False,
                         backbone_weights=str(tmp_path / "a.pt"))
    first = FakeStages()  # its base model has the default width 64
    run_ablation(cfg, train, val, out, stages=first, progress=False)
    assert first.calls["train"] == 2
    manifests = _model_manifests(out)
    assert [m["model_cfg"]["backbone_width"] for m in manifests] == [8, 8]
    from mttjdt.model.zoo import sha256_file

    assert {m["backbone_weights"]["sha256"] for m in manifests} == {sha256_file(tmp_path / "a.pt")}
    assert {m["backbone_weights"]["kind"] for m in manifests} == {"mttjdt"}
    md = (out / "table.md").read_text()
    assert f"backbone started from `{tmp_path / 'a.pt'}` (mttjdt checkpoint, backbone_width 8" in md

    same = FakeStages()
    run_ablation(cfg, train, val, out, stages=same, progress=False)
    assert same.calls["train"] == 0
    other = FakeStages()  # other backbone weights: new models beside the old ones
    run_ablation(dataclasses.replace(cfg, backbone_weights=str(tmp_path / "b.pt")), train, val, out, stages=other,
                 progress=False)
    assert other.calls["train"] == 2 and len(_model_manifests(out)) == 4
    (tmp_path / "c.pt").write_bytes((tmp_path / "b.pt").read_bytes())  # the same content elsewhere: reused
    copy = FakeStages()
    run_ablation(dataclasses.replace(cfg, backbone_weights=str(tmp_path / "c.pt")), train, val, out, stages=copy,
                 progress=False)
    assert copy.calls["train"] == 0
    _save_source_model(tmp_path / "a.pt", backbone_width=8, seed=2)  # the same name, changed content: retrains
    changed = FakeStages()
    run_ablation(cfg, train, val, out, stages=changed, progress=False)
    assert changed.calls["train"] == 2 and len(_model_manifests(out)) == 6
    none = FakeStages()
    run_ablation(dataclasses.replace(cfg, backbone_weights=None), train, val, out, stages=none, progress=False)
    assert none.calls["train"] == 2 and sum(m["backbone_weights"] is None for m in _model_manifests(out)) == 2


def test_backbone_weights_that_cannot_fit_fail_before_any_training(tmp_path):
    import torch

    from mttjdt.model.backbone import ResNet18

    train, val = _fake_split(tmp_path / "train"), _fake_split(tmp_path / "val")
    _save_source_model(tmp_path / "a.pt", backbone_width=8, seed=0)
    cfg = AblationConfig(configs=("BM",), budget=Budget(steps=5), tracker_ablation=False, plots=False,
                         backbone_weights=str(tmp_path / "a.pt"), model_overrides=("backbone_width=16",))
    stages = FakeStages()
    with pytest.raises(InputError, match="model.backbone_width=16 is set.*backbone_width 8"):
        run_ablation(cfg, train, val, tmp_path / "out", stages=stages, progress=False)
    torch.save(ResNet18(8).state_dict(), tmp_path / "narrow-torchvision.pth")  # a torchvision file fits width 64
    cfg = dataclasses.replace(cfg, backbone_weights=str(tmp_path / "narrow-torchvision.pth"), model_overrides=())
    with pytest.raises(InputError, match="torchvision resnet18"):
        run_ablation(cfg, train, val, tmp_path / "out", stages=stages, progress=False)
    with pytest.raises(InputError, match="neither a weights file nor a packaged model"):
        run_ablation(dataclasses.replace(cfg, backbone_weights="no-such-model"), train, val, tmp_path / "out",
                     stages=stages, progress=False)
    assert stages.calls["train"] == 0


def test_ablate_cli_backbone_weights_from_a_packaged_model_end_to_end(tiny_data, tmp_path, monkeypatch, capsys):
    """``mttjdt ablate --backbone-weights NAME``: every configuration takes the packaged model's backbone width and
    its backbone starts from the packaged tensors (float16 in the package); the rest trains for the budget."""
    import torch

    from mttjdt.cli import main
    from mttjdt.train.package import package_model
    from mttjdt.model import detector, zoo

    train, val = tiny_data
    width = 16  # not the base config's width nor TINY_MODEL's: it must come from the checkpoint
    src = _save_source_model(tmp_path / "src.pt", backbone_width=width, seed=3)
    package_model(tmp_path / "src.pt", "tiny-pkg", {"note": "test"}, out_dir=tmp_path / "weights")
    monkeypatch.setattr(zoo, "WEIGHTS_DIR", tmp_path / "weights")
    started = []  # the backbone of every model built with backbone weights, right after building

    def spy(cfg=None, backbone_weights=None):
        model = build(cfg, backbone_weights=backbone_weights)
        if backbone_weights is not None:
            started.append((cfg, {k: v.clone() for k, v in model.backbone.state_dict().items()}))
        return model

    build = detector.build_model
    monkeypatch.setattr(detector, "build_model", spy)
    sets = [a for o in TINY_MODEL if not o.startswith("backbone_width") for a in ("--set", f"model.{o}")]
    sets += [a for o in TINY_TRAIN for a in ("--set", f"train.{o}")]
    out = tmp_path / "out"
    argv = ["ablate", "--train", str(train), "--val", str(val), "--out", str(out), "--configs", "BM,BM+M1",
            "--budget", "2", "--repeats", "1", "--no-tracker-ablation", "--backbone-weights", "tiny-pkg",
            "--threads", "1", "--no-progress", *sets]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "trained 2 model(s)" in printed and "backbone started from `tiny-pkg`" in printed
    assert len(started) == 2 and {c.get_point for c, _ in started} == {False, True}
    for cfg, sd in started:
        assert cfg.backbone_width == width
        for k, v in sd.items():
            want = src[f"backbone.{k}"]
            assert torch.equal(v, want.half().float() if want.is_floating_point() else want), k
    for m in _model_manifests(out):
        assert m["model_cfg"]["backbone_width"] == width and m["status"] == "done"
        assert m["backbone_weights"]["spec"] == "tiny-pkg"
        assert Path(m["backbone_weights"]["path"]) == (tmp_path / "weights" / "tiny-pkg.pt").resolve()
    csv = pd.read_csv(out / "table.csv", index_col=0)
    assert list(csv.index) == ["BM", "BM+M1"] and np.isfinite(csv["MOTA"]).all()


def test_ablate_cli_repeats_default_is_three():
    from mttjdt.cli import build_parser

    args = build_parser().parse_args(["ablate", "--out", "o"])
    assert args.repeats == 3

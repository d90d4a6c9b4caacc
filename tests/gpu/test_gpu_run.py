"""The GPU run (scripts/gpu_run.sh, mttjdt.gpu.run, mttjdt.gpu.speed) and train.py's device
handling, tested on the CPU: imports without the packages the GPU machine lacks, the pieces, and the whole script at
tiny sizes."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "model"))
from tiny_split import make_tiny_split  # noqa: E402

from mttjdt.gpu import run as gr  # noqa: E402
from mttjdt.gpu import speed as gs  # noqa: E402
from mttjdt.train.config import load_train_config
from mttjdt.train.loop import train  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TINY = ["model.backbone_width=8", "model.fpn_channels=16", "model.head_convs=1", "num_threads=1",
        "pairs.augment.output_size=64", "log_every=1"]

#: A sitecustomize that hides the packages the GPU machine lacks from every process started with it: each finder of
#: sys.meta_path is wrapped so that it does not find them (find_spec None, import -> ModuleNotFoundError), exactly as
#: when they are not installed (torch probes optional packages with importlib.util.find_spec).
BLOCKER = f"""
import sys
_BLOCKED = {set(gr.BLOCKED_MODULES)!r}

class _Hide:
    def __init__(self, inner):
        self._inner = inner

    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in _BLOCKED:
            return None
        find = getattr(self._inner, "find_spec", None)
        return find(name, path, target) if find is not None else None

    def __getattr__(self, attr):
        return getattr(self._inner, attr)

sys.meta_path[:] = [_Hide(f) for f in sys.meta_path]
"""


def _blocked_env(tmp_path: Path) -> dict:
    d = tmp_path / "blocker"
    d.mkdir(exist_ok=True)
    (d / "sitecustomize.py").write_text(BLOCKER)
    env = dict(os.environ)
    rest = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join([str(d), str(ROOT)] + rest)
    return env


def test_run_imports_nothing_the_gpu_machine_lacks(tmp_path):
    code = (
        "import sys\n"
        "import mttjdt.gpu.run as g\n"
        "mods = g.check_imports()\n"
        "bad = sorted(m for m in sys.modules if m.partition('.')[0] in g.BLOCKED_MODULES)\n"
        "print(len(mods), g.ensure_image_size_reader().split(' ')[0], bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_blocked_env(tmp_path))
    assert out.returncode == 0, out.stderr[-2000:]
    n, reader, bad = out.stdout.split(" ", 2)
    assert int(n) == len(gr.REQUIRED_MODULES)
    assert reader == "header"  # Pillow blocked: the header reader stands in
    assert bad.strip() == "[]"


def test_blocker_really_blocks(tmp_path):
    out = subprocess.run([sys.executable, "-c", "import motmetrics"], capture_output=True, text=True,
                         env=_blocked_env(tmp_path))
    assert out.returncode != 0 and "No module named 'motmetrics'" in out.stderr


def test_header_image_size_matches_pillow(tmp_path):
    import cv2

    from mttjdt.data.visdrone import image_size

    img = np.zeros((37, 53, 3), np.uint8)
    for ext in ("jpg", "png"):
        p = tmp_path / f"x.{ext}"
        cv2.imwrite(str(p), img)
        assert gr.header_image_size(p) == image_size(p) == (53, 37)
    split = make_tiny_split(tmp_path / "s", n_frames=2, width=160, height=96)
    for p in sorted(split.glob("sequences/*/*.jpg")):
        assert gr.header_image_size(p) == (160, 96)


def test_budget_workers_and_train_config():
    cfg = gr.GpuRunConfig()
    assert sum((cfg.synth_share, cfg.train_share, cfg.eval_share, cfg.speed_share)) <= 1.0
    assert gr.pick_workers(cfg, 16, None) == 13
    assert gr.pick_workers(cfg, 64, None) == cfg.max_workers
    assert gr.pick_workers(cfg, 2, None) == 0
    assert gr.pick_workers(cfg, 16, 64 * 2**20) == 0  # a 64 MiB /dev/shm holds no worker's batches
    tc = gr.train_config_for(cfg, on_gpu=True, workers=12, budget_s=300.0)
    assert tc.batch_size == 32 and tc.pairs.augment.output_size == 384 and tc.channels_last and tc.precision == "auto"
    assert tc.lr == pytest.approx(2e-3)  # 1e-3 * sqrt(32 / 4) = 2.8e-3, capped
    assert tc.ema_decay == 0.999 and tc.time_budget_s == 300.0 and tc.num_workers == 12
    assert tc.model == load_train_config("cpu").model
    ft = gr.train_config_for(cfg, on_gpu=False, workers=0, budget_s=10.0, finetune=True)
    assert ft.lr == pytest.approx(1e-3) and not ft.channels_last
    with pytest.raises(ValueError):
        gr.GpuRunConfig(train_share=0.9)


def test_starting_point_uses_the_default_packaged_model(tmp_path):
    from mttjdt.train.package import package_model
    from mttjdt.model import ModelConfig, build_model, save_checkpoint

    assert gr.starting_point(True, tmp_path / "none")["init_weights"] is None
    mcfg = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)
    save_checkpoint(tmp_path / "m.pt", build_model(mcfg), mcfg)
    package_model(tmp_path / "m.pt", "tiny", out_dir=tmp_path / "w", default=True)
    start = gr.starting_point(True, tmp_path / "w")
    assert start["packaged_model"] == "tiny" and start["model_config"] == mcfg
    assert gr.starting_point(False, tmp_path / "w")["init_weights"] is None


@pytest.fixture(scope="module")
def split(tmp_path_factory):
    return make_tiny_split(tmp_path_factory.mktemp("d") / "train", n_seq=2, n_frames=4, ignored=True)


def test_collate_assigns_the_same_targets_as_the_loop(split):
    from mttjdt.data.pairs import PairDataset, collate_pairs
    from mttjdt.train.loop import _PairCollate, _targets_for_batch
    from mttjdt.model.detector import compute_locations

    cfg = load_train_config("cpu", TINY)
    ds = PairDataset(split, cfg.pairs, seed=0)
    items = [ds[(0, i)] for i in range(3)]
    batch = _PairCollate(cfg, with_targets=True)(items)
    plain = collate_pairs(items, cfg.model.size_divisor)
    assert "targets" not in _PairCollate(cfg, with_targets=False)(items)
    assert torch.equal(batch["images"], plain["images"])
    assert not {"boxes_xyxy", "present", "classes", "ids", "ignored_xyxy"} & set(batch)  # consumed by the targets
    pts, strd = compute_locations(cfg.model, tuple(plain["images"].shape[-2:]))
    ref = _targets_for_batch(plain, torch.from_numpy(pts), torch.from_numpy(strd), cfg)
    for k in ref[0]:
        assert torch.equal(batch["targets"][k], torch.stack([t[k] for t in ref])), k


def test_workers_persist_across_epochs_and_train_identically(split, tmp_path):
    states = []
    for nw in (0, 2):
        cfg = load_train_config("cpu", ["max_steps=7", "time_budget_s=0", "batch_size=2", "warmup_steps=2",
                                        f"num_workers={nw}"] + TINY)
        s = train(split, tmp_path / f"w{nw}", cfg, progress_bar=False)
        assert s["epoch"] >= 2  # 3 steps per epoch: the one DataLoader served several epochs
        states.append(torch.load(tmp_path / f"w{nw}" / "model.pt", weights_only=True)["state_dict"])
    assert all(torch.equal(states[0][k], states[1][k]) for k in states[0])


def test_export_of_a_checkpoint_is_its_ema_model(split, tmp_path):
    from mttjdt.model import load_checkpoint

    cfg = load_train_config("cpu", ["max_steps=4", "time_budget_s=0", "batch_size=2", "warmup_steps=2",
                                    "ema_decay=0.9", "checkpoint_every=2"] + TINY)
    train(split, tmp_path / "r", cfg, progress_bar=False)
    res = gr.export_checkpoint_model(tmp_path / "r" / "last.pt", tmp_path / "exported.pt")
    assert res["step"] == 4 and res["ema"] and len(res["history"]) == 4
    exported, mcfg, extra = load_checkpoint(tmp_path / "exported.pt")
    final, _, _ = load_checkpoint(tmp_path / "r" / "model.pt")  # the EMA weights train() saved at the end
    assert mcfg == cfg.model and extra["ema"] is True
    fs = final.state_dict()
    assert all(torch.equal(v, fs[k]) for k, v in exported.state_dict().items())


def test_stream_net_equals_the_model_on_preprocessed_frames():
    from mttjdt.model import ModelConfig, build_model, preprocess_frame

    torch.manual_seed(0)
    mcfg = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)
    model = build_model(mcfg).eval()
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (70, 100, 3), dtype=np.uint8) for _ in range(3)]  # not multiples of 32: padded
    net = gs.build_stream(model, torch.device("cpu"), (70, 100), gs.VARIANTS[0])
    outs = [{k: v.copy() for k, v in net.step(f).items()} for f in frames]
    with torch.no_grad():
        feats = [model.extract(preprocess_frame(f, mcfg)[0]) for f in frames]
        ref = [model.head(feats[0], feats[0])] + [model.head(feats[i - 1], feats[i]) for i in (1, 2)]
    for o, r in zip(outs, ref):
        for k, v in r.items():
            np.testing.assert_allclose(o[k], v[0].numpy(), rtol=1e-5, atol=1e-5)
    timing = gs.time_network(net, frames, warmup=1, timed=2)
    assert timing["frames"] == 2 and timing["fps"] > 0
    assert gs.score_difference(net, gs.pair_output(net, frames), frames) == 0.0


@pytest.mark.slow
def test_a_failed_training_attempt_is_resumed_by_the_next(split, tmp_path):
    import dataclasses
    import time

    # a total cap well above what the failing first attempt can use before it is killed (its steps, with
    # spawned workers on a loaded machine, took over 2 s of a 3 s cap in CI), so the second attempt always runs
    cfg = dataclasses.replace(gr.smoke_config(), fail_attempt="primary", max_train_s=12.0)
    out = tmp_path / "out"
    out.mkdir()
    rec = gr.RunRecord(out / "gpu_run.json", {"t0": time.time()})
    info = rec.data.setdefault("training", {})
    model = gr.train_phase(cfg, rec, split, tmp_path / "work", out, time.time() + 90, {}, info)
    first, second = info["attempts"][:2]
    assert first["name"] == "primary" and first["stage"] == "failed" and "injected" in first["error"]
    assert second["name"] == "no-workers" and second["resume"] and second["stage"] == "done"
    assert "num_workers=0" in second["resume_overrides"]
    assert model is not None and (out / "model.pt").is_file() and info["result"]["attempt"] == "no-workers"
    assert info["result"]["steps"] > cfg.calib_steps  # went on from the first attempt's checkpoint


@pytest.mark.slow
def test_cpu_smoke_of_the_whole_script(tmp_path):
    out, work = tmp_path / "out", tmp_path / "work"
    env = _blocked_env(tmp_path)
    env["MTTJDT_PYTHON"] = sys.executable
    # from the packaged model, scored on a held-out split large enough for its objects (at the smoke's own 256x160
    # a trained and an untrained model both score mAP50 0.0, so the evaluation could not be told from a broken one)
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "gpu_run.sh"), str(out), "2", "--cpu-smoke",
                           "--work-dir", str(work), "--set", "use_packaged=true", "--set", "train_overrides=",
                           "--set", "heldout_width=640", "--set", "heldout_height=384"],
                          capture_output=True, text=True, env=env, timeout=400)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    rec = json.loads((out / "gpu_run.json").read_text())
    assert rec["status"] == "complete", json.dumps(rec["phases"], indent=1)[:3000]
    assert rec["environment"]["image_size_reader"].startswith("header")
    assert rec["data"]["train"]["sequences"] == 2 and rec["data"]["train"]["seeds"] == [1000]
    assert rec["training"]["result"]["steps"] > 0
    det = rec["evaluation"]["detection"]
    # the recorded mAP50 is the held-out split's: the same split made again from its recorded settings (synthesis
    # is deterministic) and the exported model scored here give the same number
    from mttjdt.data.synth import SynthConfig, generate_split
    from mttjdt.train.detection_eval import evaluate_detections
    from mttjdt.model import load_checkpoint

    h = rec["data"]["heldout"]
    again = tmp_path / "heldout_again"
    generate_split(again, SynthConfig(num_sequences=h["sequences"], num_frames=h["frames"], width=h["size"][0],
                                      height=h["size"][1], split_name=h["split_name"]), seed=h["seed"], progress=False)
    rescored = evaluate_detections(load_checkpoint(out / "model.pt")[0], again,
                                   max_frames_per_sequence=rec["settings"]["eval_frames"])
    assert 0.0 <= det["mAP50"] <= 1.0 and det["mAP50"] == pytest.approx(rescored["ap50"], abs=1e-9)
    assert det["recall"] == pytest.approx(rescored["recall"], abs=1e-9)
    # the trained model finds objects and the same network untrained finds none. No absolute floor: the training is
    # time-budgeted, so its steps vary with the machine, and the smoke's few steps at the GPU run's fine-tuning rate
    # move the packaged weights away from their 0.38 on this split (mAP50 0.077-0.104 over three runs on the first
    # machines; 0.026-0.035 over four on the AVX-512 BF16 AMD, whose 4 s reach 22-25 steps)
    import torch

    from mttjdt.model import build_model

    _, trained_cfg, _ = load_checkpoint(out / "model.pt")
    torch.manual_seed(0)
    untrained = evaluate_detections(build_model(trained_cfg).eval(), again,
                                    max_frames_per_sequence=rec["settings"]["eval_frames"])
    assert det["mAP50"] > 0 and det["recall"] > 0
    assert untrained["ap50"] < 0.01 and det["mAP50"] > 10 * untrained["ap50"]
    assert det["recall"] > 5 * untrained["recall"]
    assert "MOTA" in rec["evaluation"]["tracking"]["overall"]
    sp = rec["speed"]
    assert sp["variants"]["fp32"]["fps"] > 0 and sp["variants"]["bf16-channels_last-cudagraph"]["skipped"]
    assert sp["end_to_end"]["fp32"]["fps"] > 0 and sp["paper_anchor"]["fps"] == 77.0
    assert rec["summary"]["best_network_fps"] > 0
    from mttjdt.model.zoo import list_models

    for c in list_models():  # every packaged model (the fast one too) timed beside the run's own
        assert sp["variants"][f"packaged/{c['name']}/fp32"]["fps"] > 0
        assert sp["packaged_models"][c["name"]]["end_to_end"]["fps"] > 0
        assert rec["summary"]["packaged_models_end_to_end_fps"][c["name"]] > 0
    assert not any(k.startswith("packaged/") for k in rec["summary"]["network_fps"])
    files = sorted(p.name for p in out.iterdir())
    assert files == ["gpu_run.json", "gpu_run.log", "gpu_run_fp16.json", "gpu_run_fp16.pt", "model.pt",
                     "train_log.jsonl"]
    assert all((out / f).stat().st_size < 16 * 2**20 for f in files)
    from mttjdt.model import load_checkpoint

    from mttjdt.model.zoo import default_model_name, resolve_weights

    _, mcfg, extra = load_checkpoint(out / "model.pt")
    _, packaged_cfg, _ = load_checkpoint(resolve_weights(default_model_name()))
    assert extra["ema"] is True and mcfg.backbone_width == packaged_cfg.backbone_width  # it started from the package
    card = json.loads((out / "gpu_run_fp16.json").read_text())
    assert card["scores"]["detection"]["mAP50"] == det["mAP50"]
    assert rec["elapsed_s"] < 120

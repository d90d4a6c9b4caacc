"""Training: overfitting one pair, exact resume after an interruption or a kill, DDP with torchrun on CPU."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "model"))
from tiny_split import make_tiny_split  # noqa: E402

from mttjdt.train.state import load_training_state  # noqa: E402
from mttjdt.train.config import TrainConfig, load_train_config, lr_at, named_config
from mttjdt.train.detection_eval import evaluate_detections
from mttjdt.train.loop import train  # noqa: E402
from mttjdt.errors import InputError  # noqa: E402
from mttjdt.model import build_model, load_checkpoint  # noqa: E402

TINY = ["model.backbone_width=8", "model.fpn_channels=16", "model.head_convs=1", "num_threads=1",
        "pairs.augment.output_size=64", "log_every=1"]


@pytest.fixture(scope="module")
def split(tmp_path_factory):
    return make_tiny_split(tmp_path_factory.mktemp("d") / "train", n_seq=2, n_frames=6, ignored=True)


def test_named_configs():
    paper, cpu = named_config("paper"), named_config("cpu")
    assert paper.lr == 5e-5 and paper.epochs == 50 and paper.step_milestones == (10, 20, 30, 40)
    assert paper.pairs.max_frame_gap == 3 and paper.pairs.augment.crop_fraction == (0.3, 0.9)
    assert paper.pairs.augment.scale_range == (0.5, 1.2)
    assert cpu.optimizer == "adamw" and cpu.precision == "auto" and cpu.schedule == "cosine" and cpu.time_budget_s > 0
    with pytest.raises(InputError):
        named_config("nope")
    with pytest.raises(InputError):
        load_train_config("cpu", ["loss.nope=1"])
    # paper step decay: x gamma after epochs 10, 20, ...
    assert lr_at(paper, 10 * 7, steps_per_epoch=7) == pytest.approx(5e-5 * 0.5)
    assert lr_at(paper, 45 * 7, steps_per_epoch=7) == pytest.approx(5e-5 * 0.5**4)
    c = load_train_config("cpu", ["max_steps=100", "time_budget_s=0", "warmup_steps=10"])
    assert lr_at(c, 0, 1) == pytest.approx(c.lr * c.warmup_start_factor)
    assert lr_at(c, 100, 1) == pytest.approx(c.lr * c.min_lr_ratio)


def test_overfit_one_pair(tmp_path):
    """A few hundred steps on one pair: loss falls and decoded detections match GT (IoU > 0.5, right class)."""
    one = make_tiny_split(tmp_path / "one", n_seq=1, n_frames=2, n_obj=3, width=128, height=96)
    cfg = load_train_config("cpu", [
        "max_steps=200", "time_budget_s=0", "model.backbone_width=16", "model.fpn_channels=32", "batch_size=1",
        "pairs.augment.enabled=false", "checkpoint_every=1000", "warmup_steps=20", "lr=3e-3", "weight_decay=0",
        "num_threads=1", "log_every=10"])
    train(one, tmp_path / "run", cfg, progress_bar=False)
    hist = [json.loads(line) for line in (tmp_path / "run" / "log.jsonl").read_text().splitlines()]
    assert hist[-1]["loss"] < 0.2 * hist[0]["loss"]
    model, _, _ = load_checkpoint(tmp_path / "run" / "model.pt")
    m = evaluate_detections(model, one, iou_threshold=0.5, score_threshold=0.5)
    assert m["num_gt"] == 3
    assert m["precision"] == 1.0 and m["recall"] == 1.0 and m["ap50"] == 1.0  # class-aware matching
    assert m["pair_link_acc"] == 1.0  # the t-1 boxes land on the same objects in frame t-1


def _params(path):
    _, sd, _ = load_training_state(path)
    return sd


def test_resume_after_interruption_is_exact(split, tmp_path):
    cfg = load_train_config("cpu", ["max_steps=8", "time_budget_s=0"] + TINY + ["checkpoint_every=3", "batch_size=2", "warmup_steps=2"])
    train(split, tmp_path / "full", cfg, progress_bar=False)
    s = train(split, tmp_path / "cut", cfg, progress_bar=False, stop_after_steps=5)  # "dies" at 5, checkpoint at 3
    assert s["interrupted"] and load_training_state(tmp_path / "cut" / "last.pt")[0]["step"] == 3
    train(split, tmp_path / "cut", None, resume=True, progress_bar=False)
    a, b = _params(tmp_path / "full" / "last.pt"), _params(tmp_path / "cut" / "last.pt")
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    sa, sb = load_training_state(tmp_path / "full" / "last.pt")[0], load_training_state(tmp_path / "cut" / "last.pt")[0]
    assert sa["step"] == sb["step"] == 8 and sa["epoch"] == sb["epoch"] and sa["batch_in_epoch"] == sb["batch_in_epoch"]


def test_train_gives_back_the_thread_count(split, tmp_path):
    """Training on 1 thread (TINY's num_threads=1) must not leave the process on 1 thread: the demo's tracking stage
    after its in-process fine-tuning ran at half speed when it did."""
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        cfg = load_train_config("cpu", ["max_steps=1", "time_budget_s=0"] + TINY)
        assert cfg.num_threads == 1
        s = train(split, tmp_path / "run", cfg, progress_bar=False)
        assert s["num_threads"] == 1  # it did train on 1
        assert torch.get_num_threads() == 2
        bad = load_train_config("cpu", ["max_steps=1", "time_budget_s=0"] + TINY)
        with pytest.raises(InputError):  # and when it raises
            train(tmp_path / "no-such-split", tmp_path / "run2", bad, progress_bar=False)
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize("slow_many, expected", [
    ((True, True, True), 1),    # 2 threads no faster in every probe: 1
    ((True, False, True), 2),   # one probe in which 2 threads win is enough for all cores
    ((False,), 2),
])
def test_pick_num_threads_needs_every_verdict_for_one_thread(monkeypatch, slow_many, expected):
    """A fake matmul that costs 1 unit on 1 thread and 0.5 (fast) or 1 (slow, contended) on 2, verdict by verdict."""
    import mttjdt.train.loop as loop

    clock = [0.0]
    verdict = [-1]
    monkeypatch.setattr(loop.time, "perf_counter", lambda: clock[0])

    def fake_mm(a, b):
        k = torch.get_num_threads()
        if k == 1 and fake_mm.last != 1:
            verdict[0] += 1  # each verdict starts with its 1-thread probe
        fake_mm.last = k
        slow = slow_many[min(verdict[0], len(slow_many) - 1)]
        clock[0] += 1.0 if k == 1 or slow else 0.5

    fake_mm.last = None
    monkeypatch.setattr(torch, "mm", fake_mm)
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert loop.pick_num_threads(max_threads=2, size=4, verdicts=3) == expected
        assert torch.get_num_threads() == 2  # left as found
    finally:
        torch.set_num_threads(before)
    assert loop.pick_num_threads(max_threads=1) == 1


def _cli(*args):
    return [sys.executable, "-m", "mttjdt", "train", *args]


def test_kill_then_resume_matches_uninterrupted(split, tmp_path):
    sets = [a for s in ["max_steps=30", "time_budget_s=0"] + TINY + ["checkpoint_every=4", "batch_size=2"] for a in ("--set", s)]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    full = subprocess.run(_cli("--data", str(split), "--out", str(tmp_path / "full"), "--no-progress", *sets),
                          env=env, capture_output=True, text=True, timeout=300)
    assert full.returncode == 0, full.stderr
    proc = subprocess.Popen(_cli("--data", str(split), "--out", str(tmp_path / "kill"), "--no-progress", *sets),
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    last = tmp_path / "kill" / "last.pt"
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None:
        if last.is_file():
            try:
                if load_training_state(last)[0]["step"] >= 8:
                    break
            except InputError:
                pass
        time.sleep(0.05)
    if proc.poll() is not None:
        pytest.skip("training finished before it could be killed (machine too fast for this test)")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_at = load_training_state(last)[0]["step"]
    assert 8 <= killed_at < 30
    res = subprocess.run(_cli("--data", str(split), "--out", str(tmp_path / "kill"), "--resume", "--no-progress"),
                         env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    a, b = _params(tmp_path / "full" / "last.pt"), _params(last)
    for k in a:
        assert torch.equal(a[k], b[k]), k


def test_torchrun_two_cpu_processes(split, tmp_path):
    sets = [a for s in ["max_steps=3", "time_budget_s=0"] + TINY + ["checkpoint_every=2", "batch_size=1"] for a in ("--set", s)]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", "29533",
           "-m", "mttjdt", "train", "--data", str(split), "--out", str(tmp_path / "ddp"), "--no-progress", *sets]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    st = load_training_state(tmp_path / "ddp" / "last.pt")[0]
    assert st["step"] == 3 and st["world_size"] == 2
    model, _, _ = load_checkpoint(tmp_path / "ddp" / "model.pt")
    assert all(torch.isfinite(p).all() for p in model.parameters())
    # the two ranks trained on different batches and still end with identical weights: gradients were averaged
    sync = json.loads((tmp_path / "ddp" / "ddp.json").read_text())
    assert sync["ranks_in_sync"] is True and len(sync["rank_weight_sums"]) == 2
    assert sync["rank_weight_sums"][0] == sync["rank_weight_sums"][1]
    saved = sum(float(p.double().sum()) for p in model.parameters())
    assert saved == pytest.approx(sync["rank_weight_sums"][0], rel=1e-9)  # what rank 0 saved
    torch.manual_seed(0)  # and training moved the weights away from the shared initialisation
    init = build_model(model.cfg)
    assert not all(torch.equal(a, b) for a, b in zip(init.state_dict().values(), model.state_dict().values()))


def test_cli_errors(split, tmp_path):
    from mttjdt.cli import main

    assert main(["train", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "o"), "--set", "max_steps=1"]) == 2
    assert main(["train", "--data", str(split), "--out", str(tmp_path / "o"), "--config", "nonesuch"]) == 2
    (tmp_path / "bad.json").write_text('{"lr": "fast"}')
    assert main(["train", "--data", str(split), "--out", str(tmp_path / "o"), "--config", str(tmp_path / "bad.json")]) == 2
    assert main(["train", "--data", str(split), "--out", str(tmp_path / "o"), "--backbone-weights",
                 str(tmp_path / "none.pth"), "--set", "max_steps=1"]) == 2


def test_config_file_roundtrip(split, tmp_path):
    cfg = load_train_config("cpu", ["max_steps=2", "time_budget_s=0"] + TINY + ["batch_size=2"])
    from mttjdt.config import to_dict

    (tmp_path / "c.json").write_text(json.dumps(to_dict(cfg)))
    assert load_train_config(str(tmp_path / "c.json")) == cfg
    assert isinstance(cfg, TrainConfig)


def test_configs_written_before_precision_existed_still_load():
    """Checkpoints and run folders of earlier versions stored ``bf16: true/false``: read as the explicit precision
    they ran with (resuming them keeps it)."""
    from mttjdt.config import to_dict
    from mttjdt.train.config import train_config_from_dict

    old = to_dict(named_config("cpu"))
    del old["precision"]
    assert train_config_from_dict({**old, "bf16": True}).precision == "bf16"
    assert train_config_from_dict({**old, "bf16": False}).precision == "fp32"
    assert train_config_from_dict(to_dict(named_config("cpu"))) == named_config("cpu")
    with pytest.raises(InputError, match="precision"):
        train_config_from_dict({**old, "precision": "fp16"})

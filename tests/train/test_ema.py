"""Weight EMA: the update rule against a hand computation, resume continuity, model.pt holds the average."""

import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "model"))
from tiny_split import make_tiny_split  # noqa: E402

from mttjdt.train.state import load_training_state  # noqa: E402
from mttjdt.train.ema import ModelEMA, ema_decay_at  # noqa: E402
from mttjdt.train.config import load_train_config
from mttjdt.train.loop import train  # noqa: E402
from mttjdt.errors import InputError  # noqa: E402
from mttjdt.model import load_checkpoint  # noqa: E402

TINY = ["model.backbone_width=8", "model.fpn_channels=16", "model.head_convs=1", "num_threads=1",
        "pairs.augment.output_size=64", "log_every=1"]


def test_update_rule_by_hand():
    lin = torch.nn.Linear(2, 1, bias=False)
    with torch.no_grad():
        lin.weight.fill_(1.0)
    ema = ModelEMA(lin, decay=0.9)
    assert ema_decay_at(0.9, 0) == pytest.approx(0.1)  # (1 + 0) / (10 + 0) < 0.9
    assert ema_decay_at(0.9, 1000) == 0.9
    with torch.no_grad():
        lin.weight.fill_(3.0)
    ema.update(lin)  # d = 0.1: 0.1 * 1 + 0.9 * 3 = 2.8
    assert torch.allclose(ema.state["weight"], torch.full((1, 2), 2.8))
    ema.update(lin)  # d = 2/11: (2/11) * 2.8 + (9/11) * 3
    assert torch.allclose(ema.state["weight"], torch.full((1, 2), 2 / 11 * 2.8 + 9 / 11 * 3.0))
    with pytest.raises(ValueError):
        ModelEMA(lin, decay=1.0)


def test_integer_buffers_are_copied():
    bn = torch.nn.BatchNorm1d(3)
    ema = ModelEMA(bn, decay=0.5)
    bn.train()
    bn(torch.randn(8, 3))
    ema.update(bn)
    assert int(ema.state["num_batches_tracked"]) == 1
    assert ema.state["num_batches_tracked"].dtype == torch.int64


@pytest.fixture(scope="module")
def split(tmp_path_factory):
    return make_tiny_split(tmp_path_factory.mktemp("d") / "train", n_seq=2, n_frames=6, ignored=True)


def test_train_with_ema_writes_average_and_raw_and_resumes_exactly(split, tmp_path):
    cfg = load_train_config("cpu", ["max_steps=6", "time_budget_s=0", "ema_decay=0.9", "checkpoint_every=2",
                                    "batch_size=2", "warmup_steps=2"] + TINY)
    train(split, tmp_path / "full", cfg, progress_bar=False)
    avg, _, extra = load_checkpoint(tmp_path / "full" / "model.pt")
    raw, _, extra_raw = load_checkpoint(tmp_path / "full" / "model_raw.pt")
    assert extra["ema"] is True and extra_raw["ema"] is False
    differs = [k for k, v in avg.state_dict().items() if v.is_floating_point() and not torch.equal(v, raw.state_dict()[k])]
    assert differs  # the average is not the last weights
    state = load_training_state(tmp_path / "full" / "last.pt")[0]
    assert state["ema"]["updates"] == 6
    for k, v in avg.state_dict().items():
        assert torch.allclose(v.float(), state["ema"]["weights"][k].float()), k
    # interrupted at 5 (checkpoint at 4), resumed: the same average as the uninterrupted run
    train(split, tmp_path / "cut", cfg, progress_bar=False, stop_after_steps=5)
    train(split, tmp_path / "cut", None, resume=True, progress_bar=False)
    avg2, _, _ = load_checkpoint(tmp_path / "cut" / "model.pt")
    for k, v in avg.state_dict().items():
        assert torch.equal(v, avg2.state_dict()[k]), k


def test_init_weights_starts_from_a_checkpoint_with_a_fresh_schedule(split, tmp_path):
    cfg = load_train_config("cpu", ["max_steps=2", "time_budget_s=0", "batch_size=2"] + TINY)
    train(split, tmp_path / "a", cfg, progress_bar=False)
    start, _, _ = load_checkpoint(tmp_path / "a" / "model.pt")
    # zero steps of fine-tuning is not allowed; one step at a tiny lr stays next to the start and is a fresh run
    ft = load_train_config("cpu", ["max_steps=1", "time_budget_s=0", "batch_size=2", "lr=1e-9", "warmup_steps=0",
                                   "seed=5"] + TINY)
    train(split, tmp_path / "b", ft, progress_bar=False, init_weights=tmp_path / "a" / "model.pt")
    st = load_training_state(tmp_path / "b" / "last.pt")[0]
    assert st["step"] == 1 and st["init_weights"] == str(tmp_path / "a" / "model.pt")
    got, _, _ = load_checkpoint(tmp_path / "b" / "model.pt")
    for k, v in start.state_dict().items():
        if v.is_floating_point() and "running" not in k:
            assert torch.allclose(v, got.state_dict()[k], atol=1e-5), k
    # another architecture: one error naming the differing field
    other = load_train_config("cpu", ["max_steps=1", "time_budget_s=0", "batch_size=2"] + TINY
                              + ["model.fpn_channels=24"])
    with pytest.raises(InputError, match="fpn_channels: checkpoint 16 vs expected 24"):
        train(split, tmp_path / "c", other, progress_bar=False, init_weights=tmp_path / "a" / "model.pt")
    assert not (tmp_path / "c" / "last.pt").exists()


def test_cli_fine_tuning_inherits_the_input_scale_unless_set(split, tmp_path):
    """`mttjdt train --init-weights` keeps the parent's ModelConfig.input_scale; an explicit --set wins."""
    import dataclasses

    from mttjdt.cli import main
    from mttjdt.model import save_checkpoint

    cfg = load_train_config("cpu", TINY).model
    parent = tmp_path / "parent.pt"
    model, _, _ = load_checkpoint(_tiny_checkpoint(split, tmp_path, cfg))
    save_checkpoint(parent, model, dataclasses.replace(cfg, input_scale=1.25))
    sets = [a for s in ["max_steps=1", "time_budget_s=0", "batch_size=2"] + TINY for a in ("--set", s)]
    common = ["train", "--data", str(split), "--init-weights", str(parent), "--no-progress"]
    assert main(common + ["--out", str(tmp_path / "inherit")] + sets) == 0
    assert load_checkpoint(tmp_path / "inherit" / "model.pt")[1].input_scale == 1.25
    assert main(common + ["--out", str(tmp_path / "own")] + sets + ["--set", "model.input_scale=1.0"]) == 0
    assert load_checkpoint(tmp_path / "own" / "model.pt")[1].input_scale == 1.0


def _tiny_checkpoint(split, tmp_path, cfg):
    out = tmp_path / "base"
    train(split, out, load_train_config("cpu", ["max_steps=1", "time_budget_s=0", "batch_size=2"] + TINY),
          progress_bar=False)
    assert load_checkpoint(out / "model.pt")[1] == cfg
    return out / "model.pt"

"""TrainConfig.freeze: what a fine-tune leaves fixed stays bit-identical, and everything else still learns."""

import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "model"))
from tiny_split import make_tiny_split  # noqa: E402

from mttjdt.model import build_model, load_checkpoint, save_checkpoint  # noqa: E402
from mttjdt.model.config import ModelConfig  # noqa: E402
from mttjdt.train.config import TrainConfig, load_train_config  # noqa: E402
from mttjdt.train.freeze import apply_freeze, frozen_modules_to_eval, frozen_parameter_names  # noqa: E402
from mttjdt.train.loop import train  # noqa: E402

TINY = ["model.backbone_width=8", "model.fpn_channels=16", "model.head_convs=1", "num_threads=1",
        "pairs.augment.output_size=64", "max_steps=3", "time_budget_s=0", "batch_size=2", "warmup_steps=0",
        "lr=1e-2", "ema_decay=0"]
SMALL = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)


def _bn_names(model):
    return [n for n, m in model.named_modules() if isinstance(m, torch.nn.BatchNorm2d)]


def test_frozen_parameter_names():
    model = build_model(SMALL)
    assert frozen_parameter_names(model, "none") == []
    bn = frozen_parameter_names(model, "batchnorm")
    # every BatchNorm is the backbone's, and each has a scale and a shift
    assert len(bn) == 2 * len(_bn_names(model)) > 0
    assert all(n.startswith("backbone.") and n.rsplit(".", 1)[1] in ("weight", "bias") for n in bn)
    backbone = frozen_parameter_names(model, "backbone")
    assert set(bn) < set(backbone) == {f"backbone.{n}" for n, _ in model.backbone.named_parameters()}
    assert apply_freeze(model, "backbone") == len(backbone)
    trainable = {n for n, p in model.named_parameters() if p.requires_grad}
    assert trainable and not any(n.startswith("backbone.") for n in trainable)
    with pytest.raises(ValueError, match="freeze must be one of"):
        frozen_parameter_names(model, "head")
    with pytest.raises(ValueError, match="freeze must be"):
        TrainConfig(max_steps=1, freeze="all")


def test_frozen_batchnorm_stays_in_eval_mode():
    model = build_model(SMALL).train()
    frozen_modules_to_eval(model, "batchnorm")
    modes = {n: m.training for n, m in model.named_modules() if n}
    assert not any(modes[n] for n in _bn_names(model))
    assert modes["head"] and modes["fpn"] and modes["backbone"]  # only the BatchNorms left training mode


@pytest.fixture(scope="module")
def start(tmp_path_factory):
    """A tiny split and a checkpoint with non-trivial BatchNorm statistics to fine-tune from."""
    root = tmp_path_factory.mktemp("freeze")
    split = make_tiny_split(root / "train", n_seq=2, n_frames=5)
    torch.manual_seed(0)
    model = build_model(SMALL)
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.5, 0.5)
                m.running_var.uniform_(0.5, 2.0)
    save_checkpoint(root / "init.pt", model, SMALL, {})
    return split, root / "init.pt"


@pytest.mark.parametrize("mode", ["none", "batchnorm", "backbone"])
def test_fine_tune_keeps_what_is_frozen(start, tmp_path, mode):
    split, init = start
    before = load_checkpoint(init)[0].state_dict()
    cfg = load_train_config("cpu", TINY + [f"freeze={mode}"])
    train(split, tmp_path / "run", cfg, progress_bar=False, init_weights=init)
    after = load_checkpoint(tmp_path / "run" / "model.pt")[0].state_dict()
    bn_state = {k for k in before if k.rsplit(".", 1)[0] in set(_bn_names(build_model(SMALL)))}
    backbone_state = {k for k in before if k.startswith("backbone.")}
    changed = {k for k in before if before[k].is_floating_point() and not torch.equal(before[k], after[k])}
    assert any(k.startswith("head.") for k in changed)  # the head learns in every mode
    if mode == "none":
        assert bn_state & changed  # the statistics move with each batch
    elif mode == "batchnorm":
        assert not bn_state & changed
        assert (backbone_state - bn_state) & changed  # the backbone's convolutions still learn
    else:
        assert not backbone_state & changed

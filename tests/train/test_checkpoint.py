"""Training-state checkpoints: round trip, atomic replacement, clear errors."""

import pytest
import torch

from mttjdt.train.state import load_training_state, save_training_state
from mttjdt.errors import InputError
from mttjdt.model import ModelConfig, build_model, load_checkpoint, save_checkpoint

TINY = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)


def test_roundtrip_with_optimizer_and_rng(tmp_path):
    torch.manual_seed(0)
    model = build_model(TINY)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
    model(torch.rand(2, 3, 64, 64), torch.rand(2, 3, 64, 64))["reg"].sum().backward()
    opt.step()
    state = {"step": 7, "epoch": 1, "batch_in_epoch": 2, "elapsed_s": 1.5, "optimizer": opt.state_dict(),
             "torch_rng": torch.get_rng_state(), "history": [{"step": 1, "loss": 2.0}], "train_config": {"lr": 1e-3}}
    p = tmp_path / "last.pt"
    save_training_state(p, model, TINY, state)
    st, sd, mcfg = load_training_state(p)
    assert st["step"] == 7 and st["history"] == [{"step": 1, "loss": 2.0}]
    assert torch.equal(st["torch_rng"], state["torch_rng"])
    opt2 = torch.optim.AdamW(build_model(TINY).parameters(), lr=1e-3)
    opt2.load_state_dict(st["optimizer"])
    assert mcfg["fpn_channels"] == 16
    m2, cfg2, extra = load_checkpoint(p)  # a training checkpoint is also a model checkpoint
    assert cfg2 == TINY and "training_state" in extra
    for k, v in model.state_dict().items():
        assert torch.equal(v, sd[k])


def test_atomic_overwrite_leaves_no_temp_files(tmp_path):
    model = build_model(TINY)
    p = tmp_path / "last.pt"
    for step in range(3):
        save_training_state(p, model, TINY, {"step": step})
    assert load_training_state(p)[0]["step"] == 2
    assert sorted(x.name for x in tmp_path.iterdir()) == ["last.pt"]


def test_final_model_has_no_training_state(tmp_path):
    p = tmp_path / "model.pt"
    save_checkpoint(p, build_model(TINY), TINY)
    with pytest.raises(InputError, match="no training state"):
        load_training_state(p)
    with pytest.raises(InputError, match="not found"):
        load_training_state(tmp_path / "missing.pt")

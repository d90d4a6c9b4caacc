"""Backbone weights from an mttjdt checkpoint or packaged model (``build_model(backbone_weights=...)``, what
``mttjdt train/ablate --backbone-weights`` use): exactly the backbone tensors are copied, nothing else; a width
mismatch or a missing tensor is an InputError that says what to do; packaged names resolve (SHA-256 checked)."""

from __future__ import annotations

import pytest
import torch

from mttjdt.errors import InputError
from mttjdt.model import zoo
from mttjdt.model.backbone import BACKBONE_PREFIX, read_backbone_weights
from mttjdt.model.checkpoint_file import save_checkpoint
from mttjdt.model.config import ModelConfig
from mttjdt.model.detector import build_model

#: A small architecture; the source checkpoint's backbone has this width.
TINY = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)
#: Seeds of the source model and of the models built from it (different, so fresh and source weights differ).
SOURCE_SEED, BUILD_SEED = 0, 1


def _source_checkpoint(path, cfg: ModelConfig = TINY) -> dict[str, torch.Tensor]:
    """Save a model whose every floating-point tensor (BN statistics included) is random, as a 'trained' one would
    be, and return its state dict."""
    torch.manual_seed(SOURCE_SEED)
    model = build_model(cfg)
    with torch.no_grad():
        for v in model.state_dict().values():
            if v.is_floating_point():
                v.copy_(torch.rand_like(v) + 0.5)  # positive: valid BN running variances
    save_checkpoint(path, model, cfg)
    return {k: v.clone() for k, v in model.state_dict().items()}


def _built(cfg: ModelConfig, backbone_weights=None) -> dict[str, torch.Tensor]:
    torch.manual_seed(BUILD_SEED)
    return build_model(cfg, backbone_weights=backbone_weights).state_dict()


def test_checkpoint_backbone_is_copied_exactly_and_nothing_else(tmp_path):
    src = _source_checkpoint(tmp_path / "src.pt")
    # another head configuration: only the backbone has to match
    cfg = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1, cls_attention=True, get_point=False)
    fresh = _built(cfg)
    got = _built(cfg, tmp_path / "src.pt")
    assert got.keys() == fresh.keys()
    backbone_keys = [k for k in got if k.startswith(BACKBONE_PREFIX)]
    assert backbone_keys and len(backbone_keys) < len(got)
    for k, v in got.items():
        if k.startswith(BACKBONE_PREFIX):
            assert torch.equal(v, src[k]), k
        else:  # FPN and head: the fresh initialisation, not the checkpoint's
            assert torch.equal(v, fresh[k]), k
            if v.is_floating_point() and k in src and src[k].shape == v.shape:
                assert not torch.equal(v, src[k]), k


def test_read_backbone_weights_strips_the_prefix_and_reads_the_width(tmp_path):
    src = _source_checkpoint(tmp_path / "src.pt")
    w = read_backbone_weights(tmp_path / "src.pt")
    assert w.kind == "mttjdt" and w.backbone_width == TINY.backbone_width and w.path == tmp_path / "src.pt"
    assert sorted(w.state_dict) == sorted(k[len(BACKBONE_PREFIX):] for k in src if k.startswith(BACKBONE_PREFIX))


def test_width_mismatch_names_both_widths_and_the_fix(tmp_path):
    _source_checkpoint(tmp_path / "src.pt")
    with pytest.raises(InputError) as e:
        build_model(ModelConfig(backbone_width=16, fpn_channels=16, head_convs=1), backbone_weights=tmp_path / "src.pt")
    msg = str(e.value)
    assert "checkpoint's backbone_width is 8" in msg and "configured backbone_width is 16" in msg
    assert "--set model.backbone_width=8" in msg


def test_a_missing_backbone_tensor_is_listed(tmp_path):
    _source_checkpoint(tmp_path / "src.pt")
    obj = torch.load(tmp_path / "src.pt", weights_only=True)
    del obj["state_dict"]["backbone.layer2.1.bn1.running_var"]
    obj["state_dict"]["fpn.not_a_backbone_key"] = torch.zeros(1)  # outside the backbone: ignored
    torch.save(obj, tmp_path / "cut.pt")
    with pytest.raises(InputError, match=r"missing keys \[1\]: layer2\.1\.bn1\.running_var") as e:
        build_model(TINY, backbone_weights=tmp_path / "cut.pt")
    assert "not_a_backbone_key" not in str(e.value)


def test_packaged_model_name_resolves_and_unknown_names_list_the_packaged(tmp_path, monkeypatch):
    from mttjdt.train.package import package_model

    src = _source_checkpoint(tmp_path / "src.pt")
    weights_dir = tmp_path / "weights"
    package_model(tmp_path / "src.pt", "tiny-backbone", {"note": "test model"}, out_dir=weights_dir)
    monkeypatch.setattr(zoo, "WEIGHTS_DIR", weights_dir)
    got = _built(TINY, "tiny-backbone")
    for k in (k for k in src if k.startswith(BACKBONE_PREFIX)):
        want = src[k].half().float() if src[k].is_floating_point() else src[k]  # packaged weights are float16
        assert got[k].dtype == src[k].dtype and torch.equal(got[k], want), k
    with pytest.raises(InputError, match="tiny-backbone") as e:
        build_model(TINY, backbone_weights="no-such-model")
    assert "no-such-model" in str(e.value)

"""Weight-space interpolation (WiSE-FT): hand-computed values, the two ends, checkpoints, and bad input."""

import pytest
import torch

from mttjdt.errors import InputError
from mttjdt.model import build_model, load_checkpoint, save_checkpoint
from mttjdt.model.config import ModelConfig
from mttjdt.train.interpolate import interpolate_checkpoint, interpolate_state

SMALL = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)


def test_values_by_hand():
    ft = {"w": torch.tensor([1.0, 2.0, -4.0]), "n": torch.tensor(7), "h": torch.tensor([2.0], dtype=torch.float16)}
    start = {"w": torch.tensor([3.0, 2.0, 0.0]), "n": torch.tensor(3), "h": torch.tensor([6.0], dtype=torch.float16)}
    out = interpolate_state(ft, start, 0.25)
    # 0.25 * ft + 0.75 * start: 0.25 + 2.25, 0.5 + 1.5, -1 + 0
    assert out["w"].tolist() == [2.5, 2.0, -1.0]
    assert out["n"].item() == 7  # integer buffers: the fine-tuned model's count
    assert out["h"].dtype == torch.float16 and out["h"].item() == 5.0
    assert torch.equal(interpolate_state(ft, start, 1.0)["w"], ft["w"])
    assert torch.equal(interpolate_state(ft, start, 0.0)["w"], start["w"])
    assert ft["w"].tolist() == [1.0, 2.0, -4.0]  # inputs untouched


def test_bad_input():
    a = {"w": torch.zeros(2)}
    with pytest.raises(ValueError, match="mix must lie"):
        interpolate_state(a, a, 1.5)
    with pytest.raises(ValueError, match="different keys"):
        interpolate_state(a, {"v": torch.zeros(2)}, 0.5)
    with pytest.raises(ValueError, match=r"w: shape \(2,\) \(fine-tuned\) vs \(3,\)"):
        interpolate_state(a, {"w": torch.zeros(3)}, 0.5)
    assert interpolate_state({}, {}, 0.5) == {}


def test_checkpoints(tmp_path):
    torch.manual_seed(0)
    a, b = build_model(SMALL), build_model(SMALL)
    save_checkpoint(tmp_path / "ft.pt", a, SMALL, {"step": 12, "postprocess": {"class_score_thresholds": [0.3]}})
    save_checkpoint(tmp_path / "start.pt", b, SMALL, {})
    path = interpolate_checkpoint(tmp_path / "ft.pt", tmp_path / "start.pt", 0.5, tmp_path / "mid.pt")
    mid, cfg, extra = load_checkpoint(path)
    assert cfg == SMALL and extra["step"] == 12 and extra["postprocess"] == {"class_score_thresholds": [0.3]}
    assert extra["interpolated"] == {"mix": 0.5, "start": str(tmp_path / "start.pt")}
    k = "head.fusion.0.weight"
    torch.testing.assert_close(mid.state_dict()[k], (a.state_dict()[k] + b.state_dict()[k]) / 2)
    # in place, then never twice
    interpolate_checkpoint(tmp_path / "ft.pt", tmp_path / "start.pt", 0.5)
    torch.testing.assert_close(load_checkpoint(tmp_path / "ft.pt")[0].state_dict()[k], mid.state_dict()[k])
    with pytest.raises(InputError, match="already interpolated"):
        interpolate_checkpoint(tmp_path / "ft.pt", tmp_path / "start.pt", 0.5)
    other = ModelConfig(backbone_width=16, fpn_channels=16, head_convs=1)
    save_checkpoint(tmp_path / "other.pt", build_model(other), other, {})
    with pytest.raises(InputError, match="another model config"):
        interpolate_checkpoint(tmp_path / "start.pt", tmp_path / "other.pt", 0.5, tmp_path / "x.pt")

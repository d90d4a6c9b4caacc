"""Per-layer profile (mttjdt.bench.layers): every conv's FLOPs charged to a unit (checked against torch's own FLOP
counter), shares that add up, head units per level, engines, bad input."""

from __future__ import annotations

import pytest
import torch

from mttjdt.bench.layers import LayerProfileConfig, format_layer_table, profile_layers
from mttjdt.bench.model import count_gflops
from mttjdt.model.config import ModelConfig
from mttjdt.model.detector import MTTJDT, preprocess_frame

CFG = ModelConfig(backbone_width=8, fpn_channels=8, head_convs=1, input_scale=1.0)


@pytest.fixture(scope="module")
def net():
    torch.manual_seed(0)
    return MTTJDT(CFG).eval()


@pytest.mark.parametrize("engine", ["torch", "torch-cl", "torch-bf16"])
def test_units_cover_every_conv_and_shares_add_up(net, engine):
    cfg = LayerProfileConfig(frame_wh=(96, 64), engine=engine, frames=2, warmup=1, threads=1)
    rows = profile_layers(net, CFG, cfg)
    units = [(r.part, r.unit) for r in rows if r.unit != "total"]
    assert ("backbone", "stem") in units and ("backbone", "layer4.1") in units
    for lvl in (3, 4, 5):
        for u in ("fusion", "cls_tower", "reg_tower", "outputs"):
            assert ("head", f"{u} P{lvl}") in units
        assert ("fpn", f"output P{lvl}") in units
    x, _ = preprocess_frame(torch.zeros(64, 96, 3, dtype=torch.uint8).numpy(), CFG)
    ext, head = count_gflops(net, tuple(x.shape[-2:]))  # torch's FlopCounterMode, independent of the hooks
    frame = rows[-1]
    assert frame.part == "frame" and frame.share == 1.0
    assert frame.gflop == pytest.approx(ext + head, rel=1e-6)
    head_total = next(r for r in rows if r.part == "head" and r.unit == "total")
    assert head_total.gflop == pytest.approx(head, rel=1e-6)
    parts = [r for r in rows if r.unit == "total" and r.part != "frame"]
    assert sum(r.ms for r in parts) == pytest.approx(frame.ms, rel=1e-6)
    assert all(r.ms >= 0 for r in rows)
    table = format_layer_table(rows, title="t")
    assert "layer2.0" in table and "fusion P3" in table


def test_the_profile_does_not_change_the_model(net):
    before = {k: v.clone() for k, v in net.state_dict().items()}
    profile_layers(net, CFG, LayerProfileConfig(frame_wh=(96, 64), frames=1, warmup=0, threads=1))
    assert all(torch.equal(v, before[k]) for k, v in net.state_dict().items())
    assert not any(m._forward_hooks or m._forward_pre_hooks for m in net.modules())


def test_bad_settings_and_frames_are_refused(net):
    with pytest.raises(ValueError, match="engine"):
        LayerProfileConfig(engine="onnx")
    with pytest.raises(ValueError, match="frames"):
        LayerProfileConfig(frames=0)
    with pytest.raises(ValueError, match="image must be"):
        profile_layers(net, CFG, LayerProfileConfig(frame_wh=(96, 64)), image_rgb=torch.zeros(10, 10, 3).numpy())


def test_cli_prints_the_table_writes_the_csv_and_refuses_bad_input(net, tmp_path, capsys):
    import pandas as pd

    from mttjdt.cli import main
    from mttjdt.model.checkpoint_file import save_checkpoint

    ckpt = tmp_path / "tiny.pt"
    save_checkpoint(ckpt, net, CFG)
    assert main(["bench", "layers", "--weights", str(ckpt), "--engines", "torch,onnx"]) == 2
    assert "unknown onnx" in capsys.readouterr().err
    csv = tmp_path / "layers.csv"
    assert main(["bench", "layers", "--weights", str(ckpt), "--size", "96x64", "--frames", "1", "--warmup", "0",
                 "--threads", "1", "--engines", "torch,torch-cl", "--csv", str(csv)]) == 0
    out = capsys.readouterr().out
    assert "fusion P3" in out and "96x64" in out
    df = pd.read_csv(csv)
    assert set(df["engine"]) == {"torch", "torch-cl"} and (df["size"] == "96x64").all()
    frame = df[(df["part"] == "frame")]
    assert len(frame) == 2 and (frame["share"] == 1.0).all()

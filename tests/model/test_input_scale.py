"""ModelConfig.input_scale: frames resized before the network, boxes mapped back, carried by checkpoints,
inherited by fine-tuning, overridable at track time, identical in the torch and numpy (ONNX) preprocessing."""

import dataclasses

import numpy as np
import pytest
import torch

from mttjdt.deploy.onnx_backend import preprocess_frame_numpy
from mttjdt.errors import InputError
from mttjdt.model import ModelConfig, build_model, load_checkpoint, postprocess_config_for, preprocess_frame, save_checkpoint
from mttjdt.model.checkpoint import with_inference_fields_of
from mttjdt.model.postprocess import decode_paired

TINY = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)


@pytest.mark.parametrize("bad", [0.0, -1.0, 0.2, 4.5])
def test_input_scale_out_of_range_is_refused(bad):
    with pytest.raises(ValueError, match="input_scale"):
        ModelConfig(input_scale=bad)


def test_preprocess_uses_the_models_input_scale():
    img = np.random.default_rng(0).integers(0, 256, (70, 100, 3), dtype=np.uint8)
    cfg = dataclasses.replace(TINY, input_scale=1.5)
    x, meta = preprocess_frame(img, cfg)
    # 70 x 100 -> round(105) x round(150) = 105 x 150, padded to multiples of 32: 128 x 160
    assert x.shape == (1, 3, 128, 160)
    assert (meta.orig_height, meta.orig_width) == (70, 100)
    assert meta.scale_x == pytest.approx(1.5) and meta.scale_y == pytest.approx(1.5)
    assert (meta.pad_bottom, meta.pad_right) == (23, 10)
    x1, m1 = preprocess_frame(img, cfg, scale=1.0)  # an explicit scale wins
    assert x1.shape == (1, 3, 96, 128) and m1.scale_x == 1.0
    with pytest.raises(ValueError, match="scale > 0"):
        preprocess_frame(img, cfg, scale=0.0)


@pytest.mark.parametrize("scale", [0.75, 1.25, 1.5, 2.0])
def test_numpy_twin_matches_torch_after_a_resize(scale):
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (61, 83, 3), dtype=np.uint8)
    cfg = dataclasses.replace(TINY, input_scale=scale)
    xt, mt = preprocess_frame(img, cfg)
    xn, mn = preprocess_frame_numpy(img, cfg.pixel_mean, cfg.pixel_std, cfg.size_divisor, scale)
    assert xn.shape == tuple(xt.shape) and mn == mt
    # bilinear with half-pixel centres in both; only float rounding differs
    np.testing.assert_allclose(xn, xt.numpy(), atol=1e-4)


def test_boxes_come_back_in_frame_pixels():
    """One location fires at input scale 2: its box, predicted in network pixels, is halved back to the frame."""
    cfg = dataclasses.replace(TINY, input_scale=2.0)
    img = np.zeros((48, 64, 3), dtype=np.uint8)
    x, meta = preprocess_frame(img, cfg)
    assert x.shape == (1, 3, 96, 128)
    model = build_model(cfg)
    pts, st = model.locations(x.shape[-2:])
    n = pts.shape[0]
    i = int(np.flatnonzero((pts[:, 0] == 44) & (pts[:, 1] == 36) & (st == 8))[0])
    cls = np.full((n, 10), -20.0)
    cls[i, 3] = 5.0
    reg = np.ones((n, 8))
    reg[i] = [10, 10, 10, 10, 20, 4, 20, 16]  # network pixels, t-1 then t (l, t, r, b)
    raw = {"cls_logits": cls, "id_logits": np.zeros((n, 1)), "reg": reg, "ctr": np.zeros((n, 1))}
    dets = decode_paired(raw, pts, st, postprocess_config_for(cfg), meta)
    assert len(dets) == 1
    # network boxes: t-1 (34, 26, 54, 46), t (24, 32, 64, 52); halved
    np.testing.assert_allclose(dets.boxes_xyxy[0], [[17, 13, 27, 23], [12, 16, 32, 26]])


def test_checkpoints_carry_it_and_fine_tuning_inherits_it(tmp_path):
    cfg = dataclasses.replace(TINY, input_scale=1.25)
    p = tmp_path / "m.pt"
    save_checkpoint(p, build_model(cfg), cfg)
    _, got, _ = load_checkpoint(p)
    assert got.input_scale == 1.25
    # the weights fit any input scale: a config that differs only there is no mismatch
    load_checkpoint(p, expected_config=TINY)
    with pytest.raises(InputError, match="fpn_channels"):
        load_checkpoint(p, expected_config=dataclasses.replace(TINY, fpn_channels=32))
    assert with_inference_fields_of(TINY, p) == cfg
    assert with_inference_fields_of(TINY, p, keep={"input_scale"}) == TINY
    # an old checkpoint without the field loads at native scale
    obj = torch.load(p, weights_only=True)
    del obj["model_config"]["input_scale"]
    torch.save(obj, tmp_path / "old.pt")
    assert load_checkpoint(tmp_path / "old.pt")[1].input_scale == 1.0
    assert with_inference_fields_of(cfg, tmp_path / "old.pt") == cfg


def test_track_cli_accepts_only_inference_model_fields():
    from mttjdt.cli.track import split_overrides

    assert split_overrides(["model.input_scale=1.5", "tracker.track_buffer=30", "post.nms=hard"]) == (
        ["track_buffer=30"], ["nms=hard"], ["input_scale=1.5"])
    with pytest.raises(InputError, match="model.input_scale"):
        split_overrides(["model.backbone_width=64"])

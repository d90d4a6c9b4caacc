"""The frame as the network reads it (mttjdt.model.preprocess): equal to torch's normalise -> bilinear resize ->
zero pad computed independently, the channels_last view without a copy, the ONNX twin identical, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from mttjdt.deploy.onnx_backend import preprocess_frame_numpy
from mttjdt.model.config import ModelConfig
from mttjdt.model.detector import preprocess_frame
from mttjdt.model.preprocess import normalize_resize_pad

CFG = ModelConfig(backbone_width=8, fpn_channels=8)


def _torch_reference(img: np.ndarray, scale: float, d: int = 32) -> torch.Tensor:
    x = torch.from_numpy(img.copy()).permute(2, 0, 1)[None].float()  # (1, 3, H, W)
    x = (x - torch.tensor(CFG.pixel_mean).view(1, 3, 1, 1)) / torch.tensor(CFG.pixel_std).view(1, 3, 1, 1)
    h0, w0 = img.shape[:2]
    if scale != 1.0:
        x = F.interpolate(x, size=(round(h0 * scale), round(w0 * scale)), mode="bilinear", align_corners=False)
    h, w = x.shape[-2:]
    return F.pad(x, (0, (-w) % d, 0, (-h) % d))


@pytest.mark.parametrize("hw,scale", [((54, 96), 1.0), ((54, 96), 1.2), ((64, 64), 1.0), ((61, 97), 0.8),
                                      ((33, 47), 1.25)])
def test_equals_torch_normalise_resize_pad(hw, scale):
    img = np.random.default_rng(hw[0]).integers(0, 256, size=(*hw, 3), dtype=np.uint8)
    ref = _torch_reference(img, scale)
    x, meta = preprocess_frame(img, CFG, scale=scale)
    assert x.shape == ref.shape and x.is_contiguous()
    assert (x - ref).abs().max().item() <= (1e-6 if scale == 1.0 else 3e-4)
    h, w = round(hw[0] * scale), round(hw[1] * scale)
    assert (meta.pad_bottom, meta.pad_right) == ((-h) % 32, (-w) % 32)
    assert meta.scale_x == pytest.approx(w / hw[1]) and meta.scale_y == pytest.approx(h / hw[0])
    assert torch.count_nonzero(x[..., h:, :]) == 0 and torch.count_nonzero(x[..., :, w:]) == 0  # mean colour


def test_channels_last_is_the_same_values_without_a_copy():
    img = np.random.default_rng(0).integers(0, 256, size=(54, 96, 3), dtype=np.uint8)
    a, _ = preprocess_frame(img, CFG, scale=1.2)
    b, _ = preprocess_frame(img, CFG, scale=1.2, channels_last=True)
    assert b.is_contiguous(memory_format=torch.channels_last) and not b.is_contiguous()
    assert torch.equal(a, b)
    buf, _ = normalize_resize_pad(img, CFG.pixel_mean, CFG.pixel_std, CFG.size_divisor, 1.2)
    assert buf.flags["C_CONTIGUOUS"] and buf.shape == (b.shape[2], b.shape[3], 3)


def test_the_onnx_twin_is_identical():
    img = np.random.default_rng(1).integers(0, 256, size=(61, 97, 3), dtype=np.uint8)
    x, meta = preprocess_frame(img, CFG, scale=1.2)
    y, meta_np = preprocess_frame_numpy(img, CFG.pixel_mean, CFG.pixel_std, CFG.size_divisor, 1.2)
    assert y.flags["C_CONTIGUOUS"] and np.array_equal(x.numpy(), y) and meta == meta_np


@pytest.mark.parametrize("img,scale,match", [
    (np.zeros((8, 8), np.uint8), 1.0, "uint8 RGB"),
    (np.zeros((8, 8, 3), np.float32), 1.0, "uint8 RGB"),
    (np.zeros((8, 8, 4), np.uint8), 1.0, "uint8 RGB"),
    (np.zeros((8, 8, 3), np.uint8), 0.0, "scale > 0"),
])
def test_bad_frames_are_refused(img, scale, match):
    with pytest.raises(ValueError, match=match):
        normalize_resize_pad(img, CFG.pixel_mean, CFG.pixel_std, 32, scale)

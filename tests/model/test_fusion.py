"""BatchNorm folding for inference (mttjdt.model.fusion)."""

from __future__ import annotations

import numpy as np
import torch

from mttjdt.model import ModelConfig, build_model
from mttjdt.model.fusion import fold_batchnorm

TINY = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)


def _model_with_trained_statistics(seed: int = 0):
    torch.manual_seed(seed)
    model = build_model(TINY)
    with torch.no_grad():  # non-trivial BatchNorm parameters and running statistics, as after training
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.weight.uniform_(0.5, 1.5)
                m.bias.uniform_(-0.3, 0.3)
                m.running_mean.uniform_(-0.5, 0.5)
                m.running_var.uniform_(0.5, 2.0)
    return model.eval()


def test_folding_removes_every_backbone_batchnorm_and_keeps_the_function():
    model = _model_with_trained_statistics()
    n_bn = sum(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules())
    # ResNet-18: the stem, two per block (8 blocks) and three shortcut convs at the stride-2 stages
    assert n_bn == 1 + 2 * 8 + 3
    fused, folded = fold_batchnorm(model)
    assert folded == n_bn
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in fused.modules())
    assert sum(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules()) == n_bn  # the original is untouched
    x = torch.randn(1, 3, 64, 96)
    with torch.no_grad():
        for a, b in zip(model.extract(x), fused.extract(x)):
            np.testing.assert_allclose(b.numpy(), a.numpy(), rtol=1e-4, atol=1e-4)
        fa, fb = model.extract(x), fused.extract(x)
        ra, rb = model.head(fa, fa), fused.head(fb, fb)
    for k in ra:
        np.testing.assert_allclose(rb[k].numpy(), ra[k].numpy(), rtol=1e-4, atol=1e-4)


def test_folding_twice_is_a_no_op():
    fused, _ = fold_batchnorm(_model_with_trained_statistics(1))
    again, folded = fold_batchnorm(fused)
    assert folded == 0
    x = torch.randn(1, 3, 32, 32)
    with torch.no_grad():
        for a, b in zip(fused.extract(x), again.extract(x)):
            assert torch.equal(a, b)

"""Inference-time folding of the backbone's BatchNorm layers into the convolutions before them.

In eval mode a BatchNorm is a fixed per-channel affine map, so ``bn(conv(x))`` equals one convolution with
rescaled weights and a bias (``torch.nn.utils.fusion.fuse_conv_bn_eval``). On the CPU the eager model then skips one
full read and write of every backbone activation per BatchNorm: measured on this project's 2-core machine, the
backbone of the packaged model at 960x540 x1.25 runs about 12% faster in bf16 (83 -> 74 ms at one thread), with the
fp32 features equal within 6e-5. The head's GroupNorms depend on the input and stay. ONNX export does not need this
(ONNX Runtime folds Conv + BatchNorm itself); training must not use it (the statistics would stop updating).
"""

from __future__ import annotations

import copy

import torch
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

__all__ = ["fold_batchnorm"]


def _fold_pair(parent: nn.Module, conv_name: str, bn_name: str) -> int:
    conv, bn = getattr(parent, conv_name, None), getattr(parent, bn_name, None)
    if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
        setattr(parent, conv_name, fuse_conv_bn_eval(conv, bn))
        setattr(parent, bn_name, nn.Identity())
        return 1
    return 0


def fold_batchnorm(model: nn.Module) -> tuple[nn.Module, int]:
    """A copy of ``model`` (an MTTJDT network, put in eval mode) with every ``convN`` + ``bnN`` pair and every
    ``Sequential(conv, bn)`` shortcut of its backbone folded into one convolution; returns ``(copy, folded)``.

    The caller's model is not modified. A model with no such pairs comes back unchanged (``folded`` = 0).
    """
    fused = copy.deepcopy(model).eval()
    folded = 0
    with torch.no_grad():
        for module in list(fused.modules()):
            for i in ("1", "2"):  # the stem's conv1/bn1 and each BasicBlock's two pairs
                folded += _fold_pair(module, f"conv{i}", f"bn{i}")
            ds = getattr(module, "downsample", None)
            if (isinstance(ds, nn.Sequential) and len(ds) == 2 and isinstance(ds[0], nn.Conv2d)
                    and isinstance(ds[1], nn.BatchNorm2d)):
                module.downsample = nn.Sequential(fuse_conv_bn_eval(ds[0], ds[1]))
                folded += 1
    return fused, folded

"""Feature Pyramid Network over ResNet stages: lateral 1x1 convs, nearest top-down upsampling, 3x3 output convs.

Input: the backbone's (C2, C3, C4, C5); output: one tensor per configured level (e.g. P3, P4, P5), each
``(B, channels, H/stride, W/stride)``. Inputs padded to a multiple of the largest stride give exact sizes.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["FPN"]


class FPN(nn.Module):
    def __init__(self, stage_channels: tuple[int, ...], levels: tuple[int, ...], channels: int):
        super().__init__()
        self.levels = tuple(levels)
        # stage_channels are C2..C5; level l uses C_l = stage_channels[l - 2]
        self.lateral = nn.ModuleList(nn.Conv2d(stage_channels[lvl - 2], channels, 1) for lvl in self.levels)
        self.output = nn.ModuleList(nn.Conv2d(channels, channels, 3, padding=1) for _ in self.levels)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_uniform_(m.weight, a=1)
                nn.init.zeros_(m.bias)

    def forward(self, stages: tuple[torch.Tensor, ...]) -> tuple[torch.Tensor, ...]:
        feats = [stages[lvl - 2] for lvl in self.levels]
        lat = [conv(f) for conv, f in zip(self.lateral, feats)]
        out = [None] * len(lat)
        top = lat[-1]
        out[-1] = top
        for i in range(len(lat) - 2, -1, -1):
            top = lat[i] + F.interpolate(top, size=lat[i].shape[-2:], mode="nearest")
            out[i] = top
        return tuple(conv(p) for conv, p in zip(self.output, out))

"""FCOSx: the paired detection head of MTTJDT, fed by the Memory Sharing fusion of frames t-1 and t.

Memory Sharing (Section III-B, Algorithm 1 lines 6-10): the backbone + FPN run once per frame
(:meth:`MTTJDT.extract`); the features of frame t are cached and reused as "previous" features at t+1. The head
combines the two frames per FPN level by **channel concatenation** ``[f_{t-1}, f_t]`` (2C channels) followed by a
**fusion conv** (3x3, 2C -> C, GroupNorm, ReLU), as CTracker does with its paired inputs. The fusion conv and both
towers are shared over levels (FCOS).

Subnets (Section III-C, Fig. 2):
- classification tower -> ``cls_logits`` (10 classes, focal loss) and ``id_logits`` (ID verification: does the
  pair regressed at this location belong to one target in both frames);
- regression tower -> ``reg`` = 8 distances (l, t, r, b) of the box in frame t-1 then in frame t, both measured
  from the same location, in input pixels (``exp(min(s_l * x, cap)) * stride``, a learnable scale ``s_l`` per
  level) and ``ctr`` (FCOS centre-ness; trained and used only in the BM configuration).
- M2 ``cls_attention``: the regression tower's input is ``fused * sigmoid(cls_tower_features)``.

Shapes (per level l with H_l x W_l locations, L = sum_l H_l * W_l, row-major y then x, levels in order):
``cls_logits`` (B, L, num_classes), ``id_logits`` (B, L, 1), ``reg`` (B, L, 8), ``ctr`` (B, L, 1).
"""

from __future__ import annotations

import math

import torch
from torch import nn

__all__ = ["FCOSxHead", "Scale"]


class Scale(nn.Module):
    """A learnable scalar multiplier (one per FPN level, FCOS)."""

    def __init__(self, init: float = 1.0):
        super().__init__()
        self.scale = nn.Parameter(torch.tensor(float(init)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.scale


def _conv_gn_relu(in_ch: int, out_ch: int) -> nn.Sequential:
    groups = math.gcd(out_ch, 32)
    return nn.Sequential(nn.Conv2d(in_ch, out_ch, 3, padding=1), nn.GroupNorm(groups, out_ch), nn.ReLU(inplace=True))


def _flatten(x: torch.Tensor) -> torch.Tensor:
    b, c, h, w = x.shape
    return x.permute(0, 2, 3, 1).reshape(b, h * w, c)  # (B, C, H, W) -> (B, H*W, C)


class FCOSxHead(nn.Module):
    def __init__(
        self,
        channels: int,
        num_classes: int,
        strides: tuple[int, ...],
        num_convs: int = 2,
        fusion_channels: int = 0,
        cls_attention: bool = False,
        reg_exp_cap: float = 8.0,
        cls_prior: float = 0.01,
    ):
        super().__init__()
        fc = fusion_channels or channels
        self.strides = tuple(strides)
        self.cls_attention = cls_attention
        self.reg_exp_cap = float(reg_exp_cap)
        self.fusion = _conv_gn_relu(2 * channels, fc)
        self.cls_tower = nn.Sequential(*[_conv_gn_relu(fc, fc) for _ in range(num_convs)])
        self.reg_tower = nn.Sequential(*[_conv_gn_relu(fc, fc) for _ in range(num_convs)])
        self.cls_out = nn.Conv2d(fc, num_classes, 3, padding=1)
        self.id_out = nn.Conv2d(fc, 1, 3, padding=1)
        self.reg_out = nn.Conv2d(fc, 8, 3, padding=1)
        self.ctr_out = nn.Conv2d(fc, 1, 3, padding=1)
        self.scales = nn.ModuleList(Scale(1.0) for _ in self.strides)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.normal_(m.weight, std=0.01)
                nn.init.zeros_(m.bias)
        nn.init.constant_(self.cls_out.bias, -math.log((1 - cls_prior) / cls_prior))

    def forward(self, feats_prev: tuple[torch.Tensor, ...], feats_cur: tuple[torch.Tensor, ...]) -> dict[str, torch.Tensor]:
        if len(feats_prev) != len(self.strides) or len(feats_cur) != len(self.strides):
            raise ValueError(f"expected {len(self.strides)} FPN levels per frame, got {len(feats_prev)} and {len(feats_cur)}")
        outs: dict[str, list[torch.Tensor]] = {"cls_logits": [], "id_logits": [], "reg": [], "ctr": []}
        for lvl, (fp, fcur) in enumerate(zip(feats_prev, feats_cur)):
            if fp.shape != fcur.shape:
                raise ValueError(f"level {lvl}: previous and current features differ in shape {tuple(fp.shape)} vs {tuple(fcur.shape)}")
            fused = self.fusion(torch.cat([fp, fcur], dim=1))  # (B, 2C, H, W) -> (B, C', H, W)
            cls_feat = self.cls_tower(fused)
            reg_in = fused * torch.sigmoid(cls_feat) if self.cls_attention else fused
            reg_feat = self.reg_tower(reg_in)
            raw = self.scales[lvl](self.reg_out(reg_feat)).float()
            dist = torch.exp(torch.clamp(raw, max=self.reg_exp_cap)) * self.strides[lvl]  # (B, 8, H, W) pixels
            outs["cls_logits"].append(_flatten(self.cls_out(cls_feat)))
            outs["id_logits"].append(_flatten(self.id_out(cls_feat)))
            outs["reg"].append(_flatten(dist))
            outs["ctr"].append(_flatten(self.ctr_out(reg_feat)))
        return {k: torch.cat(v, dim=1) for k, v in outs.items()}  # each (B, L, C_k)

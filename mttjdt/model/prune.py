"""Structured channel pruning: a narrower MTTJDT network started from a trained wider one.

A fast model trained from scratch on two CPU cores needs hours to reach what the packaged model knows; started from
the packaged model's own filters it needs a fraction of that (network slimming, Liu et al. 2017; filter pruning, Li
et al. 2017). :func:`prune_to` keeps, in every layer, the channels that matter most and copies their weights:

- **BatchNorm layers** (the backbone) rank channels by ``|gamma|``: a channel whose scale is near zero contributes
  near nothing after the norm.
- **Residual streams** (the stem + ``layer1``, and each of ``layer2..4``) must keep one index set per stage, since a
  block's output is added to its input: the rank is ``|gamma|`` summed over every BatchNorm that writes to the stream
  (the stem's or the downsample's, and each block's ``bn2``).
- **FPN** (no norm): the lateral channels are shared by all levels (the top-down path adds them), ranked by the L1
  norm of their lateral filters summed over levels; the output channels are shared by the levels and the head,
  ranked by the L1 norm of their output filters.
- **Head** (GroupNorm after each conv): ``|gamma|`` of the conv's GroupNorm. The fusion conv's input is the
  concatenation ``[f_{t-1}, f_t]``, so it keeps the FPN's output set in both halves. A student with fewer tower
  convs keeps the first ones. GroupNorm groups are recomputed for the narrower width (``gcd(channels, 32)``), so the
  pruned network is a starting point for fine-tuning, not an equivalent network.

Pruning to the teacher's own configuration returns an exact copy (every index kept, in order).
"""

from __future__ import annotations

from dataclasses import fields

import torch

from mttjdt.model.config import ModelConfig
from mttjdt.model.detector import MTTJDT

__all__ = ["prune_to", "PRUNABLE_FIELDS"]

#: ModelConfig fields a pruned student may set smaller than its teacher's; every other field must be equal
#: (``input_scale``, an inference setting, may differ too).
PRUNABLE_FIELDS = ("backbone_width", "fpn_channels", "head_convs")


def _top(score: torch.Tensor, k: int) -> torch.Tensor:
    """Indices of the ``k`` largest scores, in increasing index order (channel order is kept)."""
    return torch.sort(torch.topk(score.float(), k).indices).values


def _check_compatible(teacher: ModelConfig, student: ModelConfig) -> None:
    for f in fields(ModelConfig):
        a, b = getattr(teacher, f.name), getattr(student, f.name)
        if f.name in PRUNABLE_FIELDS:
            if b > a:
                raise ValueError(f"prune_to: {f.name} can only shrink: teacher {a}, student {b}")
        elif f.name not in ("input_scale",) and a != b:
            raise ValueError(f"prune_to: {f.name} must equal the teacher's ({a!r}), got {b!r}")
    if teacher.fusion_channels or student.fusion_channels:
        raise ValueError("prune_to: fusion_channels must be 0 (the fusion conv follows fpn_channels)")
    if student.cls_attention:
        raise ValueError("prune_to: cls_attention (M2) ties the towers' channels together; not supported")


def prune_to(teacher: MTTJDT, student_cfg: ModelConfig) -> MTTJDT:
    """A new :class:`MTTJDT` with ``student_cfg`` (narrower ``backbone_width`` / ``fpn_channels``, fewer or equal
    ``head_convs``) whose every weight is the teacher's weight at the kept channels (see the module docstring for
    how channels are ranked). The teacher is not modified. ValueError when the configurations differ in anything
    else."""
    _check_compatible(teacher.cfg, student_cfg)
    t = {k: v.detach().float() for k, v in teacher.state_dict().items()}
    student = MTTJDT(student_cfg)
    out: dict[str, torch.Tensor] = {}

    def take(name: str, rows: torch.Tensor | None = None, cols: torch.Tensor | None = None) -> None:
        v = t[name]
        if rows is not None:
            v = v.index_select(0, rows)
        if cols is not None:
            v = v.index_select(1, cols)
        out[name] = v.clone()

    def take_bn(prefix: str, idx: torch.Tensor) -> None:
        for p in ("weight", "bias", "running_mean", "running_var"):
            take(f"{prefix}.{p}", idx)
        out[f"{prefix}.num_batches_tracked"] = t[f"{prefix}.num_batches_tracked"].clone()

    # ---- backbone: one index set per residual stream
    sw = student_cfg.stage_channels
    stem_w = student_cfg.backbone_width
    streams: list[torch.Tensor] = []
    for stage in range(1, 5):
        score = sum(t[f"backbone.layer{stage}.{b}.bn2.weight"].abs() for b in (0, 1))
        if stage == 1:
            score = score + t["backbone.bn1.weight"].abs()
        else:
            score = score + t[f"backbone.layer{stage}.0.downsample.1.weight"].abs()
        streams.append(_top(score, sw[stage - 1]))
    assert len(streams[0]) == stem_w  # layer1's stream is the stem's width (ResNet-18: 64 -> 64)
    take("backbone.conv1.weight", streams[0])
    take_bn("backbone.bn1", streams[0])
    for stage in range(1, 5):
        s_out = streams[stage - 1]
        for b in (0, 1):
            p = f"backbone.layer{stage}.{b}"
            s_in = streams[stage - 2] if (b == 0 and stage > 1) else s_out
            mid = _top(t[f"{p}.bn1.weight"].abs(), sw[stage - 1])
            take(f"{p}.conv1.weight", mid, s_in)
            take_bn(f"{p}.bn1", mid)
            take(f"{p}.conv2.weight", s_out, mid)
            take_bn(f"{p}.bn2", s_out)
            if b == 0 and stage > 1:
                take(f"{p}.downsample.0.weight", s_out, s_in)
                take_bn(f"{p}.downsample.1", s_out)

    # ---- FPN: lateral set shared by the levels (top-down sum), output set shared by the levels and the head
    levels = teacher.cfg.fpn_levels
    fc_t, fc_s = teacher.cfg.fpn_channels, student_cfg.fpn_channels
    lat_score = sum(t[f"fpn.lateral.{i}.weight"].abs().sum(dim=(1, 2, 3)) for i in range(len(levels)))
    out_score = sum(t[f"fpn.output.{i}.weight"].abs().sum(dim=(1, 2, 3)) for i in range(len(levels)))
    lat, fout = _top(lat_score, fc_s), _top(out_score, fc_s)
    for i, lvl in enumerate(levels):
        take(f"fpn.lateral.{i}.weight", lat, streams[lvl - 2])
        take(f"fpn.lateral.{i}.bias", lat)
        take(f"fpn.output.{i}.weight", fout, lat)
        take(f"fpn.output.{i}.bias", fout)

    # ---- head: fusion over [prev, cur], then the towers (first head_convs convs), then the output convs
    def take_conv_gn(prefix: str, rows: torch.Tensor, cols: torch.Tensor) -> None:
        take(f"{prefix}.0.weight", rows, cols)
        take(f"{prefix}.0.bias", rows)
        take(f"{prefix}.1.weight", rows)
        take(f"{prefix}.1.bias", rows)

    fused = _top(t["head.fusion.1.weight"].abs(), fc_s)
    take_conv_gn("head.fusion", fused, torch.cat([fout, fout + fc_t]))  # input (2C): prev channels then cur
    last = {}
    for tower in ("cls_tower", "reg_tower"):
        prev = fused
        for k in range(student_cfg.head_convs):
            keep = _top(t[f"head.{tower}.{k}.1.weight"].abs(), fc_s)
            take_conv_gn(f"head.{tower}.{k}", keep, prev)
            prev = keep
        last[tower] = prev
    for name, tower in (("cls_out", "cls_tower"), ("id_out", "cls_tower"), ("reg_out", "reg_tower"), ("ctr_out", "reg_tower")):
        take(f"head.{name}.weight", None, last[tower])
        take(f"head.{name}.bias")
    for i in range(len(levels)):
        take(f"head.scales.{i}.scale")

    student.load_state_dict(out, strict=True)
    return student.eval() if not teacher.training else student

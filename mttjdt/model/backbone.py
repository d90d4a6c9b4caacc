"""ResNet-18 with torchvision's exact parameter names, and strict loading of backbone weights into it.

The module tree mirrors ``torchvision.models.resnet18`` (``conv1``, ``bn1``, ``layer1``..``layer4`` of
``BasicBlock`` with ``conv1/bn1/conv2/bn2`` and ``downsample.0/.1``), so ``state_dict()`` keys are identical to
torchvision's. The classifier (``fc``) is not built.

Backbone weights (``--backbone-weights`` of ``mttjdt train`` and ``mttjdt ablate``) come from either

* a torchvision ``resnet18`` state-dict file (ImageNet weights): its ``fc.weight``/``fc.bias`` are accepted and
  dropped; it fits only a backbone of width 64;
* an mttjdt model checkpoint, or a packaged model's name (:func:`mttjdt.model.zoo.resolve_weights`): only its
  ``backbone.*`` tensors are used, and its ``ModelConfig.backbone_width`` must equal the new backbone's.

Either way every key of the backbone must be present with the right shape (:func:`load_backbone_weights`).

Shapes (width 64, input B x 3 x H x W): C2 (B,64,H/4,W/4), C3 (B,128,H/8,W/8), C4 (B,256,H/16,W/16),
C5 (B,512,H/32,W/32).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Mapping

import torch
from torch import nn

from mttjdt.errors import InputError

__all__ = ["BasicBlock", "ResNet18", "resnet18", "BackboneWeights", "read_backbone_weights", "load_backbone_weights",
           "CLASSIFIER_KEYS", "BACKBONE_PREFIX", "TORCHVISION_WIDTH"]

#: Keys of torchvision's ImageNet classifier, present in its resnet18 files and not used here.
CLASSIFIER_KEYS = ("fc.weight", "fc.bias")
#: Prefix of the backbone's keys in an mttjdt model's state dict (the ``MTTJDT.backbone`` submodule).
BACKBONE_PREFIX = "backbone."
#: Width (channels of the first stage) of torchvision's resnet18, the only width its weights fit.
TORCHVISION_WIDTH = 64
#: How many offending keys of each kind an error message lists.
_LISTED_KEYS = 8


class BasicBlock(nn.Module):
    """torchvision's ``BasicBlock`` (expansion 1): two 3x3 convs, identity or 1x1-conv shortcut."""

    def __init__(self, in_ch: int, out_ch: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(in_ch, out_ch, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(out_ch)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(out_ch, out_ch, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_ch)
        self.downsample = None
        if stride != 1 or in_ch != out_ch:
            self.downsample = nn.Sequential(nn.Conv2d(in_ch, out_ch, 1, stride, bias=False), nn.BatchNorm2d(out_ch))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNet18(nn.Module):
    """ResNet-18 trunk (no pooling head); ``forward`` returns the stage outputs (C2, C3, C4, C5)."""

    def __init__(self, width: int = 64):
        super().__init__()
        chans = [width, 2 * width, 4 * width, 8 * width]
        self.out_channels = tuple(chans)
        self.conv1 = nn.Conv2d(3, width, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        in_ch = width
        for i, ch in enumerate(chans):
            stride = 1 if i == 0 else 2
            self.add_module(f"layer{i + 1}", nn.Sequential(BasicBlock(in_ch, ch, stride), BasicBlock(ch, ch, 1)))
            in_ch = ch
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)
        # Zero-init the last BN of each block (as torchvision's zero_init_residual): each block starts as identity,
        # which trains from scratch more stably.
        for m in self.modules():
            if isinstance(m, BasicBlock):
                nn.init.zeros_(m.bn2.weight)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, ...]:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        c2 = self.layer1(x)
        c3 = self.layer2(c2)
        c4 = self.layer3(c3)
        c5 = self.layer4(c4)
        return c2, c3, c4, c5


def resnet18(width: int = 64, weights: str | Path | None = None) -> ResNet18:
    """A ResNet-18 trunk; ``weights``: backbone weights loaded strictly (see :func:`load_backbone_weights`)."""
    net = ResNet18(width)
    if weights is not None:
        load_backbone_weights(net, weights)
    return net


@dataclass(frozen=True, eq=False)
class BackboneWeights:
    """Backbone tensors read from a ``--backbone-weights`` source, not yet checked against a backbone."""

    #: The file they were read from (a packaged model's name resolved to its file).
    path: Path
    #: ``"torchvision"`` (a resnet18 state-dict file) or ``"mttjdt"`` (a model checkpoint / packaged model).
    kind: Literal["torchvision", "mttjdt"]
    #: The tensors under torchvision's names (``conv1.weight``, ``layer1.0.bn1.running_mean``, ...): a torchvision
    #: file's classifier keys and ``module.`` prefix dropped, a checkpoint's ``backbone.`` prefix stripped.
    state_dict: Mapping[str, torch.Tensor]
    #: The checkpoint's ``ModelConfig.backbone_width``; None for a torchvision file (which has no config).
    backbone_width: int | None = None


def _torch_load(path: Path) -> object:
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure is one message
        raise InputError(f"not a readable torch weights file ({type(exc).__name__}: {exc})", path) from None


def _torchvision_state_dict(obj: object, path: Path) -> dict[str, torch.Tensor]:
    if isinstance(obj, dict) and "state_dict" in obj and isinstance(obj["state_dict"], dict):
        obj = obj["state_dict"]
    if not isinstance(obj, dict) or not all(isinstance(v, torch.Tensor) for v in obj.values()):
        raise InputError("expected a state dict (parameter name -> tensor), as torchvision's resnet18 file, or an "
                         "mttjdt model checkpoint", path)
    if obj and all(k.startswith("module.") for k in obj):
        obj = {k[len("module."):]: v for k, v in obj.items()}
    return {k: v for k, v in obj.items() if k not in CLASSIFIER_KEYS}


def read_backbone_weights(spec: str | Path) -> BackboneWeights:
    """Read the backbone tensors of ``spec``: a torchvision resnet18 state-dict file, an mttjdt model checkpoint, or
    a packaged model's name.

    ``spec`` is resolved by :func:`mttjdt.model.zoo.resolve_weights` (an existing path wins, else a packaged name,
    SHA-256 checked; InputError listing the packaged names when it is neither). A file in the mttjdt checkpoint
    format is read (again) with :func:`mttjdt.model.checkpoint_file.read_checkpoint`, which validates it; only its
    ``backbone.*`` tensors are kept. InputError for an unreadable file, a foreign format, or a checkpoint without
    backbone tensors.
    """
    from mttjdt.config import from_dict
    from mttjdt.model.checkpoint_file import CHECKPOINT_FORMAT, read_checkpoint
    from mttjdt.model.config import ModelConfig
    from mttjdt.model.zoo import resolve_weights

    path = resolve_weights(spec)
    obj = _torch_load(path)
    if not (isinstance(obj, dict) and obj.get("format") == CHECKPOINT_FORMAT):
        return BackboneWeights(path, "torchvision", _torchvision_state_dict(obj, path))
    ckpt = read_checkpoint(path)
    try:
        width = from_dict(ModelConfig, ckpt["model_config"], where="model_config.").backbone_width
    except (InputError, ValueError, TypeError, KeyError) as exc:
        raise InputError(f"checkpoint of another architecture or version: {exc}", path) from None
    sd = {k[len(BACKBONE_PREFIX):]: v for k, v in ckpt["state_dict"].items() if k.startswith(BACKBONE_PREFIX)}
    if not sd:
        raise InputError(f"the checkpoint has no backbone tensors ({BACKBONE_PREFIX}*)", path)
    return BackboneWeights(path, "mttjdt", sd, backbone_width=width)


def _listed(label: str, items: list[str]) -> str:
    more = f" ... (+{len(items) - _LISTED_KEYS} more)" if len(items) > _LISTED_KEYS else ""
    return f"{label} [{len(items)}]: {', '.join(items[:_LISTED_KEYS])}{more}"


def load_backbone_weights(net: ResNet18, weights: str | Path | BackboneWeights) -> None:
    """Load backbone weights into ``net`` with a strict key and shape check.

    ``weights``: a torchvision ``resnet18`` state-dict file, an mttjdt model checkpoint or packaged model's name
    (its ``backbone.*`` tensors only), or what :func:`read_backbone_weights` read from one of them. Floating-point
    tensors are cast to ``net``'s dtypes (a packaged model's are float16). InputError when the sources' backbone
    does not fit ``net``: a checkpoint of another ``backbone_width`` (naming both widths and the ``--set`` that
    fixes it), or any missing key, unexpected key or shape mismatch (first few of each listed).
    """
    src = weights if isinstance(weights, BackboneWeights) else read_backbone_weights(weights)
    own = net.state_dict()
    width = net.out_channels[0]
    if src.kind == "mttjdt" and src.backbone_width != width:
        raise InputError(
            f"the checkpoint's backbone_width is {src.backbone_width}, the configured backbone_width is {width}: "
            f"use --set model.backbone_width={src.backbone_width} to start from its backbone", src.path)
    sd = src.state_dict
    missing = sorted(set(own) - set(sd))
    unexpected = sorted(set(sd) - set(own))
    wrong = sorted(
        f"{k} (file {tuple(sd[k].shape)}, model {tuple(own[k].shape)})"
        for k in set(own) & set(sd)
        if tuple(sd[k].shape) != tuple(own[k].shape)
    )
    if missing or unexpected or wrong:
        parts = [_listed(label, items) for label, items in
                 (("missing keys", missing), ("unexpected keys", unexpected), ("wrong shapes", wrong)) if items]
        if src.kind == "mttjdt":
            raise InputError("the checkpoint's backbone does not fit: " + "; ".join(parts), src.path)
        hint = "" if width == TORCHVISION_WIDTH else (
            f"; this model's backbone width is {width}, torchvision's is {TORCHVISION_WIDTH}: train with "
            f"--set model.backbone_width={TORCHVISION_WIDTH} to use ImageNet weights")
        raise InputError(
            f"not a torchvision resnet18 state dict (at backbone width {TORCHVISION_WIDTH}): " + "; ".join(parts)
            + hint, src.path)
    net.load_state_dict({k: v.to(own[k].dtype) for k, v in sd.items()}, strict=True)

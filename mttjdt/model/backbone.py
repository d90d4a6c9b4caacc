"""ResNet-18 with torchvision's exact parameter names, and strict loading of a user's ImageNet weights file.

The module tree mirrors ``torchvision.models.resnet18`` (``conv1``, ``bn1``, ``layer1``..``layer4`` of
``BasicBlock`` with ``conv1/bn1/conv2/bn2`` and ``downsample.0/.1``), so ``state_dict()`` keys are identical to
torchvision's. The classifier (``fc``) is not built: a torchvision file's ``fc.weight``/``fc.bias`` are accepted
and dropped by :func:`load_backbone_weights`; every other key must be present with the right shape.

Shapes (width 64, input B x 3 x H x W): C2 (B,64,H/4,W/4), C3 (B,128,H/8,W/8), C4 (B,256,H/16,W/16),
C5 (B,512,H/32,W/32).
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from mttjdt.errors import InputError

__all__ = ["BasicBlock", "ResNet18", "resnet18", "load_backbone_weights", "CLASSIFIER_KEYS"]

#: Keys of torchvision's ImageNet classifier, present in its resnet18 files and not used here.
CLASSIFIER_KEYS = ("fc.weight", "fc.bias")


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
    """A ResNet-18 trunk; ``weights`` = a torchvision-format state-dict file loaded strictly."""
    net = ResNet18(width)
    if weights is not None:
        load_backbone_weights(net, weights)
    return net


def _read_state_dict(path: Path) -> dict:
    if not path.is_file():
        raise InputError("backbone weights file not found", path)
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure is one message
        raise InputError(f"not a readable torch weights file ({type(exc).__name__}: {exc})", path) from None
    if isinstance(obj, dict) and "state_dict" in obj and isinstance(obj["state_dict"], dict):
        obj = obj["state_dict"]
    if not isinstance(obj, dict) or not all(isinstance(v, torch.Tensor) for v in obj.values()):
        raise InputError("expected a state dict (parameter name -> tensor), as torchvision's resnet18 file", path)
    return obj


def load_backbone_weights(net: ResNet18, path: str | Path) -> None:
    """Load a torchvision ``resnet18`` state-dict file into ``net`` with a strict key and shape check.

    A ``module.`` prefix (DataParallel) and torchvision's classifier keys are tolerated; any missing key,
    unexpected key or shape mismatch raises :class:`InputError` listing them (first few of each).
    """
    path = Path(path)
    sd = _read_state_dict(path)
    if sd and all(k.startswith("module.") for k in sd):
        sd = {k[len("module."):]: v for k, v in sd.items()}
    sd = {k: v for k, v in sd.items() if k not in CLASSIFIER_KEYS}
    own = net.state_dict()
    missing = sorted(set(own) - set(sd))
    unexpected = sorted(set(sd) - set(own))
    wrong = sorted(
        f"{k} (file {tuple(sd[k].shape)}, model {tuple(own[k].shape)})"
        for k in set(own) & set(sd)
        if tuple(sd[k].shape) != tuple(own[k].shape)
    )
    if missing or unexpected or wrong:
        parts = []
        for label, items in (("missing keys", missing), ("unexpected keys", unexpected), ("wrong shapes", wrong)):
            if items:
                more = f" ... (+{len(items) - 8} more)" if len(items) > 8 else ""
                parts.append(f"{label} [{len(items)}]: {', '.join(items[:8])}{more}")
        width = own["conv1.weight"].shape[0]
        hint = "" if width == 64 else (f"; this model's backbone width is {width}, torchvision's is 64: train with "
                                       "--set model.backbone_width=64 to use ImageNet weights")
        raise InputError(
            "not a torchvision resnet18 state dict (at backbone width 64): " + "; ".join(parts) + hint, path
        )
    net.load_state_dict({k: v.to(own[k].dtype) for k, v in sd.items()}, strict=True)

"""What a fine-tune leaves fixed (``TrainConfig.freeze``).

- ``"none"``: every parameter learns and the backbone's BatchNorm layers update their running statistics from each
  batch (training mode), as when training from scratch.
- ``"batchnorm"``: the backbone's BatchNorm layers are fixed affine maps, as detectron2's ``FrozenBatchNorm2d``:
  evaluation mode (the running statistics the model came with normalise every batch, and are not updated) and
  their scale and shift do not learn. Every convolution still learns. On the CPU a batch holds 4 pairs, too few
  to estimate per-channel statistics without moving a trained model's.
- ``"backbone"``: the whole backbone is fixed (its BatchNorm layers as above); only the FPN and the head learn,
  and a step skips the backbone's backward pass.

The model's other normalisation layers (the head's GroupNorm) have no running statistics and always learn.
"""

from __future__ import annotations

from torch import nn

from mttjdt.train.config import FREEZE_MODES

__all__ = ["FREEZE_MODES", "apply_freeze", "frozen_modules_to_eval", "frozen_parameter_names"]


def _check(mode: str) -> None:
    if mode not in FREEZE_MODES:
        raise ValueError(f"freeze must be one of {FREEZE_MODES}, got {mode!r}")


def _frozen_batchnorms(model: nn.Module) -> list[nn.BatchNorm2d]:
    return [m for m in model.backbone.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]


def frozen_parameter_names(model: nn.Module, mode: str) -> list[str]:
    """Names (as in ``model.named_parameters()``) of the parameters ``mode`` fixes, in the model's order."""
    _check(mode)
    if mode == "none":
        return []
    if mode == "backbone":
        return [f"backbone.{n}" for n, _ in model.backbone.named_parameters()]
    ids = {id(p) for bn in _frozen_batchnorms(model) for p in bn.parameters()}
    return [n for n, p in model.named_parameters() if id(p) in ids]


def apply_freeze(model: nn.Module, mode: str) -> int:
    """Turn off ``requires_grad`` of what ``mode`` fixes (before the optimizer is built, so it never holds them);
    returns how many parameter tensors were fixed."""
    names = set(frozen_parameter_names(model, mode))
    for n, p in model.named_parameters():
        if n in names:
            p.requires_grad_(False)
    return len(names)


def frozen_modules_to_eval(model: nn.Module, mode: str) -> None:
    """Put the BatchNorm layers ``mode`` fixes in evaluation mode; call after every ``model.train()``."""
    _check(mode)
    if mode != "none":
        for bn in _frozen_batchnorms(model):
            bn.eval()

"""Sigmoid focal loss (Lin et al., RetinaNet; paper eq. (3)), torchvision-ops style."""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["sigmoid_focal_loss"]

_REDUCTIONS = ("none", "mean", "sum")


def sigmoid_focal_loss(
    inputs: torch.Tensor,
    targets: torch.Tensor,
    alpha: float = 0.25,
    gamma: float = 2.0,
    reduction: str = "none",
) -> torch.Tensor:
    """``FL(p_t) = -alpha_t (1 - p_t)^gamma log(p_t)`` element-wise.

    Args:
        inputs: Tensor[...] of logits (any shape; fp16/bf16 are upcast to float32).
        targets: Tensor of the same shape, 1 for the positive class, 0 otherwise (soft targets allowed).
        alpha: weight of positives in (0, 1) (paper 0.25); negatives get 1 - alpha. ``alpha < 0`` disables it.
        gamma: focusing exponent >= 0 (paper 2); 0 gives alpha-balanced cross-entropy.
        reduction: "none" (same shape as inputs), "mean" or "sum".
    Inputs are never modified.
    """
    if reduction not in _REDUCTIONS:
        raise ValueError(f"reduction must be one of {_REDUCTIONS}, got {reduction!r}")
    if inputs.shape != targets.shape:
        raise ValueError(f"inputs {tuple(inputs.shape)} and targets {tuple(targets.shape)} must have one shape")
    if gamma < 0:
        raise ValueError("gamma must be >= 0")
    x = inputs.float()
    t = targets.float()
    p = torch.sigmoid(x)
    ce = F.binary_cross_entropy_with_logits(x, t, reduction="none")
    p_t = p * t + (1 - p) * (1 - t)
    loss = ce * (1 - p_t) ** gamma
    if alpha >= 0:
        loss = (alpha * t + (1 - alpha) * (1 - t)) * loss
    if reduction == "mean":
        return loss.mean() if loss.numel() else loss.sum()
    if reduction == "sum":
        return loss.sum()
    return loss

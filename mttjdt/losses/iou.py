"""Box regression losses on paired-up boxes: IoU, GIoU, CIoU (standard) and the paper's CIoU (eqs. (4)-(6)).

All take ``Tensor[N, 4]`` boxes in ``(x1, y1, x2, y2)`` with ``boxes1[i]`` compared to ``boxes2[i]``
(``boxes1`` = prediction, ``boxes2`` = target); fp16/bf16 inputs are computed in float32; ``eps`` guards every
division; inputs are never modified.

Paper CIoU (eq. (4)): ``L = 1 - IoU + rho^2(b, b_gt) / c^2 + alpha * v`` with
``v = 4/pi^2 (atan(w_gt/h_gt) - atan(w/h))^2`` (eq. (5), w/h of the predicted and target boxes, as in the CIoU
paper) and ``alpha = 0 if IoU < 0.5 else v / ((1 - IoU) + v)`` (eq. (6)). The standard CIoU (Zheng et al.) uses
``alpha = v / ((1 - IoU) + v)`` at every IoU. In both, alpha is treated as a constant (no gradient), as in the
CIoU paper and torchvision.
"""

from __future__ import annotations

import math

import torch

__all__ = ["box_iou_pairwise", "iou_loss", "giou_loss", "ciou_loss", "box_regression_loss", "REG_LOSSES"]

_REDUCTIONS = ("none", "mean", "sum")
#: Names accepted by :func:`box_regression_loss`.
REG_LOSSES = ("ciou_paper", "ciou", "giou", "iou")


def _check(boxes1: torch.Tensor, boxes2: torch.Tensor, reduction: str) -> tuple[torch.Tensor, torch.Tensor]:
    if reduction not in _REDUCTIONS:
        raise ValueError(f"reduction must be one of {_REDUCTIONS}, got {reduction!r}")
    if boxes1.ndim != 2 or boxes1.shape[-1] != 4 or boxes1.shape != boxes2.shape:
        raise ValueError(f"expected two Tensor[N, 4] of one shape, got {tuple(boxes1.shape)} and {tuple(boxes2.shape)}")
    return boxes1.float(), boxes2.float()


def _reduce(loss: torch.Tensor, reduction: str) -> torch.Tensor:
    if reduction == "mean":
        return loss.mean() if loss.numel() else loss.sum()
    if reduction == "sum":
        return loss.sum()
    return loss


def _iou_parts(b1: torch.Tensor, b2: torch.Tensor, eps: float):
    x1, y1, x2, y2 = b1.unbind(-1)
    gx1, gy1, gx2, gy2 = b2.unbind(-1)
    w1, h1 = (x2 - x1).clamp(min=0), (y2 - y1).clamp(min=0)
    w2, h2 = (gx2 - gx1).clamp(min=0), (gy2 - gy1).clamp(min=0)
    iw = (torch.minimum(x2, gx2) - torch.maximum(x1, gx1)).clamp(min=0)
    ih = (torch.minimum(y2, gy2) - torch.maximum(y1, gy1)).clamp(min=0)
    inter = iw * ih
    union = w1 * h1 + w2 * h2 - inter
    iou = inter / (union + eps)
    # smallest enclosing box
    cw = torch.maximum(x2, gx2) - torch.minimum(x1, gx1)
    ch = torch.maximum(y2, gy2) - torch.minimum(y1, gy1)
    return iou, union, (w1, h1, w2, h2), (cw, ch)


def box_iou_pairwise(boxes1: torch.Tensor, boxes2: torch.Tensor, eps: float = 1e-7) -> torch.Tensor:
    """IoU of ``boxes1[i]`` with ``boxes2[i]``: Tensor[N] (float32)."""
    b1, b2 = _check(boxes1, boxes2, "none")
    return _iou_parts(b1, b2, eps)[0]


def iou_loss(boxes1: torch.Tensor, boxes2: torch.Tensor, reduction: str = "none", eps: float = 1e-7) -> torch.Tensor:
    """``1 - IoU``."""
    b1, b2 = _check(boxes1, boxes2, reduction)
    return _reduce(1 - _iou_parts(b1, b2, eps)[0], reduction)


def giou_loss(boxes1: torch.Tensor, boxes2: torch.Tensor, reduction: str = "none", eps: float = 1e-7) -> torch.Tensor:
    """``1 - GIoU = 1 - IoU + (C - U) / C`` with C the enclosing box's area (Rezatofighi et al.)."""
    b1, b2 = _check(boxes1, boxes2, reduction)
    iou, union, _, (cw, ch) = _iou_parts(b1, b2, eps)
    area_c = cw * ch
    return _reduce(1 - iou + (area_c - union) / (area_c + eps), reduction)


def ciou_loss(
    boxes1: torch.Tensor,
    boxes2: torch.Tensor,
    reduction: str = "none",
    eps: float = 1e-7,
    variant: str = "paper",
    alpha_iou_threshold: float = 0.5,
) -> torch.Tensor:
    """Complete-IoU loss, eq. (4). ``variant="paper"``: alpha = 0 below ``alpha_iou_threshold`` (eq. (6), 0.5);
    ``variant="standard"``: alpha = v / (1 - IoU + v) everywhere. Returns Tensor[N] for reduction "none".
    """
    if variant not in ("paper", "standard"):
        raise ValueError(f"variant must be 'paper' or 'standard', got {variant!r}")
    b1, b2 = _check(boxes1, boxes2, reduction)
    iou, _, (w1, h1, w2, h2), (cw, ch) = _iou_parts(b1, b2, eps)
    c2 = cw**2 + ch**2 + eps
    rho2 = ((b1[:, 0] + b1[:, 2]) - (b2[:, 0] + b2[:, 2])) ** 2 / 4 + ((b1[:, 1] + b1[:, 3]) - (b2[:, 1] + b2[:, 3])) ** 2 / 4
    v = (4 / math.pi**2) * (torch.atan(w2 / (h2 + eps)) - torch.atan(w1 / (h1 + eps))) ** 2
    with torch.no_grad():
        alpha = v / ((1 - iou) + v + eps)
        if variant == "paper":
            alpha = torch.where(iou < alpha_iou_threshold, torch.zeros_like(alpha), alpha)
    return _reduce(1 - iou + rho2 / c2 + alpha * v, reduction)


def box_regression_loss(kind: str, boxes1: torch.Tensor, boxes2: torch.Tensor, reduction: str = "none", eps: float = 1e-7) -> torch.Tensor:
    """Dispatch by name: "ciou_paper", "ciou" (standard), "giou", "iou"."""
    if kind == "ciou_paper":
        return ciou_loss(boxes1, boxes2, reduction, eps, variant="paper")
    if kind == "ciou":
        return ciou_loss(boxes1, boxes2, reduction, eps, variant="standard")
    if kind == "giou":
        return giou_loss(boxes1, boxes2, reduction, eps)
    if kind == "iou":
        return iou_loss(boxes1, boxes2, reduction, eps)
    raise ValueError(f"unknown regression loss {kind!r}; expected one of {REG_LOSSES}")

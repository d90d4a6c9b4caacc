"""Losses of MTTJDT: pure functions with shape contracts (torchvision-ops style) and the eq. (7) multi-loss.

``sigmoid_focal_loss(inputs, targets, alpha=0.25, gamma=2, reduction)``; ``ciou_loss(boxes1, boxes2, reduction,
eps, variant="paper"|"standard")``, ``giou_loss``, ``iou_loss``, ``box_iou_pairwise`` on Tensor[N, 4] xyxy;
``assign_targets`` (positive sampling, BM or M1 ``get_point``); ``mttjdt_loss`` + ``LossConfig`` (eq. (7), both
readings of its alpha/beta).
"""

from mttjdt.losses.focal import sigmoid_focal_loss
from mttjdt.losses.iou import REG_LOSSES, box_iou_pairwise, box_regression_loss, ciou_loss, giou_loss, iou_loss
from mttjdt.losses.multi import LossConfig, decode_distances, loss_weights, mttjdt_loss
from mttjdt.losses.targets import TargetConfig, assign_targets, level_size_ranges

__all__ = [
    "sigmoid_focal_loss",
    "ciou_loss",
    "giou_loss",
    "iou_loss",
    "box_iou_pairwise",
    "box_regression_loss",
    "REG_LOSSES",
    "LossConfig",
    "TargetConfig",
    "loss_weights",
    "mttjdt_loss",
    "assign_targets",
    "level_size_ranges",
    "decode_distances",
]

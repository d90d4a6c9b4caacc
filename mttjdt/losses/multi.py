"""The multi-task loss of MTTJDT (paper eq. (7)) over a batch of frame pairs.

``L = w_cls / N_pos * sum FL(cls) + w_reg / N_pos * sum L_reg(t-1, t) + w_id * L_id + w_ctr * L_ctr`` where
eq. (7) gives ``w_cls = 1 / alpha^2`` and ``w_reg = 1 / beta^2`` with the paper's alpha = 0.33, beta = 3.33
(``weight_reading="literal"``: 9.18 and 0.090). The text also calls 0.33 and 3.33 "the weight scales" of the two
losses, i.e. ``w_cls = alpha``, ``w_reg = beta`` (``weight_reading="plain"``: 0.33 and 3.33); both are selectable.

- ``L_cls``: sigmoid focal loss over every (location, class) with ``cls_weight`` > 0 (ignored regions excluded).
- ``L_reg``: the regression loss (M1: paper CIoU; BM: GIoU, weighted by the centre-ness target as FCOS) of the
  decoded t box and, where the pair is valid, the t-1 box, against the targets; summed and divided by N_pos (BM:
  by the sum of centre-ness weights).
- ``L_id``: binary cross-entropy of the ID-verification logit on positives with an ID target, mean.
- ``L_ctr``: the quality output's binary cross-entropy on positives, mean: against the FCOS centre-ness target
  (BM), or, with ``quality="iou"`` (``ModelConfig.iou_quality``, not in the paper), against the IoU of the
  location's decoded frame-t box with its ground truth (the box detached: the IoU is a target, not a path for
  the regression's gradient). M1 without IoU quality trains no quality output.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import torch
import torch.nn.functional as F

from mttjdt.losses.focal import sigmoid_focal_loss
from mttjdt.losses.iou import REG_LOSSES, box_iou_pairwise, box_regression_loss
from mttjdt.losses.targets import TargetConfig

__all__ = ["LossConfig", "loss_weights", "mttjdt_loss", "decode_distances"]


@dataclass(frozen=True)
class LossConfig:
    """Loss settings; every weight is a named field."""

    #: Focal loss alpha (paper eq. (3): 0.25). Raising it weights positives more.
    focal_alpha: float = 0.25
    #: Focal loss gamma (paper: 2). Raising it down-weights easy examples more.
    focal_gamma: float = 2.0
    #: The alpha of eq. (7) (paper: 0.33).
    scale_alpha: float = 0.33
    #: The beta of eq. (7) (paper: 3.33).
    scale_beta: float = 3.33
    #: "literal": weights 1/alpha^2 and 1/beta^2 as eq. (7) is written; "plain": alpha and beta as plain weights.
    weight_reading: Literal["literal", "plain"] = "literal"
    #: Regression loss: "auto" = paper CIoU for M1 (get_point) models, GIoU for BM; or one of REG_LOSSES.
    reg_loss: Literal["auto", "ciou_paper", "ciou", "giou", "iou"] = "auto"
    #: Weight of the t-1 box's regression relative to the t box's. 0 trains detection only.
    prev_reg_weight: float = 1.0
    #: Weight of the ID-verification BCE.
    id_weight: float = 1.0
    #: Weight of the quality BCE (centre-ness for BM, IoU for ``iou_quality`` models).
    ctr_weight: float = 1.0
    #: Positive sampling (centre region, pair reliability, level ranges).
    targets: TargetConfig = field(default_factory=TargetConfig)

    def __post_init__(self):
        if self.scale_alpha <= 0 or self.scale_beta <= 0:
            raise ValueError("scale_alpha and scale_beta must be > 0")
        if self.reg_loss != "auto" and self.reg_loss not in REG_LOSSES:
            raise ValueError(f"reg_loss must be 'auto' or one of {REG_LOSSES}")
        if min(self.prev_reg_weight, self.id_weight, self.ctr_weight) < 0:
            raise ValueError("loss weights must be >= 0")


def loss_weights(cfg: LossConfig) -> tuple[float, float]:
    """(w_cls, w_reg) of eq. (7) under the configured reading."""
    if cfg.weight_reading == "literal":
        return 1.0 / cfg.scale_alpha**2, 1.0 / cfg.scale_beta**2
    if cfg.weight_reading == "plain":
        return cfg.scale_alpha, cfg.scale_beta
    raise ValueError(f"unknown weight_reading {cfg.weight_reading!r}")


def decode_distances(points: torch.Tensor, dist: torch.Tensor) -> torch.Tensor:
    """Points [P, 2] and distances [P, 4] (l, t, r, b) -> boxes [P, 4] xyxy (torch twin of distance2bbox)."""
    return torch.stack([points[:, 0] - dist[:, 0], points[:, 1] - dist[:, 1], points[:, 0] + dist[:, 2], points[:, 1] + dist[:, 3]], dim=1)


def mttjdt_loss(
    raw: dict[str, torch.Tensor],
    targets: list[dict[str, torch.Tensor]],
    points: torch.Tensor,
    cfg: LossConfig,
    get_point: bool,
    quality: Literal["auto", "centerness", "iou", "none"] = "auto",
) -> tuple[torch.Tensor, dict[str, float]]:
    """Total loss (scalar tensor) and its terms (floats) for raw outputs [B, L, *] and B per-image targets.

    ``quality``: target of the quality output ("auto" = centre-ness for BM, none for M1; pass
    ``ModelConfig.quality_target`` for models with ``iou_quality``).
    """
    if quality == "auto":
        quality = "none" if get_point else "centerness"
    if quality not in ("centerness", "iou", "none"):
        raise ValueError(f"quality: expected 'auto', 'centerness', 'iou' or 'none', got {quality!r}")
    cls = raw["cls_logits"].float()  # (B, L, C)
    b, n_loc, n_cls = cls.shape
    if len(targets) != b:
        raise ValueError(f"{len(targets)} targets for a batch of {b}")
    labels = torch.stack([t["labels"] for t in targets])  # (B, L)
    cls_w = torch.stack([t["cls_weight"] for t in targets])  # (B, L)
    onehot = torch.zeros_like(cls)
    pos = labels >= 0
    onehot[pos, labels[pos]] = 1.0
    n_pos = max(int(pos.sum()), 1)
    w_cls, w_reg = loss_weights(cfg)
    fl = sigmoid_focal_loss(cls, onehot, cfg.focal_alpha, cfg.focal_gamma, reduction="none")  # (B, L, C)
    l_cls = (fl * cls_w[..., None]).sum() / n_pos

    kind = cfg.reg_loss if cfg.reg_loss != "auto" else ("ciou_paper" if get_point else "giou")
    reg = raw["reg"].float()  # (B, L, 8)
    reg_t = torch.stack([t["reg_target"] for t in targets])  # (B, L, 8)
    mask = torch.stack([t["reg_mask"] for t in targets])  # (B, L, 2)
    ctr_t = torch.stack([t["ctr_target"] for t in targets])  # (B, L)
    pts = points.float()[None].expand(b, n_loc, 2)
    zero = cls.sum() * 0.0
    l_reg = zero
    iou_t = None  # (P,) IoU of each positive's decoded t box with its GT (quality="iou")
    if pos.any():
        weight = ctr_t[pos] if not get_point else torch.ones_like(ctr_t[pos])
        norm = weight.sum().clamp(min=1e-6) if not get_point else float(n_pos)
        p = pts[pos]  # (P, 2)
        for frame, fw in ((1, 1.0), (0, cfg.prev_reg_weight)):
            m = mask[pos][:, frame]
            if fw == 0 or not m.any():
                continue
            sl = slice(4 * frame, 4 * frame + 4)
            pred = decode_distances(p[m], reg[pos][m][:, sl])
            tgt = decode_distances(p[m], reg_t[pos][m][:, sl])
            lr = box_regression_loss(kind, pred, tgt)
            l_reg = l_reg + fw * (lr * weight[m]).sum() / norm
            if frame == 1 and quality == "iou":
                iou_t = torch.zeros(m.shape[0], device=reg.device)
                iou_t[m] = box_iou_pairwise(pred.detach(), tgt)
    id_t = torch.stack([t["id_target"] for t in targets])
    id_m = torch.stack([t["id_mask"] for t in targets]) * pos.float()
    l_id = zero
    if id_m.sum() > 0:
        bce = F.binary_cross_entropy_with_logits(raw["id_logits"].float()[..., 0], id_t, reduction="none")
        l_id = (bce * id_m).sum() / id_m.sum()
    l_ctr = zero
    if quality == "centerness" and pos.any():
        l_ctr = F.binary_cross_entropy_with_logits(raw["ctr"].float()[..., 0][pos], ctr_t[pos], reduction="mean")
    elif quality == "iou" and iou_t is not None:
        l_ctr = F.binary_cross_entropy_with_logits(raw["ctr"].float()[..., 0][pos], iou_t, reduction="mean")
    total = w_cls * l_cls + w_reg * l_reg + cfg.id_weight * l_id + cfg.ctr_weight * l_ctr
    # every output takes part in the graph (zero weight where unused, e.g. centre-ness under M1), so DDP sees a
    # gradient for every parameter
    total = total + 0.0 * sum(v.float().mean() for v in raw.values())
    terms = {"cls": float(l_cls.detach()), "reg": float(l_reg.detach()), "id": float(l_id.detach()),
             "ctr": float(l_ctr.detach()), "npos": float(n_pos)}
    return total, terms

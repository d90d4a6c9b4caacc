"""Training targets of FCOSx: which locations are positives for which paired ground-truth object.

Legend: L = locations (all levels), M = objects of the pair, K = ignored regions.

Inputs per image: ``points`` Tensor[L, 2] xy, ``strides`` Tensor[L], ``gt_pairs_xyxy`` Tensor[M, 2, 4] (axis 1 =
t-1, t), ``gt_present`` Tensor[M, 2] bool (object visible in that frame), ``gt_classes`` Tensor[M] model classes
0..9, ``ignored_xyxy`` Tensor[K, 4] (regions of frame t where nothing is trained).

Positives are chosen on the frame-t box (the detections of frame t feed the tracker; the t-1 box is the link):
- BM (``get_point=False``, standard FCOS): the location lies inside the box and its largest distance to a side
  falls in its level's size range (FCOS: (0, 64], (64, 128], (128, inf) for strides 8, 16, 32).
- M1 (``get_point=True``): as BM, but only inside the centre region ``|x - cx| <= r, |y - cy| <= r`` with
  ``r = center_region_px`` (paper: 24 px); and pairs whose centres move more than ``pair_max_center_shift_px``
  (paper: 24 px) between t-1 and t are unreliable: their t-1 regression and ID target are disregarded.
- A location claimed by several objects goes to the smallest (FCOS). An object left with no positive location
  (smaller than the stride) gets the free stride-8 location nearest its centre when ``ensure_one_positive``.

Objects present in only one frame: an object only in t is a positive (class + t box) with ID target 0 (no
pair) and no t-1 regression; an object only in t-1 has left the scene: it is no detection of frame t and
contributes nothing (its locations are background). Locations of frame t inside an ignored region that are not
positives get no classification loss.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

__all__ = ["TargetConfig", "assign_targets", "level_size_ranges"]


@dataclass(frozen=True)
class TargetConfig:
    """Positive sampling settings (see the module docstring)."""

    #: M1 centre-region half-size in input pixels (paper: 24). Raising it makes more, lower-quality positives.
    center_region_px: float = 24.0
    #: M1: pairs whose box centres move further than this between t-1 and t are unreliable (paper: 24 px).
    pair_max_center_shift_px: float = 24.0
    #: A level of stride s takes objects whose largest location-to-side distance is in (s_prev * f, s * f]
    #: (FCOS: f = 8 -> 64, 128). Raising it pushes objects to finer levels.
    size_bound_factor: float = 8.0
    #: Give every object at least one positive (the free stride-min location nearest its centre).
    ensure_one_positive: bool = True

    def __post_init__(self):
        if self.center_region_px <= 0 or self.pair_max_center_shift_px <= 0 or self.size_bound_factor <= 0:
            raise ValueError("center_region_px, pair_max_center_shift_px and size_bound_factor must be > 0")


def level_size_ranges(strides: torch.Tensor, factor: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-location (lo, hi] bounds of the largest regression distance, Tensor[L] each."""
    levels = torch.unique(strides)  # sorted ascending
    lo = torch.zeros_like(strides, dtype=torch.float32)
    hi = torch.full_like(strides, float("inf"), dtype=torch.float32)
    for k, s in enumerate(levels.tolist()):
        sel = strides == s
        if k > 0:
            lo[sel] = levels[k - 1].item() * factor
        if k < len(levels) - 1:
            hi[sel] = s * factor
    return lo, hi


def _inside(points: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
    """(L, 2) points in (K, 4) boxes -> (L, K) bool."""
    x, y = points[:, 0:1], points[:, 1:2]
    return (x > boxes[None, :, 0]) & (x < boxes[None, :, 2]) & (y > boxes[None, :, 1]) & (y < boxes[None, :, 3])


def assign_targets(
    points: torch.Tensor,
    strides: torch.Tensor,
    gt_pairs_xyxy: torch.Tensor,
    gt_present: torch.Tensor,
    gt_classes: torch.Tensor,
    ignored_xyxy: torch.Tensor | None,
    cfg: TargetConfig,
    get_point: bool,
) -> dict[str, torch.Tensor]:
    """Targets of one image. Returns (all float32 / int64, on the points' device):

    ``labels`` [L] class 0..C-1 or -1 (background); ``matched`` [L] object index or -1; ``cls_weight`` [L] (0 in
    ignored regions); ``reg_target`` [L, 8] distances (t-1 then t); ``reg_mask`` [L, 2] (t-1 valid, t valid);
    ``id_target`` [L], ``id_mask`` [L]; ``ctr_target`` [L] FCOS centre-ness of the t box (0 for negatives).
    """
    pts = points.float()
    n_loc = pts.shape[0]
    dev = pts.device
    gt = gt_pairs_xyxy.float().reshape(-1, 2, 4)  # (M, 2, 4)
    present = gt_present.bool().reshape(-1, 2)  # (M, 2)
    classes = gt_classes.long().reshape(-1)
    labels = torch.full((n_loc,), -1, dtype=torch.long, device=dev)
    matched = torch.full((n_loc,), -1, dtype=torch.long, device=dev)
    reg_target = torch.zeros((n_loc, 8), device=dev)
    reg_mask = torch.zeros((n_loc, 2), dtype=torch.bool, device=dev)
    id_target = torch.zeros(n_loc, device=dev)
    id_mask = torch.zeros(n_loc, device=dev)
    ctr_target = torch.zeros(n_loc, device=dev)
    cls_weight = torch.ones(n_loc, device=dev)

    cur_idx = torch.nonzero(present[:, 1], as_tuple=False).reshape(-1)  # objects present at t
    if cur_idx.numel():
        boxes = gt[cur_idx, 1]  # (M', 4)
        x, y = pts[:, 0:1], pts[:, 1:2]  # (L, 1)
        ltrb = torch.stack([x - boxes[None, :, 0], y - boxes[None, :, 1], boxes[None, :, 2] - x, boxes[None, :, 3] - y], dim=2)  # (L, M', 4)
        inside = ltrb.min(dim=2).values > 0  # (L, M')
        lo, hi = level_size_ranges(strides.to(dev), cfg.size_bound_factor)
        maxd = ltrb.max(dim=2).values
        ok = inside & (maxd > lo[:, None]) & (maxd <= hi[:, None])
        if get_point:
            cx = 0.5 * (boxes[:, 0] + boxes[:, 2])
            cy = 0.5 * (boxes[:, 1] + boxes[:, 3])
            r = cfg.center_region_px
            ok &= ((x - cx[None]).abs() <= r) & ((y - cy[None]).abs() <= r)
        area = ((boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1]))[None].expand(n_loc, -1)  # (L, M')
        cost = torch.where(ok, area, torch.full_like(area, float("inf")))
        best_cost, best = cost.min(dim=1)  # (L,)
        pos = torch.isfinite(best_cost)
        assign = torch.where(pos, best, torch.full_like(best, -1))
        if cfg.ensure_one_positive:
            smin = strides.min()
            fine = torch.nonzero(strides.to(dev) == smin, as_tuple=False).reshape(-1)
            has = torch.zeros(len(cur_idx), dtype=torch.bool, device=dev)
            has[assign[pos]] = True
            centers = 0.5 * (boxes[:, :2] + boxes[:, 2:])  # (M', 2)
            # smallest objects first, so they pick before larger ones
            for j in torch.argsort(area[0]).tolist():
                if has[j]:
                    continue
                d = ((pts[fine] - centers[j]) ** 2).sum(dim=1)
                d[assign[fine] >= 0] = float("inf")
                k = int(torch.argmin(d))
                if torch.isfinite(d[k]):
                    assign[fine[k]] = j
                    has[j] = True
            pos = assign >= 0
        pi = torch.nonzero(pos, as_tuple=False).reshape(-1)  # positive locations
        if pi.numel():
            obj = cur_idx[assign[pi]]  # object index per positive
            matched[pi] = obj
            labels[pi] = classes[obj]
            p = pts[pi]
            bt = gt[obj, 1]
            bp = gt[obj, 0]
            d_t = torch.stack([p[:, 0] - bt[:, 0], p[:, 1] - bt[:, 1], bt[:, 2] - p[:, 0], bt[:, 3] - p[:, 1]], dim=1)
            d_p = torch.stack([p[:, 0] - bp[:, 0], p[:, 1] - bp[:, 1], bp[:, 2] - p[:, 0], bp[:, 3] - p[:, 1]], dim=1)
            reg_target[pi] = torch.cat([d_p, d_t], dim=1)  # (P, 8)
            both = present[obj, 0]
            reliable = torch.ones_like(both)
            if get_point:
                shift = (0.5 * (bt[:, :2] + bt[:, 2:]) - 0.5 * (bp[:, :2] + bp[:, 2:])).norm(dim=1)
                reliable = shift <= cfg.pair_max_center_shift_px
            reg_mask[pi, 1] = True
            reg_mask[pi, 0] = both & reliable
            id_target[pi] = both.float()
            id_mask[pi] = (~both | reliable).float()
            lr = d_t[:, [0, 2]].clamp(min=0)
            tb = d_t[:, [1, 3]].clamp(min=0)
            ctr = (lr.min(dim=1).values / lr.max(dim=1).values.clamp(min=1e-6)) * (
                tb.min(dim=1).values / tb.max(dim=1).values.clamp(min=1e-6))
            ctr_target[pi] = ctr.clamp(min=0).sqrt()
    if ignored_xyxy is not None and ignored_xyxy.numel():
        in_ign = _inside(pts, ignored_xyxy.float().reshape(-1, 4)).any(dim=1)  # (L,)
        cls_weight[in_ign & (labels < 0)] = 0.0
    return {
        "labels": labels,
        "matched": matched,
        "cls_weight": cls_weight,
        "reg_target": reg_target,
        "reg_mask": reg_mask,
        "id_target": id_target,
        "id_mask": id_mask,
        "ctr_target": ctr_target,
    }

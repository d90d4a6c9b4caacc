"""Positive sampling (BM vs M1), one-frame objects, unreliable pairs, ignored regions in the multi-loss."""

import numpy as np
import pytest
import torch

from mttjdt.losses import LossConfig, TargetConfig, assign_targets, mttjdt_loss
from mttjdt.model import ModelConfig, compute_locations

CFG = ModelConfig(backbone_width=16, fpn_channels=16)


def _locs(hw=(128, 128)):
    p, s = compute_locations(CFG, hw)
    return torch.from_numpy(p), torch.from_numpy(s)


def test_bm_positives_inside_box_m1_only_centre_region():
    pts, st = _locs((256, 256))
    box = torch.tensor([[[8.0, 8, 120, 60], [8, 8, 120, 60]]])  # 112 x 52, centre (64, 34)
    pres = torch.ones(1, 2, dtype=torch.bool)
    cls = torch.tensor([3])
    bm = assign_targets(pts, st, box, pres, cls, None, TargetConfig(), get_point=False)
    m1 = assign_targets(pts, st, box, pres, cls, None, TargetConfig(), get_point=True)
    pb, pm = bm["labels"] >= 0, m1["labels"] >= 0
    assert pm.sum() > 0 and pb.sum() > pm.sum()
    assert bool((pm & ~pb).sum() == 0)  # M1 positives are a subset
    p = pts[pm]
    assert (p[:, 0] - 64).abs().max() <= 24 and (p[:, 1] - 34).abs().max() <= 24
    # independently: every BM positive lies inside the box, and max distance within its level's range
    q, s = pts[pb], st[pb]
    d = torch.stack([q[:, 0] - 8, q[:, 1] - 8, 120 - q[:, 0], 60 - q[:, 1]], 1)
    assert (d > 0).all()
    mx = d.max(1).values
    lo = torch.where(s == 8, 0.0, torch.where(s == 16, 64.0, 128.0))
    hi = torch.where(s == 8, 64.0, torch.where(s == 16, 128.0, float("inf")))
    assert ((mx > lo) & (mx <= hi)).all()
    assert (bm["labels"][pb] == 3).all()
    # regression targets are the distances to both frames' boxes
    assert torch.allclose(bm["reg_target"][pb][:, 4:], d)


def test_tiny_object_gets_one_positive():
    pts, st = _locs()
    box = torch.tensor([[[9.0, 9, 11, 11], [9, 9, 11, 11]]])  # 2x2 px, no location inside
    t = assign_targets(pts, st, box, torch.ones(1, 2, dtype=torch.bool), torch.tensor([0]), None, TargetConfig(), True)
    assert int((t["labels"] >= 0).sum()) == 1
    t2 = assign_targets(pts, st, box, torch.ones(1, 2, dtype=torch.bool), torch.tensor([0]), None,
                        TargetConfig(ensure_one_positive=False), True)
    assert int((t2["labels"] >= 0).sum()) == 0


def test_one_frame_objects_and_unreliable_pairs():
    pts, st = _locs()
    boxes = torch.tensor([
        [[0.0, 0, 0, 0], [10, 10, 40, 40]],  # only in t: positive, ID target 0, no t-1 regression
        [[60, 60, 90, 90], [0, 0, 0, 0]],  # only in t-1: nothing
        [[50, 10, 80, 40], [90, 10, 120, 40]],  # moved 40 px > 24: unreliable under M1
        [[10, 80, 40, 110], [12, 80, 42, 110]],  # a good pair
    ])
    pres = torch.tensor([[False, True], [True, False], [True, True], [True, True]])
    t = assign_targets(pts, st, boxes, pres, torch.tensor([0, 1, 2, 3]), None, TargetConfig(), get_point=True)
    m = t["matched"]
    assert (m == 1).sum() == 0
    a = m == 0
    assert a.any() and (t["id_target"][a] == 0).all() and (t["id_mask"][a] == 1).all()
    assert (~t["reg_mask"][a][:, 0]).all() and t["reg_mask"][a][:, 1].all()
    u = m == 2
    assert u.any() and (t["id_mask"][u] == 0).all() and (~t["reg_mask"][u][:, 0]).all()
    g = m == 3
    assert (t["id_target"][g] == 1).all() and t["reg_mask"][g].all()
    # BM has no reliability rule
    tb = assign_targets(pts, st, boxes, pres, torch.tensor([0, 1, 2, 3]), None, TargetConfig(), get_point=False)
    assert (tb["id_mask"][tb["matched"] == 2] == 1).all()


def _raw(n_loc, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {
        "cls_logits": torch.randn(1, n_loc, 10, generator=g),
        "id_logits": torch.randn(1, n_loc, 1, generator=g),
        "reg": torch.rand(1, n_loc, 8, generator=g) * 20 + 1,
        "ctr": torch.randn(1, n_loc, 1, generator=g),
    }


def test_ignored_regions_contribute_no_loss():
    pts, st = _locs()
    boxes = torch.tensor([[[10.0, 10, 40, 40], [12, 10, 42, 40]]])
    pres = torch.ones(1, 2, dtype=torch.bool)
    ign = torch.tensor([[70.0, 70, 128, 128]])
    cfg = LossConfig()
    t_ign = assign_targets(pts, st, boxes, pres, torch.tensor([2]), ign, cfg.targets, True)
    t_no = assign_targets(pts, st, boxes, pres, torch.tensor([2]), None, cfg.targets, True)
    inside = (pts[:, 0] > 70) & (pts[:, 1] > 70)
    assert (t_ign["cls_weight"][inside] == 0).all() and (t_ign["cls_weight"][~inside] == 1).all()
    raw = _raw(len(pts))
    raw2 = {k: v.clone() for k, v in raw.items()}
    raw2["cls_logits"][0, inside] = 25.0  # confident false positives inside the ignored region
    l1, _ = mttjdt_loss(raw, [t_ign], pts, cfg, True)
    l2, _ = mttjdt_loss(raw2, [t_ign], pts, cfg, True)
    assert l1.item() == pytest.approx(l2.item(), rel=1e-6)
    l3, _ = mttjdt_loss(raw2, [t_no], pts, cfg, True)
    assert l3.item() > l1.item() + 1.0


def test_multi_loss_reference_and_perfect_regression():
    pts, st = _locs()
    boxes = torch.tensor([[[10.0, 10, 40, 40], [12, 10, 42, 40]]])
    pres = torch.ones(1, 2, dtype=torch.bool)
    cfg = LossConfig(weight_reading="plain")
    t = assign_targets(pts, st, boxes, pres, torch.tensor([2]), None, cfg.targets, True)
    raw = _raw(len(pts))
    raw["reg"][0] = t["reg_target"].clamp(min=0.5)
    pos = t["labels"] >= 0
    raw["reg"][0, pos] = t["reg_target"][pos]
    total, terms = mttjdt_loss(raw, [t], pts, cfg, True)
    assert terms["reg"] == pytest.approx(0.0, abs=1e-4)
    # independent focal sum / N_pos
    x = raw["cls_logits"][0].double()
    y = torch.zeros_like(x)
    y[pos, 2] = 1
    p = torch.sigmoid(x)
    fl = -(0.25 * y * (1 - p) ** 2 * torch.log(p) + 0.75 * (1 - y) * p**2 * torch.log(1 - p))
    assert terms["cls"] == pytest.approx(float(fl.sum() / pos.sum()), rel=1e-4)
    bce = torch.nn.functional.binary_cross_entropy_with_logits(raw["id_logits"][0, pos, 0], torch.ones(int(pos.sum())))
    assert terms["id"] == pytest.approx(float(bce), rel=1e-4)
    assert total.item() == pytest.approx(0.33 * terms["cls"] + 3.33 * terms["reg"] + terms["id"], rel=1e-4)
    lit, tl = mttjdt_loss(raw, [t], pts, LossConfig(weight_reading="literal"), True)
    assert lit.item() == pytest.approx(terms["cls"] / 0.33**2 + terms["reg"] / 3.33**2 + terms["id"], rel=1e-4)


def test_no_objects_is_finite():
    pts, st = _locs()
    t = assign_targets(pts, st, torch.zeros(0, 2, 4), torch.zeros(0, 2, dtype=torch.bool), torch.zeros(0, dtype=torch.long),
                       None, TargetConfig(), True)
    assert (t["labels"] < 0).all()
    raw = _raw(len(pts))
    raw["cls_logits"].requires_grad_(True)
    loss, terms = mttjdt_loss(raw, [t], pts, LossConfig(), True)
    loss.backward()
    assert np.isfinite(loss.item()) and terms["reg"] == 0.0


def test_iou_quality_target_is_the_iou_of_the_decoded_box():
    pts, st = _locs()
    boxes = torch.tensor([[[10.0, 10, 40, 40], [12, 10, 42, 40]]])  # 30 x 30 at t
    pres = torch.ones(1, 2, dtype=torch.bool)
    cfg = LossConfig(weight_reading="plain")
    t = assign_targets(pts, st, boxes, pres, torch.tensor([2]), None, cfg.targets, True)
    pos = t["labels"] >= 0
    raw = _raw(len(pts))
    # every positive predicts its t box 6 px too wide on the right: (l, t, r + 6, b)
    raw["reg"][0, pos] = t["reg_target"][pos] + torch.tensor([0.0, 0, 0, 0, 0, 0, 6, 0])
    raw["ctr"][0, pos, 0] = torch.linspace(-1, 1, int(pos.sum()))
    _, terms = mttjdt_loss(raw, [t], pts, cfg, True, quality="iou")
    iou = 30 * 30 / (36 * 30)  # hand-computed: the predicted box contains the GT box
    want = torch.nn.functional.binary_cross_entropy_with_logits(raw["ctr"][0, pos, 0], torch.full((int(pos.sum()),), iou))
    assert terms["ctr"] == pytest.approx(float(want), rel=1e-5)
    # M1 without IoU quality trains no quality output; BM trains centre-ness
    assert mttjdt_loss(raw, [t], pts, cfg, True)[1]["ctr"] == 0.0
    assert mttjdt_loss(raw, [t], pts, cfg, True, quality="none")[1]["ctr"] == 0.0
    with pytest.raises(ValueError, match="quality"):
        mttjdt_loss(raw, [t], pts, cfg, True, quality="iuo")


def test_quality_target_of_the_model_config():
    assert ModelConfig().quality_target is None and not ModelConfig().uses_quality
    assert ModelConfig(get_point=False).quality_target == "centerness"
    assert ModelConfig(iou_quality=True).quality_target == "iou"
    assert ModelConfig(get_point=False, iou_quality=True).quality_target == "iou"
    from mttjdt.model import postprocess_config_for

    assert postprocess_config_for(ModelConfig(iou_quality=True)).use_quality
    assert not postprocess_config_for(ModelConfig()).use_quality

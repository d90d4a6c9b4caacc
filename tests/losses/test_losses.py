"""Losses vs independent scalar computations (python math), incl. degenerate boxes and fp16."""

import math

import pytest
import torch

from mttjdt.losses import LossConfig, ciou_loss, giou_loss, iou_loss, loss_weights, sigmoid_focal_loss


def ref_focal(x, t, alpha=0.25, gamma=2.0):
    p = 1 / (1 + math.exp(-x))
    if t == 1:
        return -alpha * (1 - p) ** gamma * math.log(p)
    return -(1 - alpha) * p**gamma * math.log(1 - p)


def ref_ciou(b, g, variant="paper"):
    """Straight from eqs. (4)-(6) with w, h of the predicted (b) and target (g) boxes."""
    iw = max(0.0, min(b[2], g[2]) - max(b[0], g[0]))
    ih = max(0.0, min(b[3], g[3]) - max(b[1], g[1]))
    inter = iw * ih
    wb, hb = b[2] - b[0], b[3] - b[1]
    wg, hg = g[2] - g[0], g[3] - g[1]
    union = wb * hb + wg * hg - inter
    iou = inter / union if union > 0 else 0.0
    rho2 = ((b[0] + b[2]) / 2 - (g[0] + g[2]) / 2) ** 2 + ((b[1] + b[3]) / 2 - (g[1] + g[3]) / 2) ** 2
    c2 = (max(b[2], g[2]) - min(b[0], g[0])) ** 2 + (max(b[3], g[3]) - min(b[1], g[1])) ** 2
    eps = 1e-7
    v = 4 / math.pi**2 * (math.atan(wg / (hg + eps)) - math.atan(wb / (hb + eps))) ** 2
    if variant == "paper" and iou < 0.5:
        a = 0.0
    else:
        a = v / ((1 - iou) + v) if (1 - iou) + v > 0 else 0.0
    return 1 - iou + (rho2 / c2 if c2 > 0 else 0.0) + a * v


BOXES = [
    ((0, 0, 10, 10), (0, 0, 10, 10)),  # identical
    ((0, 0, 10, 10), (20, 20, 30, 40)),  # disjoint
    ((0, 0, 10, 10), (2, 1, 12, 13)),  # overlap, IoU < 0.5
    ((0, 0, 10, 20), (0, 0, 10, 18)),  # IoU >= 0.5, different aspect
    ((0, 0, 12, 10), (1, 0, 11, 10)),  # IoU >= 0.5
    ((5, 5, 5, 15), (4, 5, 8, 15)),  # zero-width prediction
]


@pytest.mark.parametrize("b,g", BOXES)
@pytest.mark.parametrize("variant", ["paper", "standard"])
def test_ciou_matches_equations(b, g, variant):
    got = ciou_loss(torch.tensor([b], dtype=torch.float64), torch.tensor([g], dtype=torch.float64), variant=variant)
    assert got.shape == (1,)
    assert got.item() == pytest.approx(ref_ciou(b, g, variant), abs=1e-5)


def test_ciou_paper_alpha_zero_below_half_iou():
    b, g = torch.tensor([[0.0, 0, 10, 10]]), torch.tensor([[0.0, 0, 10, 30]])  # IoU 1/3, aspect differs
    paper = ciou_loss(b, g, variant="paper").item()
    std = ciou_loss(b, g, variant="standard").item()
    assert std > paper  # the aspect term is only in the standard variant here
    iou = 1 / 3
    rho2, c2 = 10.0**2, 10**2 + 30**2
    assert paper == pytest.approx(1 - iou + rho2 / c2, abs=1e-5)


def test_ciou_identical_is_zero_and_fp16_upcast():
    b = torch.tensor([[1.0, 2, 30, 40], [0, 0, 5, 5]], dtype=torch.float16)
    out = ciou_loss(b, b.clone())
    assert out.dtype == torch.float32
    assert torch.allclose(out, torch.zeros(2), atol=1e-3)


def test_losses_do_not_modify_inputs_and_reduce():
    b = torch.tensor([[0.0, 0, 10, 10], [1, 1, 4, 9]], requires_grad=True)
    g = torch.tensor([[1.0, 1, 11, 12], [0, 0, 5, 5]])
    b0, g0 = b.detach().clone(), g.clone()
    for fn in (ciou_loss, giou_loss, iou_loss):
        none = fn(b, g)
        assert torch.allclose(fn(b, g, reduction="sum"), none.sum())
        assert torch.allclose(fn(b, g, reduction="mean"), none.mean())
        none.sum().backward()
        assert torch.isfinite(b.grad).all()
        b.grad = None
    assert torch.equal(b.detach(), b0) and torch.equal(g, g0)
    with pytest.raises(ValueError):
        ciou_loss(b, g, reduction="avg")
    with pytest.raises(ValueError):
        ciou_loss(b[:, :3], g[:, :3])


def test_giou_disjoint_and_iou_reference():
    b, g = torch.tensor([[0.0, 0, 10, 10]]), torch.tensor([[20.0, 0, 30, 10]])
    # enclosing 30x10 = 300, union 200: GIoU = 0 - 100/300
    assert giou_loss(b, g).item() == pytest.approx(1 + 100 / 300, abs=1e-6)
    assert iou_loss(b, g).item() == pytest.approx(1.0)
    b2 = torch.tensor([[0.0, 0, 10, 10]])
    g2 = torch.tensor([[5.0, 0, 15, 10]])
    assert iou_loss(b2, g2).item() == pytest.approx(1 - 50 / 150, abs=1e-6)


def test_empty_inputs():
    z = torch.zeros((0, 4))
    assert ciou_loss(z, z).shape == (0,)
    assert ciou_loss(z, z, reduction="mean").item() == 0.0


@pytest.mark.parametrize("x", [-4.0, -0.5, 0.0, 1.3, 6.0])
@pytest.mark.parametrize("t", [0, 1])
def test_focal_loss_reference(x, t):
    got = sigmoid_focal_loss(torch.tensor([x]), torch.tensor([float(t)]))
    assert got.item() == pytest.approx(ref_focal(x, t), rel=1e-5, abs=1e-7)


def test_focal_loss_fp16_and_reductions():
    x = torch.tensor([[-2.0, 3.0], [0.5, 0.0]], dtype=torch.float16)
    t = torch.tensor([[0.0, 1.0], [1.0, 0.0]], dtype=torch.float16)
    none = sigmoid_focal_loss(x, t)
    assert none.dtype == torch.float32 and none.shape == (2, 2)
    ref = [[ref_focal(-2.0, 0), ref_focal(3.0, 1)], [ref_focal(0.5, 1), ref_focal(0.0, 0)]]
    assert torch.allclose(none, torch.tensor(ref), rtol=1e-3)
    assert sigmoid_focal_loss(x, t, reduction="sum").item() == pytest.approx(sum(map(sum, ref)), rel=1e-3)
    with pytest.raises(ValueError):
        sigmoid_focal_loss(x, t, reduction="bad")
    with pytest.raises(ValueError):
        sigmoid_focal_loss(x, t[:1])


def test_eq7_readings():
    lit = loss_weights(LossConfig(weight_reading="literal"))
    assert lit == pytest.approx((1 / 0.33**2, 1 / 3.33**2))
    assert loss_weights(LossConfig(weight_reading="plain")) == pytest.approx((0.33, 3.33))
    # the paper's note alpha^2 * beta^2 >= 1
    assert 0.33**2 * 3.33**2 >= 1

"""Structured pruning (mttjdt.model.prune): exact copy at equal size, the strongest channels kept, shapes and
errors; the training entry point starts a narrower run from a wider checkpoint."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from mttjdt.model.config import ModelConfig
from mttjdt.model.detector import MTTJDT
from mttjdt.model.prune import prune_to

TEACHER = ModelConfig(backbone_width=8, fpn_channels=8, head_convs=2)


def _teacher(seed: int = 0) -> MTTJDT:
    torch.manual_seed(seed)
    net = MTTJDT(TEACHER)
    with torch.no_grad():  # random, non-zero norms (fresh ones are all 1 or 0: every channel would tie)
        for m in net.modules():
            if isinstance(m, (torch.nn.BatchNorm2d, torch.nn.GroupNorm)):
                m.weight.uniform_(0.1, 1.0)
                m.bias.uniform_(-0.2, 0.2)
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.5, 0.5)
                m.running_var.uniform_(0.5, 2.0)
    return net.eval()


def _inputs():
    g = torch.Generator().manual_seed(1)
    return torch.randn(1, 3, 64, 96, generator=g), torch.randn(1, 3, 64, 96, generator=g)


def test_pruning_to_the_teachers_own_size_is_an_exact_copy():
    t = _teacher()
    s = prune_to(t, TEACHER)
    a, b = _inputs()
    with torch.no_grad():
        out_t, out_s = t(a, b), s(a, b)
    for k in out_t:
        assert torch.equal(out_t[k], out_s[k]), k


def test_the_stem_keeps_the_channels_with_the_largest_summed_gamma():
    t = _teacher()
    small = dataclasses.replace(TEACHER, backbone_width=4)
    with torch.no_grad():  # layer1's stream = stem bn1 + both blocks' bn2: make channels 6, 1, 3, 7 the strongest
        for name in ("bn1", "layer1.0.bn2", "layer1.1.bn2"):
            bn = t.backbone.get_submodule(name)
            bn.weight.fill_(0.1)
            bn.weight[[6, 1, 3, 7]] = torch.tensor([0.9, -0.8, 0.7, 0.6])  # |gamma| ranks: a negative scale counts
    s = prune_to(t, small)
    keep = torch.tensor([1, 3, 6, 7])  # in index order
    assert torch.equal(s.backbone.conv1.weight, t.backbone.conv1.weight[keep])
    assert torch.equal(s.backbone.bn1.running_var, t.backbone.bn1.running_var[keep])
    # the next block reads the same stream channels
    assert torch.equal(s.backbone.layer1[0].conv1.weight[:, :, 1, 1],
                       t.backbone.layer1[0].conv1.weight[:, keep][s_mid(t, "layer1.0", 4)][:, :, 1, 1])


def s_mid(t: MTTJDT, block: str, k: int) -> torch.Tensor:
    gamma = t.backbone.get_submodule(f"{block}.bn1").weight.abs()
    return torch.sort(torch.topk(gamma, k).indices).values


def test_a_pruned_student_has_the_student_shapes_and_runs():
    t = _teacher()
    small = dataclasses.replace(TEACHER, backbone_width=4, fpn_channels=4, head_convs=1)
    s = prune_to(t, small)
    fresh = MTTJDT(small)
    for k, v in fresh.state_dict().items():
        assert s.state_dict()[k].shape == v.shape, k
    a, b = _inputs()
    with torch.no_grad():
        out = s(a, b)
    assert out["cls_logits"].shape == (1, 8 * 12 + 4 * 6 + 2 * 3, TEACHER.num_classes)
    assert all(torch.isfinite(v).all() for v in out.values())
    # the fusion conv reads the FPN's kept channels in both halves of [prev, cur]
    fout = torch.sort(torch.topk(sum(t.fpn.output[i].weight.abs().sum(dim=(1, 2, 3)) for i in range(3)), 4).indices).values
    fused = torch.sort(torch.topk(t.head.fusion[1].weight.abs(), 4).indices).values
    expect = t.head.fusion[0].weight[fused][:, torch.cat([fout, fout + 8])]
    assert torch.equal(s.head.fusion[0].weight, expect)


@pytest.mark.parametrize("change,match", [
    (dict(backbone_width=16), "can only shrink"),
    (dict(num_classes=3), "num_classes must equal"),
    (dict(cls_attention=True), "cls_attention"),
])
def test_incompatible_students_are_refused(change, match):
    with pytest.raises(ValueError, match=match):
        prune_to(_teacher(), dataclasses.replace(TEACHER, **change))


def test_training_starts_a_narrower_run_from_a_pruned_checkpoint(tmp_path):
    from mttjdt.errors import InputError
    from mttjdt.model.checkpoint_file import save_checkpoint
    from mttjdt.train.config import load_train_config
    from mttjdt.train.loop import train
    from mttjdt.train.state import load_training_state
    from tests.model.tiny_split import make_tiny_split

    data = make_tiny_split(tmp_path / "data", n_frames=4)
    ckpt = tmp_path / "teacher.pt"
    save_checkpoint(ckpt, _teacher(), TEACHER)
    small = dataclasses.replace(TEACHER, backbone_width=4, fpn_channels=4)
    base = load_train_config("cpu", ["max_steps=1", "time_budget_s=0", "batch_size=1", "num_threads=1",
                                     "pairs.augment.output_size=64", "ema_decay=0", "warmup_steps=1", "lr=1e-12",
                                     "weight_decay=0"])
    cfg = dataclasses.replace(base, model=small)
    with pytest.raises(InputError, match="backbone_width"):  # without prune the configs must match
        train(data, tmp_path / "plain", cfg, progress_bar=False, init_weights=ckpt, log=None)
    train(data, tmp_path / "run", cfg, progress_bar=False, init_weights=ckpt, prune=True, log=None)
    state, model_sd, _ = load_training_state(tmp_path / "run" / "last.pt")
    assert state["init_pruned"] is True and state["init_weights"] == str(ckpt)
    expect = prune_to(_teacher(), small).state_dict()
    # one AdamW step of lr 1e-12 moves a weight by about 1e-12: the run starts from the pruned teacher
    for k in ("backbone.conv1.weight", "fpn.output.0.weight", "head.fusion.0.weight"):
        assert torch.allclose(model_sd[k], expect[k], atol=1e-9, rtol=0), k
    assert not torch.allclose(model_sd["backbone.conv1.weight"], MTTJDT(small).state_dict()["backbone.conv1.weight"])

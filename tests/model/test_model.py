"""Backbone key names and strict loading, shapes, locations, memory sharing, checkpoints."""

import numpy as np
import pytest
import torch

from mttjdt.errors import InputError
from mttjdt.model import (
    ModelConfig,
    build_model,
    compute_locations,
    load_checkpoint,
    postprocess_config_for,
    preprocess_frame,
    resnet18,
    save_checkpoint,
)
from mttjdt.model.postprocess import decode_paired

TINY = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)


def torchvision_resnet18_keys():
    """torchvision's resnet18 state-dict keys, written out independently from its layer structure."""
    keys = ["conv1.weight"] + [f"bn1.{s}" for s in ("weight", "bias", "running_mean", "running_var", "num_batches_tracked")]
    for layer in range(1, 5):
        for block in range(2):
            pre = f"layer{layer}.{block}"
            for c in ("1", "2"):
                keys.append(f"{pre}.conv{c}.weight")
                keys += [f"{pre}.bn{c}.{s}" for s in ("weight", "bias", "running_mean", "running_var", "num_batches_tracked")]
            if layer > 1 and block == 0:
                keys.append(f"{pre}.downsample.0.weight")
                keys += [f"{pre}.downsample.1.{s}" for s in ("weight", "bias", "running_mean", "running_var", "num_batches_tracked")]
    return keys + ["fc.weight", "fc.bias"]


def test_backbone_keys_match_torchvision():
    sd = resnet18().state_dict()
    expected = [k for k in torchvision_resnet18_keys() if not k.startswith("fc.")]
    assert sorted(sd) == sorted(expected)
    assert sd["layer2.0.downsample.0.weight"].shape == (128, 64, 1, 1)
    assert sd["conv1.weight"].shape == (64, 3, 7, 7)


def test_backbone_weights_strict_loading(tmp_path):
    src = resnet18()
    sd = {k: torch.randn_like(v.float()).to(v.dtype) if v.dtype.is_floating_point else v for k, v in src.state_dict().items()}
    sd["fc.weight"], sd["fc.bias"] = torch.zeros(1000, 512), torch.zeros(1000)
    good = tmp_path / "resnet18.pth"
    torch.save(sd, good)
    model = build_model(ModelConfig(), backbone_weights=good)
    assert torch.equal(model.backbone.state_dict()["layer3.1.conv2.weight"], sd["layer3.1.conv2.weight"])
    bad = dict(sd)
    del bad["layer4.1.bn2.running_var"]
    bad["layer1.0.conv1.weight"] = torch.zeros(64, 64, 1, 1)
    bad["head.extra"] = torch.zeros(1)
    torch.save(bad, tmp_path / "bad.pth")
    with pytest.raises(InputError) as e:
        build_model(ModelConfig(), backbone_weights=tmp_path / "bad.pth")
    msg = str(e.value)
    assert "layer4.1.bn2.running_var" in msg and "head.extra" in msg and "layer1.0.conv1.weight" in msg
    (tmp_path / "junk.pth").write_bytes(b"not a torch file")
    with pytest.raises(InputError, match="not a readable"):
        build_model(ModelConfig(), backbone_weights=tmp_path / "junk.pth")
    with pytest.raises(InputError, match="not found"):
        build_model(ModelConfig(), backbone_weights=tmp_path / "missing.pth")
    # the CPU config's half-width backbone: the error says how to use ImageNet weights
    with pytest.raises(InputError, match="backbone width is 32.*model.backbone_width=64"):
        build_model(ModelConfig(backbone_width=32), backbone_weights=good)


def test_output_shapes_and_locations():
    model = build_model(TINY).eval()
    img = np.random.default_rng(0).integers(0, 255, size=(70, 100, 3), dtype=np.uint8)
    x, meta = preprocess_frame(img, TINY)
    assert x.shape == (1, 3, 96, 128) and meta.pad_bottom == 26 and meta.pad_right == 28
    with torch.no_grad():
        f = model.extract(x)
        assert [t.shape[-2:] for t in f] == [(12, 16), (6, 8), (3, 4)]
        raw = model.head(f, f)
    n = 12 * 16 + 6 * 8 + 3 * 4
    assert raw["cls_logits"].shape == (1, n, 10) and raw["id_logits"].shape == (1, n, 1)
    assert raw["reg"].shape == (1, n, 8) and raw["ctr"].shape == (1, n, 1)
    assert (raw["reg"] > 0).all()
    pts, st = model.locations(x.shape[-2:])
    assert pts.shape == (n, 2) and st.shape == (n,)
    assert tuple(pts[0]) == (4, 4) and tuple(pts[1]) == (12, 4) and tuple(pts[16]) == (4, 12)
    assert tuple(pts[192]) == (8, 8) and st[192] == 16
    with pytest.raises(ValueError):
        model.extract(torch.zeros(1, 3, 90, 128))


def test_memory_sharing_cached_equals_recomputed_and_backbone_once_per_frame():
    torch.manual_seed(0)
    model = build_model(TINY).eval()
    calls = []
    model.backbone.register_forward_hook(lambda m, i, o: calls.append(i[0].shape[0]))
    frames = [np.random.default_rng(t).integers(0, 255, size=(64, 96, 3), dtype=np.uint8) for t in range(4)]
    cached = []
    with torch.no_grad():
        prev = None
        for img in frames:  # streaming: extract once per frame, reuse as previous
            x, _ = preprocess_frame(img, TINY)
            feats = model.extract(x)
            if prev is not None:
                cached.append(model.head(prev, feats))
            prev = feats
        assert calls == [1, 1, 1, 1]
        for t in range(1, 4):  # recompute both frames from scratch
            xp, _ = preprocess_frame(frames[t - 1], TINY)
            xc, _ = preprocess_frame(frames[t], TINY)
            full = model(xp, xc)
            for k in full:
                torch.testing.assert_close(full[k], cached[t - 1][k], rtol=1e-4, atol=1e-4)


def test_cls_attention_changes_regression_only_path():
    torch.manual_seed(0)
    a = build_model(TINY).eval()
    torch.manual_seed(0)
    b = build_model(ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1, cls_attention=True)).eval()
    b.load_state_dict(a.state_dict())
    x = torch.randn(1, 3, 64, 64)
    with torch.no_grad():
        ra, rb = a(x, x), b(x, x)
    torch.testing.assert_close(ra["cls_logits"], rb["cls_logits"])
    assert not torch.allclose(ra["ctr"], rb["ctr"])


def test_decode_maps_back_to_original_pixels():
    model = build_model(TINY).eval()
    img = np.zeros((50, 70, 3), dtype=np.uint8)
    x, meta = preprocess_frame(img, TINY, scale=2.0)  # 100 x 140 -> padded 128 x 160
    pts, st = model.locations(x.shape[-2:])
    n = len(pts)
    cls = np.full((n, 10), -10.0)
    i = int(np.flatnonzero((pts[:, 0] == 60) & (pts[:, 1] == 44) & (st == 8))[0])
    cls[i, 3] = 5.0
    reg = np.ones((n, 8))
    reg[i] = [10, 10, 10, 10, 20, 4, 20, 16]
    raw = {"cls_logits": cls, "id_logits": np.zeros((n, 1)), "reg": reg, "ctr": np.zeros((n, 1))}
    dets = decode_paired(raw, pts, st, postprocess_config_for(TINY), meta)
    assert len(dets) == 1 and dets.classes[0] == 4
    np.testing.assert_allclose(dets.boxes_xyxy[0], [[25, 17, 35, 27], [20, 20, 40, 30]])
    assert dets.id_scores[0] == pytest.approx(0.5)


def test_checkpoint_roundtrip_and_errors(tmp_path):
    torch.manual_seed(1)
    model = build_model(TINY)
    p = tmp_path / "m.pt"
    save_checkpoint(p, model, TINY, extra={"step": 3})
    m2, cfg, extra = load_checkpoint(p)
    assert cfg == TINY and extra == {"step": 3} and not m2.training
    for k, v in model.state_dict().items():
        assert torch.equal(v, m2.state_dict()[k])
    with pytest.raises(InputError, match="another model config") as err:
        load_checkpoint(p, expected_config=ModelConfig())
    # the message names what to set to start from this checkpoint (the checkpoint's values, not the expected ones)
    assert f"model.backbone_width={TINY.backbone_width}" in str(err.value)
    assert f"model.backbone_width={ModelConfig().backbone_width}" not in str(err.value)
    (tmp_path / "corrupt.pt").write_bytes(p.read_bytes()[:100])
    with pytest.raises(InputError, match="corrupt"):
        load_checkpoint(tmp_path / "corrupt.pt")
    torch.save({"state_dict": {}}, tmp_path / "foreign.pt")
    with pytest.raises(InputError, match="not an mttjdt checkpoint"):
        load_checkpoint(tmp_path / "foreign.pt")
    obj = torch.load(p, weights_only=True)
    obj["model_config"]["fpn_channels"] = 32  # claims another architecture than its weights
    torch.save(obj, tmp_path / "mismatch.pt")
    with pytest.raises(InputError, match="do not fit"):
        load_checkpoint(tmp_path / "mismatch.pt")
    obj["model_config"]["no_such_field"] = 1
    torch.save(obj, tmp_path / "newer.pt")
    with pytest.raises(InputError, match="another architecture"):
        load_checkpoint(tmp_path / "newer.pt")


def test_compute_locations_all_levels():
    cfg = ModelConfig(fpn_levels=(3, 4), size_divisor=32)
    pts, st = compute_locations(cfg, (32, 64))
    assert len(pts) == 4 * 8 + 2 * 4 and set(st.tolist()) == {8.0, 16.0}


def test_prev_frame_without_grad_same_outputs():
    torch.manual_seed(0)
    model = build_model(TINY).eval()  # eval: BN uses running stats, so both paths see identical normalisation
    a, b = torch.randn(2, 3, 64, 64), torch.randn(2, 3, 64, 64)
    r1 = model(a, b)
    r2 = model(a, b, prev_grad=False)
    for k in r1:
        torch.testing.assert_close(r1[k], r2[k], rtol=1e-4, atol=1e-5)
    r2["reg"].sum().backward()
    assert model.backbone.conv1.weight.grad is not None and model.head.fusion[0].weight.grad is not None

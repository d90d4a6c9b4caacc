"""The pairs Dataset: paired targets, one-frame objects, ignored regions, augmentation consistent across frames."""

import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "model"))
from tiny_split import COLORS, make_tiny_split  # noqa: E402

from mttjdt.data.pairs import AugmentConfig, PairConfig, PairDataset, collate_pairs  # noqa: E402
from mttjdt.data.visdrone import open_split  # noqa: E402

NOAUG = AugmentConfig(enabled=False)


@pytest.fixture(scope="module")
def split(tmp_path_factory):
    return make_tiny_split(tmp_path_factory.mktemp("p") / "s", n_seq=1, n_frames=8, n_obj=3, width=160, height=96,
                           ignored=True)


def test_pairs_without_augmentation_match_annotations(split):
    ds = PairDataset(split, PairConfig(max_frame_gap=3, augment=NOAUG), seed=0)
    assert len(ds) == 7  # t = 2..8
    ann = open_split(split).sequences[0].annotations()
    gaps = set()
    for i in range(len(ds)):
        it = ds[(0, i)]
        name, tp, t = it["key"]
        gaps.add(t - tp)
        assert 1 <= t - tp <= 3 and tp >= 1
        assert it["images"].shape == (2, 3, 96, 160) and it["images"].dtype == torch.uint8
        fp, fc = ann.frame(tp), ann.frame(t)
        for j, oid in enumerate(it["ids"].tolist()):
            assert it["present"][j].all()
            np.testing.assert_allclose(it["boxes_xyxy"][j, 0], fp.boxes_xyxy[fp.ids == oid][0], atol=1e-3)
            np.testing.assert_allclose(it["boxes_xyxy"][j, 1], fc.boxes_xyxy[fc.ids == oid][0], atol=1e-3)
            assert it["classes"][j] == fc.classes[fc.ids == oid][0] - 1
        np.testing.assert_allclose(it["ignored_xyxy"], [[0, 0, 10, 10]])
    assert gaps == {1, 2, 3}
    # deterministic in (seed, epoch, index)
    assert ds[(0, 3)]["key"] == ds[(0, 3)]["key"]
    assert torch.equal(ds[(2, 5)]["images"], ds[(2, 5)]["images"])


def test_one_frame_objects(tmp_path):
    root = make_tiny_split(tmp_path / "s", n_seq=1, n_frames=2, n_obj=2)
    ann_path = root / "annotations" / "seq00.txt"
    rows = ann_path.read_text().splitlines()
    rows = [r for r in rows if not r.startswith("1,1,")]  # object 1 only in frame 2 (born)
    rows = [r for r in rows if not r.startswith("2,2,")]  # object 2 only in frame 1 (left)
    ann_path.write_text("\n".join(rows) + "\n")
    it = PairDataset(root, PairConfig(augment=NOAUG))[0]
    pres = dict(zip(it["ids"].tolist(), it["present"].tolist()))
    assert pres == {1: [False, True], 2: [True, False]}
    j = it["ids"].tolist().index(1)
    assert torch.equal(it["boxes_xyxy"][j, 0], torch.zeros(4))


def _colour_box(img_chw: torch.Tensor, cat: int) -> np.ndarray | None:
    """Bounding box of the pixels of a category's colour in an RGB CHW uint8 image (independent of the labels)."""
    rgb = np.asarray(img_chw.permute(1, 2, 0))
    b, g, r = COLORS[cat]
    m = (np.abs(rgb.astype(int) - [r, g, b]).sum(axis=2) < 60)
    ys, xs = np.nonzero(m)
    if len(xs) < 20:
        return None
    return np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], dtype=float)


def test_augmentation_is_identical_on_both_frames_and_boxes_follow_pixels(split):
    aug = AugmentConfig(scale_range=(0.7, 1.3), crop_prob=0.5, crop_fraction=(0.6, 0.9), output_size=0, flip_prob=0.5,
                        photometric_prob=0.0, min_visible_fraction=0.99)
    ds = PairDataset(split, PairConfig(max_frame_gap=1, augment=aug), seed=3)
    errors = []
    for i in range(len(ds)):
        it = ds[(1, i)]
        for j in range(len(it["ids"])):
            if not it["present"][j].all():
                continue
            cat = int(it["classes"][j]) + 1
            for f in (0, 1):
                found = _colour_box(it["images"][f], cat)
                assert found is not None
                errors.append(np.abs(found - it["boxes_xyxy"][j, f].numpy()).max())
    # labels are drawn at rounded pixels, edges are interpolated, rectangles may overlap: allow a few px
    errors = np.array(errors)
    assert len(errors) >= 10
    assert np.median(errors) < 1.5 and (errors < 3).mean() > 0.9


def test_photometric_same_on_both_frames_and_fixed_output(tmp_path):
    root = tmp_path / "s"
    make_tiny_split(root, n_seq=1, n_frames=3, n_obj=0, ignored=True)  # static background: frames identical
    aug = AugmentConfig(scale_range=(1.0, 1.0), output_size=64, photometric_prob=1.0, flip_prob=0.5)
    ds = PairDataset(root, PairConfig(max_frame_gap=1, augment=aug), seed=1)
    for i in range(len(ds)):
        it = ds[(0, i)]
        assert it["images"].shape == (2, 3, 64, 64)
        diff = (it["images"][0].int() - it["images"][1].int()).abs().float().mean()
        assert diff < 1.0  # identical up to JPEG noise
    a = PairDataset(root, PairConfig(augment=AugmentConfig(enabled=False)))[0]["images"]
    assert (ds[(0, 0)]["images"].float().mean() - a.float().mean()).abs() > 0.5  # distortion did something


def test_ignored_regions_travel_with_the_image(split):
    aug = AugmentConfig(scale_range=(2.0, 2.0), crop_prob=0.0, output_size=0, flip_prob=1.0, photometric_prob=0.0)
    it = PairDataset(split, PairConfig(augment=aug))[(0, 0)]
    # ignored (0,0,10,10) scaled x2 in a 320-wide frame, flipped: (300, 0, 320, 20)
    np.testing.assert_allclose(it["ignored_xyxy"][0].numpy(), [300, 0, 320, 20], atol=1e-4)


def test_cut_objects_become_ignored(split):
    aug = AugmentConfig(scale_range=(1.0, 1.0), crop_prob=0.0, output_size=40, flip_prob=0.0, photometric_prob=0.0,
                        min_visible_fraction=0.5)
    ds = PairDataset(split, PairConfig(augment=aug), seed=0)
    seen = 0
    for i in range(len(ds)):
        it = ds[(0, i)]
        b = it["boxes_xyxy"][it["present"][:, 1], 1]
        assert (b[:, 0] >= 0).all() and (b[:, 2] <= 40).all() and (b[:, 3] <= 40).all()
        seen += len(it["ignored_xyxy"]) > 0
    assert seen > 0


def test_collate_pads_to_stride(split):
    ds = PairDataset(split, PairConfig(augment=AugmentConfig(scale_range=(0.5, 1.2), crop_prob=1.0)), seed=0)
    batch = collate_pairs([ds[(0, 0)], ds[(0, 1)]], 32)
    _, _, _, h, w = batch["images"].shape
    assert h % 32 == 0 and w % 32 == 0 and batch["pad_mask"].shape == (2, h, w)
    assert len(batch["boxes_xyxy"]) == 2


def test_object_centred_windows_contain_the_chosen_object(tmp_path):
    """Frames of 640 x 384 with 3 small objects, 64 x 64 windows: uniform windows miss most objects, centred ones
    (jitter up to 0.35 of the side) always hold at least one object's centre; 0 = the old random stream."""
    wide = make_tiny_split(tmp_path / "w", n_seq=1, n_frames=6, n_obj=3, width=640, height=384)
    base = AugmentConfig(scale_range=(1.0, 1.0), crop_prob=0.0, output_size=64, photometric_prob=0.0, flip_prob=0.0)
    import dataclasses

    def centres_inside(aug):
        ds = PairDataset(wide, PairConfig(max_frame_gap=1, augment=aug), seed=3)
        hits = []
        for epoch in range(8):
            for i in range(len(ds)):
                it = ds[(epoch, i)]
                b = it["boxes_xyxy"][:, 1][it["present"][:, 1]]
                hits.append(len(b) > 0)
        return np.mean(hits)

    uniform = centres_inside(base)
    centred = centres_inside(dataclasses.replace(base, object_centred_prob=1.0))
    assert centred == 1.0 and uniform < 0.7
    # prob 0 draws exactly the old random numbers: items equal to a config without the new fields set
    a = PairDataset(wide, PairConfig(augment=base), seed=1)[(2, 3)]
    b = PairDataset(wide, PairConfig(augment=dataclasses.replace(base, class_balance_power=2.0)), seed=1)[(2, 3)]
    assert torch.equal(a["images"], b["images"]) and torch.equal(a["boxes_xyxy"], b["boxes_xyxy"])
    with pytest.raises(ValueError):
        AugmentConfig(object_centred_prob=1.5)


def test_class_weights_follow_the_split_shares(split):
    import dataclasses

    ds = PairDataset(split, PairConfig(augment=dataclasses.replace(NOAUG, class_balance_power=1.0)))
    ann = open_split(split).sequences[0].annotations().rows
    scored = ann[(ann[:, 6] > 0) & (ann[:, 7] >= 1) & (ann[:, 7] <= 10)]
    cats, counts = np.unique(scored[:, 7].astype(int), return_counts=True)
    share = counts / counts.sum()
    np.testing.assert_allclose(ds.class_weights[cats], 1.0 / share)
    others = np.setdiff1d(np.arange(12), cats)
    assert (ds.class_weights[others] == 0).all()

"""The synthetic UAV benchmark: VisDrone layout, determinism, the difficulties it promises, caching, the CLI."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from mttjdt.cli import main
from mttjdt.data.camera_motion import motion_statistics, read_gmc_file
from mttjdt.data.synth import MANIFEST_NAME, PRESETS, SynthConfig, generate_split, make_benchmark, sequence_names
from mttjdt.data.visdrone import open_split, read_annotation_rows
from mttjdt.errors import InputError

SMALL = SynthConfig(num_sequences=1, num_frames=16, width=320, height=192, split_name="t", tree_density=3.0,
                    pixels_per_metre=(8.0, 12.0))


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != MANIFEST_NAME}


@pytest.fixture(scope="module")
def small_split(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth") / "small"
    manifest = generate_split(root, SMALL, seed=3, progress=False)
    return root, manifest


def test_layout_is_visdrone_and_reads_back(small_split):
    root, manifest = small_split
    split = open_split(root)
    assert split.names == sequence_names(SMALL, 3) == ["t_s3_000"]
    seq = split["t_s3_000"]
    assert (seq.width, seq.height, seq.num_frames) == (320, 192, 16)
    assert [p.name for p in seq.image_paths[:2]] == ["0000001.jpg", "0000002.jpg"]
    rows = read_annotation_rows(seq.annotation_path)  # validates every line
    assert set(np.unique(rows[:, 7]).astype(int)) <= set(range(0, 11))
    obj = rows[rows[:, 7] > 0]
    assert (obj[:, 6] == 1).all() and set(np.unique(obj[:, 8])) <= {0, 1} and set(np.unique(obj[:, 9])) <= {0, 1, 2}
    ign = rows[rows[:, 7] == 0]
    assert (ign[:, 6] == 0).all()
    # boxes inside the image, ids unique within a frame
    assert (obj[:, 2] >= 0).all() and (obj[:, 2] + obj[:, 4] <= 320).all() and (obj[:, 3] + obj[:, 5] <= 192).all()
    keys = obj[:, 0] * 100000 + obj[:, 1]
    assert len(np.unique(keys)) == len(keys)
    assert manifest["sequences"][0]["name"] == "t_s3_000" and manifest["frames"] == 16
    gmc = read_gmc_file(root / "camera_motion" / "GMC-t_s3_000.txt")
    assert gmc.shape == (16, 2, 3)


def test_same_seed_identical_files_other_seed_differs(small_split, tmp_path):
    root, manifest = small_split
    again = generate_split(tmp_path / "again", SMALL, seed=3, progress=False)
    assert _files(root) == _files(tmp_path / "again")
    assert again["hash"] == manifest["hash"]
    other = generate_split(tmp_path / "other", SMALL, seed=4, progress=False)
    assert other["hash"] != manifest["hash"]
    a = (root / "annotations" / "t_s3_000.txt").read_bytes()
    b = (tmp_path / "other" / "annotations" / "t_s4_000.txt").read_bytes()
    assert a != b


def test_parallel_workers_write_the_same_files(tmp_path):
    cfg = dataclasses.replace(SMALL, num_sequences=2, num_frames=3)
    generate_split(tmp_path / "one", cfg, seed=8, progress=False)
    generate_split(tmp_path / "two", cfg, seed=8, progress=False, workers=2)
    assert _files(tmp_path / "one") == _files(tmp_path / "two")


def test_occlusion_and_truncation_columns(small_split):
    root, _ = small_split
    rows = read_annotation_rows(root / "annotations" / "t_s3_000.txt")
    obj = rows[rows[:, 7] > 0]
    assert (obj[:, 9] == 1).sum() > 0 and (obj[:, 9] == 2).sum() > 0  # partial and heavy occlusion by trees
    assert (obj[:, 8] == 1).sum() > 0  # truncated at the border
    truncated = obj[obj[:, 8] == 1]
    at_border = (truncated[:, 2] == 0) | (truncated[:, 3] == 0) | (truncated[:, 2] + truncated[:, 4] == 320) | (
        truncated[:, 3] + truncated[:, 5] == 192)
    assert at_border.all()


def test_ids_persist_through_occlusion(tmp_path):
    # objects more than 40 % hidden are not annotated: tracks passing under trees have gaps, and keep their ids
    cfg = dataclasses.replace(SMALL, num_frames=24, tree_density=5.0, min_visible_fraction=0.6)
    generate_split(tmp_path / "o", cfg, seed=3, progress=False)
    rows = read_annotation_rows(tmp_path / "o" / "annotations" / "t_s3_000.txt")
    obj = rows[rows[:, 7] > 0]
    gaps = [i for i in np.unique(obj[:, 1]) if (np.diff(np.sort(obj[obj[:, 1] == i, 0])) > 1).any()]
    assert len(gaps) >= 2
    # the hidden frames of such a track are ones where it was (heavily) occluded just before or after
    occluded_ids = set(obj[obj[:, 9] > 0, 1].astype(int))
    assert len(occluded_ids & {int(i) for i in gaps}) >= 1


def test_density_size_and_class_mix_at_960x540(tmp_path):
    cfg = dataclasses.replace(SynthConfig(num_sequences=2, num_frames=6, split_name="d"), densities=(12.0, 100.0),
                              density_jitter=0.0)
    m = generate_split(tmp_path / "d", cfg, seed=1, progress=False)
    dens = sorted(s["objects_per_frame"] for s in m["sequences"])
    assert 5 <= dens[0] <= 25 and 60 <= dens[1] <= 150  # sparse and crowded, as the real 9..110 per frame
    rows = np.concatenate([read_annotation_rows(p) for p in sorted((tmp_path / "d" / "annotations").glob("*.txt"))])
    obj = rows[rows[:, 7] > 0]
    side = np.maximum(obj[:, 4], obj[:, 5])
    assert np.mean((side >= 8) & (side <= 60)) > 0.75  # tiny objects: most boxes 8-60 px
    counts = np.bincount(obj[:, 7].astype(int), minlength=11)
    assert (counts[1] + counts[4]) / counts.sum() > 0.45  # pedestrians and cars dominate
    assert (counts[1:] > 0).sum() >= 6


def test_day_is_brighter_than_night(tmp_path):
    from mttjdt.data.visdrone import read_image

    means = {}
    for name, w in (("day", (1.0, 0.0, 0.0)), ("night", (0.0, 0.0, 1.0))):
        cfg = dataclasses.replace(SMALL, num_frames=2, light_weights=w, split_name=name)
        generate_split(tmp_path / name, cfg, seed=0, progress=False)
        means[name] = read_image(tmp_path / name / "sequences" / f"{name}_s0_000" / "0000001.jpg").mean()
    assert means["day"] > 2.0 * means["night"] > 0


def test_gmc_file_is_the_camera_motion_used(small_split, tmp_path):
    """The camera-motion file moves still objects where the camera moved them: with every object parked, frame
    t-1's box centres warped by row t of GMC-<seq>.txt land on frame t's (annotations are whole pixels: median
    0.38 px measured; without the warp 1.5 px)."""
    root, manifest = small_split
    gmc = read_gmc_file(root / "camera_motion" / "GMC-t_s3_000.txt")
    np.testing.assert_allclose(gmc[0], [[1, 0, 0], [0, 1, 0]])
    assert np.isfinite(motion_statistics(gmc)["translation"]).all()
    still = dataclasses.replace(SMALL, parked_share=(1.0,) * 10)
    generate_split(tmp_path / "still", still, seed=3, progress=False)
    seq = open_split(tmp_path / "still").sequences[0]
    gmc = read_gmc_file(tmp_path / "still" / "camera_motion" / f"GMC-{seq.name}.txt")
    ann = seq.annotations().rows  # (M, 10): frame, id, x, y, w, h, score, category, truncation, occlusion
    warped, unwarped = [], []
    for t in range(2, seq.num_frames + 1):
        prev = {int(r[1]): r for r in ann[ann[:, 0] == t - 1] if r[8] == 0 and r[9] == 0}
        for r in ann[ann[:, 0] == t]:
            p = prev.get(int(r[1]))
            if p is None or r[8] or r[9]:
                continue
            c0, c1 = p[2:4] + p[4:6] / 2, r[2:4] + r[4:6] / 2  # centres in frames t-1 and t
            warped.append(np.linalg.norm(gmc[t - 1][:, :2] @ c0 + gmc[t - 1][:, 2] - c1))
            unwarped.append(np.linalg.norm(c0 - c1))
    assert len(warped) > 200
    assert np.median(warped) < 0.5 and np.percentile(warped, 90) < 1.0
    assert np.median(unwarped) > 2 * np.median(warped)  # the camera did move


def test_existing_split_reused_and_other_folders_protected(small_split, tmp_path):
    root, manifest = small_split
    before = (root / "annotations" / "t_s3_000.txt").stat().st_mtime_ns
    again = generate_split(root, SMALL, seed=3, progress=False)
    assert again["skipped"] and (root / "annotations" / "t_s3_000.txt").stat().st_mtime_ns == before
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("user data")
    with pytest.raises(InputError, match="not a synthetic split"):
        generate_split(foreign, SMALL, seed=3, progress=False)
    assert (foreign / "keep.txt").read_text() == "user data"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]  # no half split left behind


def test_make_benchmark_tiny_disjoint_and_cached(tmp_path):
    out = make_benchmark(tmp_path / "bench", "tiny", seed=0, progress=False)
    assert out["generated"] == ["train", "val"] and out["skipped"] == []
    train, val = open_split(out["train"]), open_split(out["val"])
    assert set(train.names).isdisjoint(val.names)
    cfg_train, _ = PRESETS["tiny"]
    assert train.sequences[0].num_frames == cfg_train.num_frames
    manifest = json.loads((tmp_path / "bench" / "train" / MANIFEST_NAME).read_text())
    assert manifest["config"]["width"] == cfg_train.width and manifest["seed"] == 0
    again = make_benchmark(tmp_path / "bench", "tiny", seed=0, progress=False)
    assert again["skipped"] == ["train", "val"]
    with pytest.raises(InputError, match="unknown synthetic benchmark preset 'huge'"):
        make_benchmark(tmp_path / "bench", "huge")


def test_config_validation():
    with pytest.raises(ValueError, match="class_shares"):
        SynthConfig(class_shares=(1.0,))
    with pytest.raises(ValueError, match="split_name"):
        SynthConfig(split_name="a/b")


def test_cli_synth(tmp_path, capsys):
    out = tmp_path / "cli"
    rc = main(["synth", str(out), "--sequences", "1", "--frames", "3", "--size", "160x96", "--seed", "2",
               "--split-name", "cli", "--no-progress"])
    assert rc == 0
    assert sorted(p.name for p in (out / "sequences" / "cli_s2_000").iterdir()) == [
        "0000001.jpg", "0000002.jpg", "0000003.jpg"]
    assert "frames/s" in capsys.readouterr().out
    rc = main(["synth", str(out), "--frames", "3", "--no-progress", "--set", "no_such_field=1"])
    assert rc == 2
    assert "unknown setting 'no_such_field'" in capsys.readouterr().err
    conf = tmp_path / "synth.json"
    conf.write_text('{"tree_density": 0.0, "camera": {"max_zoom": 1.2}}')
    rc = main(["synth", str(tmp_path / "cfg"), "--frames", "2", "--size", "160x96", "--no-progress", "--config", str(conf)])
    assert rc == 0
    manifest = json.loads((tmp_path / "cfg" / MANIFEST_NAME).read_text())
    assert manifest["config"]["tree_density"] == 0.0 and manifest["config"]["camera"]["max_zoom"] == 1.2
    conf.write_text('{"tree_density": "many"}')
    assert main(["synth", str(tmp_path / "bad"), "--no-progress", "--config", str(conf)]) == 2
    assert "tree_density: expected a number, got 'many'" in capsys.readouterr().err


def test_traffic_speeds_turns_and_walkers():
    from mttjdt.data.synth_sequence import _MODE_ROAD, _MODE_WALK, _Sequence

    cfg = dataclasses.replace(SMALL, num_frames=2, width=480, height=288, densities=(60.0,))
    seq = _Sequence(cfg, seed=5, index=0, density=60.0)
    seq.t = 0
    o = seq.obj
    axis0 = o.road_axis.copy()
    ids0 = o.ids.copy()
    start = o.pos.copy()
    steps = 150
    for _ in range(steps):
        seq._step()
    same = o.ids == ids0  # not respawned
    per_frame_m = np.hypot(*(o.pos - start).T) / steps / seq.ppm  # metres per frame, straight-line
    mps = per_frame_m * cfg.fps
    road = same & (o.mode == _MODE_ROAD) & (o.cats == 4)
    walk = same & (o.mode == _MODE_WALK)
    assert road.sum() >= 3 and walk.sum() >= 3
    # cars drive at city speeds (slower where queueing or turning), pedestrians walk (slower: wandering, stops)
    assert 2.0 < np.median(mps[road]) < 12.5
    assert 0.1 < np.median(mps[walk]) < 1.8
    assert np.median(mps[road]) > 3 * np.median(mps[walk])
    # some vehicles turned onto a crossing road, and drive along it again afterwards
    turned = same & (o.mode == _MODE_ROAD) & (o.road_axis != axis0)
    done = turned & (o.heading == o.target_heading)  # finished the turn
    assert done.any()
    h = np.mod(o.heading[done], np.pi / 2)
    assert (np.minimum(h, np.pi / 2 - h) < 1e-6).all()  # driving along the new road's axis


def test_motion_blur_kernel():
    from mttjdt.data.synth_sequence import _line_kernel

    k = _line_kernel(7.0, 0.0)
    assert k.shape == (7, 7) and k.sum() == pytest.approx(1.0)
    assert np.count_nonzero(k.sum(axis=1)) <= 2  # horizontal: one (anti-aliased: two) rows
    kv = _line_kernel(7.0, np.pi / 2)
    assert np.count_nonzero(kv.sum(axis=0)) <= 2

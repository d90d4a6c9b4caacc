"""Streaming inference: the feature cache, frame sources, detection caches, resumable outputs, the track CLI."""

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from mttjdt.data.visdrone import open_split, read_result_rows
from mttjdt.infer.stream import (
    OnlineTracker,
    TorchBackend,
    load_detection_cache,
    retrack_cache,
    track_sources,
)
from mttjdt.infer.sources import from_sequence, open_source
from mttjdt.errors import InputError
from mttjdt.model import ModelConfig, build_model, postprocess_config_for, save_checkpoint
from mttjdt.model.postprocess import decode_paired
from mttjdt.tracking import preset

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "model"))
from tiny_split import make_tiny_split  # noqa: E402

TINY = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)
# A low score threshold so that the untrained tiny model still produces detections to track.
POST = postprocess_config_for(TINY, score_threshold=0.01, max_detections=20)


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    return build_model(TINY).eval()


@pytest.fixture()
def split(tmp_path):
    return open_split(make_tiny_split(tmp_path / "split", n_seq=2, n_frames=5))


def test_backbone_once_per_frame_and_cache_equals_recomputing(model, split):
    seq = split.sequences[0]
    calls = []
    hook = model.backbone.register_forward_hook(lambda m, i, o: calls.append(1))
    try:
        online = OnlineTracker(TorchBackend(model, TINY), POST, preset("mttjdt"))
        outs = [online.step(img) for _, img in from_sequence(seq)]
    finally:
        hook.remove()
    assert len(calls) == seq.num_frames == online.extract_calls
    # the cached path gives what recomputing both frames from scratch gives
    for t in range(2, seq.num_frames + 1):
        backend = TorchBackend(model, TINY)
        xp, _ = backend.prepare(seq.image(t - 1))
        xc, meta = backend.prepare(seq.image(t))
        raw = backend.head(backend.extract(xp), backend.extract(xc))
        points, strides = backend.locations(xc)
        fresh = decode_paired(raw, points, strides, POST, meta)
        cached = outs[t - 1].detections
        np.testing.assert_allclose(cached.boxes_xyxy, fresh.boxes_xyxy, atol=1e-4)
        np.testing.assert_allclose(cached.scores, fresh.scores, atol=1e-5)


def test_first_frame_is_paired_with_itself(model, split):
    seq = split.sequences[0]
    online = OnlineTracker(TorchBackend(model, TINY), POST, preset("mttjdt"))
    dets, _ = online.detect(seq.image(1))
    backend = TorchBackend(model, TINY)
    x, meta = backend.prepare(seq.image(1))
    f = backend.extract(x)
    p, s = backend.locations(x)
    same = decode_paired(backend.head(f, f), p, s, POST, meta)
    np.testing.assert_allclose(dets.boxes_xyxy, same.boxes_xyxy, atol=1e-5)


def test_track_sources_writes_resumes_and_the_cache_retracks_identically(model, split, tmp_path):
    out = tmp_path / "res"
    online = OnlineTracker(TorchBackend(model, TINY), POST, preset("mttjdt"))
    sources = [from_sequence(s) for s in split.sequences]
    written = track_sources(sources, online, out, fingerprint="a", progress=False)
    assert sorted(written) == split.names
    for name in split.names:
        rows = read_result_rows(out / f"{name}.txt")
        cache = load_detection_cache(out / f"{name}.dets.npz")
        assert [t for t, _ in cache] == list(range(1, 6))  # every frame, with or without detections
        rerun_rows, _ = retrack_cache(cache, preset("mttjdt"))
        np.testing.assert_array_equal(rows[:, :2], rerun_rows[:, :2])  # same frames and ids
        np.testing.assert_allclose(rows[:, 2:4], rerun_rows[:, 2:4], atol=0.006)  # files keep 2 decimals
    manifest = json.loads((out / "manifest.json").read_text())
    assert set(manifest["done"]) == set(split.names)
    # same fingerprint: finished sequences are skipped (files untouched); another one re-tracks
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.glob("*.txt")}
    track_sources(sources, online, out, fingerprint="a", progress=False)
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.txt")} == mtimes
    before = online.extract_calls
    track_sources(sources[:1], online, out, fingerprint="b", progress=False)
    assert online.extract_calls == before + 5


def test_sources_folder_video_and_errors(tmp_path, split):
    seq = split.sequences[0]
    folder = tmp_path / "frames"
    folder.mkdir()
    for t in range(1, 4):
        cv2.imwrite(str(folder / f"{t:04d}.png"), cv2.cvtColor(seq.image(t), cv2.COLOR_RGB2BGR))
    src = open_source(folder)
    frames = list(src)
    assert [t for t, _ in frames] == [1, 2, 3] and src.num_frames == 3
    np.testing.assert_array_equal(frames[0][1], seq.image(1))  # png is lossless, RGB order kept

    video = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10, (seq.width, seq.height))
    for t in range(1, 5):
        writer.write(cv2.cvtColor(seq.image(t), cv2.COLOR_RGB2BGR))
    writer.release()
    vframes = list(open_source(video))
    assert len(vframes) == 4 and vframes[0][1].shape == (seq.height, seq.width, 3)

    cv2.imwrite(str(folder / "0009.png"), np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(InputError, match="differs from the first frame"):
        list(open_source(folder))
    with pytest.raises(InputError, match="no such file or folder"):
        open_source(tmp_path / "nope")
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(InputError, match="expected a folder of images or a video file"):
        open_source(tmp_path / "notes.txt")


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "mttjdt", *args], capture_output=True, text=True)


#: Tracker thresholds low enough that the untrained tiny model's weak detections (scores ~0.013) become tracks
#: (applied in this order: each keeps low <= high).
LOW_TRACKER = {"low_score_thresh": 0.005, "high_score_thresh": 0.0125, "new_track_thresh": 0.0125}
LOW_TRACKER_SETS = [a for k, v in LOW_TRACKER.items() for a in ("--set", f"tracker.{k}={v}")]


def test_track_cli_end_to_end_and_clear_errors(model, split, tmp_path):
    ckpt = tmp_path / "model.pt"
    save_checkpoint(ckpt, model, TINY)
    out = tmp_path / "res"
    r = _cli("track", "--weights", str(ckpt), "--data", str(split.root), "--out", str(out), "--no-progress",
             "--seq", split.names[0], "--set", "post.score_threshold=0.01", "--precision", "fp32",
             *LOW_TRACKER_SETS)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[0] == "engine: torch fp32 (asked for)"
    assert (out / f"{split.names[0]}.txt").is_file() and not (out / f"{split.names[1]}.txt").exists()
    # what the CLI wrote is what the library call writes: same rows, same detections
    import dataclasses

    lib = tmp_path / "lib"
    post = dataclasses.replace(postprocess_config_for(TINY), score_threshold=0.01)
    tracker_cfg = preset("mttjdt", **LOW_TRACKER)
    online = OnlineTracker(TorchBackend(model, TINY, precision="fp32"), post, tracker_cfg)
    track_sources([from_sequence(split.sequences[0])], online, lib, "library", progress=False)
    cli_rows = read_result_rows(out / f"{split.names[0]}.txt")
    assert len(cli_rows) > 0
    np.testing.assert_array_equal(cli_rows, read_result_rows(lib / f"{split.names[0]}.txt"))
    a, b = (load_detection_cache(d / f"{split.names[0]}.dets.npz") for d in (out, lib))
    assert [t for t, _ in a] == [t for t, _ in b] == list(range(1, split.sequences[0].num_frames + 1))
    for (_, da), (_, db) in zip(a, b):
        np.testing.assert_array_equal(da.boxes_xyxy, db.boxes_xyxy)
        np.testing.assert_array_equal(da.scores, db.scores)

    # no --weights: the default packaged model tracks (an existing result is kept: a new folder)
    r = _cli("track", "--data", str(split.root), "--out", str(tmp_path / "res_default"), "--no-progress",
             "--seq", split.names[0])
    assert r.returncode == 0, r.stderr
    manifest = json.loads((tmp_path / "res_default" / "manifest.json").read_text())
    assert manifest["done"][split.names[0]]["frames"] == split.sequences[0].num_frames
    assert r.stdout.splitlines()[0] == f"engine: {manifest['engine']['label']} ({manifest['engine']['reason']})"
    # --out naming an existing file: one line, exit 2, before any work
    r = _cli("track", "--weights", str(ckpt), "--data", str(split.root), "--out", str(ckpt))
    assert r.returncode == 2 and r.stderr.strip().startswith("error:") and "a file is there" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = _cli("track", "--weights", "no-such-model", "--data", str(split.root), "--out", str(out))
    assert r.returncode == 2 and "neither a weights file nor a packaged model" in r.stderr
    r = _cli("track", "--weights", str(ckpt), "--data", str(split.root), "--out", str(out), "--set", "bogus=1")
    assert r.returncode == 2 and "expected tracker.<name>=<value>, post.<name>=<value> or model.input_scale=<value>" in r.stderr
    r = _cli("track", "--weights", str(ckpt), "--data", str(split.root), "--out", str(out), "--set", "tracker.nope=1")
    assert r.returncode == 2 and "unknown setting 'nope'" in r.stderr and "Traceback" not in r.stderr
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    r = _cli("track", "--weights", str(bad), "--data", str(split.root), "--out", str(out))
    assert r.returncode == 2 and "bad.pt" in r.stderr and "Traceback" not in r.stderr

"""OnnxBackend: the same input, locations, detections and tracks as the torch path; provider selection."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mttjdt.deploy.export import ExportConfig, export_model
from mttjdt.infer.stream import OnlineTracker, TorchBackend, config_fingerprint, track_sources
from mttjdt.deploy.onnx_backend import (
    OnnxBackend,
    PROVIDER_PREFERENCE,
    preprocess_frame_numpy,
    resolve_providers,
)
from mttjdt.infer.sources import open_source
from mttjdt.errors import InputError
from mttjdt.model import ModelConfig, build_model, postprocess_config_for, preprocess_frame
from mttjdt.tracking import preset

TINY = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)


def detecting_model(seed: int = 0):
    """A random model whose head gives many confident, content-dependent detections (a demanding parity case:
    about a hundred candidates through soft-NMS and the tracker every frame)."""
    torch.manual_seed(seed)
    model = build_model(TINY).eval()
    with torch.no_grad():
        for m in model.head.modules():
            if isinstance(m, torch.nn.Conv2d):
                torch.nn.init.normal_(m.weight, std=0.15)
        model.head.cls_out.bias.fill_(-4.0)
    return model


def moving_boxes(n: int, h: int, w: int, seed: int) -> list[np.ndarray]:
    """Frames of a noisy background with three bright boxes moving at constant velocity."""
    rng = np.random.default_rng(seed)
    bg = (rng.random((h, w, 3)) * 60).astype(np.uint8)
    objects = [(10, 20, 3, 1, 250), (w // 2, h // 2, -2, 2, 180), (w // 4, h - 40, 2, -1, 120)]
    frames = []
    for t in range(n):
        im = bg.copy()
        for x0, y0, vx, vy, c in objects:
            x, y = x0 + vx * t, y0 + vy * t
            im[max(y, 0):y + 14, max(x, 0):x + 20] = c
        frames.append(im)
    return frames


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    model = detecting_model()
    out = tmp_path_factory.mktemp("onnx")
    export_model(model, out, ExportConfig(trace_hw=(64, 96), verify_hw=(64, 64)))
    return model, out


@pytest.mark.parametrize("hw", [(1, 1), (31, 33), (64, 64), (605, 1083)])
def test_prepare_is_bit_identical_to_the_torch_preprocess(hw):
    rng = np.random.default_rng(hw[0])
    img = rng.integers(0, 256, (*hw, 3), dtype=np.uint8)
    xt, mt = preprocess_frame(img, TINY)
    xn, mn = preprocess_frame_numpy(img, TINY.pixel_mean, TINY.pixel_std, TINY.size_divisor)
    assert xn.dtype == np.float32 and xn.shape == tuple(xt.shape)
    np.testing.assert_array_equal(xn, xt.numpy())
    assert mn == mt


def test_prepare_rejects_non_uint8_rgb():
    with pytest.raises(ValueError, match="uint8 RGB"):
        preprocess_frame_numpy(np.zeros((4, 4), np.uint8), TINY.pixel_mean, TINY.pixel_std, 32)
    with pytest.raises(ValueError, match="uint8 RGB"):
        preprocess_frame_numpy(np.zeros((4, 4, 3), np.float32), TINY.pixel_mean, TINY.pixel_std, 32)


def test_resolve_providers():
    avail = ["CPUExecutionProvider", "CUDAExecutionProvider", "TensorrtExecutionProvider", "AzureExecutionProvider"]
    assert resolve_providers(None, avail) == list(PROVIDER_PREFERENCE)
    assert resolve_providers(None, ["AzureExecutionProvider", "CPUExecutionProvider"]) == ["CPUExecutionProvider"]
    assert resolve_providers(["cuda"], avail) == ["CUDAExecutionProvider", "CPUExecutionProvider"]
    assert resolve_providers("cpu", avail) == ["CPUExecutionProvider"]
    assert resolve_providers("trt,cuda", avail) == ["TensorrtExecutionProvider", "CUDAExecutionProvider",
                                                    "CPUExecutionProvider"]
    with pytest.raises(InputError, match="not available"):
        resolve_providers(["cuda"], ["CPUExecutionProvider"])


def test_backend_options_and_errors(pair, tmp_path):
    _, out = pair
    be = OnnxBackend(out, providers="cpu", threads=1)
    assert be.name == "onnx" and be.active_providers == ["CPUExecutionProvider"]
    assert be.model_cfg == TINY
    with pytest.raises(InputError, match="no 'int8' graphs"):
        OnnxBackend(out, precision="int8")
    with pytest.raises(InputError, match="precision"):
        OnnxBackend(out, precision="fp16")
    with pytest.raises(InputError, match="threads"):
        OnnxBackend(out, threads=0)
    with pytest.raises(InputError, match="no model.json"):
        OnnxBackend(tmp_path)


def _canonical(boxes, *cols):
    """Rows sorted by rounded box coordinates: near-equal scores may list in either order."""
    b = np.asarray(boxes).reshape(len(boxes), -1)
    order = np.lexsort(np.round(b, 2).T[::-1])
    return [b[order]] + [np.asarray(c)[order] for c in cols]


def _track(backend, frames):
    online = OnlineTracker(backend, postprocess_config_for(TINY), preset("mttjdt"))
    return [online.step(im) for im in frames], online


def test_online_tracking_gives_the_same_detections_and_tracks(pair):
    model, out = pair
    frames = moving_boxes(8, 128, 160, seed=0)
    outs_t, online_t = _track(TorchBackend(model, TINY, precision="fp32"), frames)
    outs_o, online_o = _track(OnnxBackend(out, threads=2), frames)
    assert online_o.extract_calls == len(frames)  # the feature cache: one backbone run per frame
    assert assert_same_stream(outs_t, outs_o) > 0


def assert_same_stream(outs_a, outs_b) -> int:
    """Two engines' FrameOutputs of the same frames agree: detections (classes exactly, boxes to 1e-3 px plus 1e-5
    of the coordinate, scores to 1e-5) and tracks (ids exactly, boxes likewise). Returns the number of track rows
    compared. The relative part is float32 rounding in another summation order: on the AVX-512 BF16 AMD, torch's
    fp32 kernels and ONNX Runtime's put one box corner of 2,272 at 157 px 1.02e-3 px apart (6.5e-6 of it)."""
    n_tracks = 0
    for a, b in zip(outs_a, outs_b):
        da, db = a.detections, b.detections
        assert len(da) == len(db) > 0
        ba, sa, ca = _canonical(da.boxes_xyxy, da.scores, da.classes)
        bb, sb, cb = _canonical(db.boxes_xyxy, db.scores, db.classes)
        np.testing.assert_array_equal(ca, cb)
        np.testing.assert_allclose(ba, bb, atol=1e-3, rtol=1e-5)
        np.testing.assert_allclose(sa, sb, atol=1e-5)
        oa, ob = np.argsort(a.tracks.ids), np.argsort(b.tracks.ids)
        np.testing.assert_array_equal(np.asarray(a.tracks.ids)[oa], np.asarray(b.tracks.ids)[ob])
        np.testing.assert_allclose(np.asarray(a.tracks.boxes_xyxy)[oa], np.asarray(b.tracks.boxes_xyxy)[ob],
                                   atol=1e-3, rtol=1e-5)
        n_tracks += len(a.tracks.ids)
    return n_tracks


def test_result_files_are_identical(pair, tmp_path):
    """Two short sequences through ``track_sources``: the VisDrone result files of both engines are equal."""
    import cv2

    model, out = pair
    sources = []
    for k, (h, w) in enumerate([(128, 160), (100, 150)]):  # the second is padded to 128x160
        folder = tmp_path / "frames" / f"seq{k}"
        folder.mkdir(parents=True)
        for t, im in enumerate(moving_boxes(6, h, w, seed=k), start=1):
            cv2.imwrite(str(folder / f"{t:07d}.png"), cv2.cvtColor(im, cv2.COLOR_RGB2BGR))
        sources.append(open_source(folder))
    written = {}
    for name, backend in (("torch", TorchBackend(model, TINY, precision="fp32")),
                          ("onnx", OnnxBackend(out, precision="fp32"))):
        online = OnlineTracker(backend, postprocess_config_for(TINY), preset("mttjdt"))
        written[name] = track_sources(sources, online, tmp_path / name, config_fingerprint(TINY), progress=False)
    from mttjdt.data.visdrone import read_result_rows

    for seq in ("seq0", "seq1"):
        a = read_result_rows(written["torch"][seq])
        b = read_result_rows(written["onnx"][seq])
        assert len(a) > 10
        # the same rows: frame, track id, category (and the -1 columns) exactly; coordinates and scores agree to
        # the printed precision (a 1e-6 difference can flip the last printed digit, so bytes may differ there)
        assert a.shape == b.shape
        exact = [0, 1, 7]
        np.testing.assert_array_equal(a[:, exact], b[:, exact])
        np.testing.assert_allclose(a[:, 2:6], b[:, 2:6], atol=0.011)
        np.testing.assert_allclose(a[:, 6], b[:, 6], atol=1.1e-4)


def test_track_cli_onnx_engine_matches_torch_engine(pair, tmp_path):
    """``mttjdt track --engine onnx --model DIR`` vs ``--engine torch --weights CKPT`` on the same frames."""
    from mttjdt.cli import main
    from mttjdt.data.visdrone import read_result_rows

    model, out = pair
    ckpt, folder = _checkpoint_and_clip(model, tmp_path)
    assert main(["track", "--source", str(folder), "--engine", "torch", "--weights", str(ckpt), "--precision", "fp32",
                 "--out", str(tmp_path / "t"), "--no-progress"]) == 0
    assert main(["track", "--source", str(folder), "--engine", "onnx", "--model", str(out), "--providers", "cpu",
                 "--threads", "1", "--out", str(tmp_path / "o"), "--no-progress"]) == 0
    a = read_result_rows(tmp_path / "t" / "clip.txt")
    b = read_result_rows(tmp_path / "o" / "clip.txt")
    assert len(a) > 5 and a.shape == b.shape
    np.testing.assert_array_equal(a[:, [0, 1, 7]], b[:, [0, 1, 7]])
    np.testing.assert_allclose(a[:, 2:7], b[:, 2:7], atol=0.011)


def test_track_cli_input_scale_override_reaches_both_engines(pair, tmp_path):
    """``--set model.input_scale=1.5``: both engines resize the frames (same tracks as each other, other
    detections than at native scale), and the boxes stay in the frame's pixels."""
    from mttjdt.cli import main
    from mttjdt.data.visdrone import read_result_rows

    model, out = pair
    ckpt, folder = _checkpoint_and_clip(model, tmp_path)
    common = ["track", "--source", str(folder), "--no-progress", "--threads", "1", "--precision", "fp32"]
    assert main(common + ["--weights", str(ckpt), "--out", str(tmp_path / "native")]) == 0
    assert main(common + ["--weights", str(ckpt), "--out", str(tmp_path / "t"), "--set", "model.input_scale=1.5"]) == 0
    assert main(common + ["--engine", "onnx", "--model", str(out), "--providers", "cpu", "--out", str(tmp_path / "o"),
                          "--set", "model.input_scale=1.5"]) == 0
    native = read_result_rows(tmp_path / "native" / "clip.txt")
    a = read_result_rows(tmp_path / "t" / "clip.txt")
    b = read_result_rows(tmp_path / "o" / "clip.txt")
    assert len(a) > 5 and a.shape == b.shape
    np.testing.assert_array_equal(a[:, [0, 1, 7]], b[:, [0, 1, 7]])
    np.testing.assert_allclose(a[:, 2:7], b[:, 2:7], atol=0.011)
    assert a.shape != native.shape or not np.allclose(a[:, 2:6], native[:, 2:6], atol=0.5)
    x, y, w, h = a[:, 2], a[:, 3], a[:, 4], a[:, 5]
    assert (x + w).max() <= 128 * 1.05 and (y + h).max() <= 96 * 1.05  # frame pixels, not network pixels
    assert main(common + ["--weights", str(ckpt), "--out", str(tmp_path / "bad"), "--set", "model.fpn_channels=8"]) == 2


def _checkpoint_and_clip(model, tmp_path):
    """The pair's torch model as a checkpoint file and a 5-frame 96x128 clip of moving boxes as a PNG folder."""
    import cv2

    from mttjdt.model import save_checkpoint

    ckpt = tmp_path / "model.pt"
    save_checkpoint(ckpt, model, TINY)
    folder = tmp_path / "clip"
    folder.mkdir()
    for t, im in enumerate(moving_boxes(5, 96, 128, seed=7), start=1):
        cv2.imwrite(str(folder / f"{t:07d}.png"), cv2.cvtColor(im, cv2.COLOR_RGB2BGR))
    return ckpt, folder

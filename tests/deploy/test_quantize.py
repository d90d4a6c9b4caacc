"""Static int8 QDQ quantization: calibration frames, the int8 variant in the manifest, outputs near fp32."""

from __future__ import annotations

import json

import cv2
import numpy as np
import onnx
import pytest
import torch

from mttjdt.deploy.export import ExportConfig, export_model, read_manifest, sha256_file
from mttjdt.deploy.onnx_backend import OnnxBackend
from mttjdt.deploy.quantize import QuantizeConfig, calibration_pairs, output_conv_nodes, quantize_export
from mttjdt.errors import InputError
from mttjdt.model import ModelConfig, build_model

TINY = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)


def _frames(n, h=96, w=128, seed=0):
    rng = np.random.default_rng(seed)
    base = (rng.random((h, w + 2 * n, 3)) * 255).astype(np.uint8)
    return [np.ascontiguousarray(base[:, 2 * t : 2 * t + w]) for t in range(n)]  # a panning camera


def _write_folder(folder, frames):
    folder.mkdir(parents=True)
    for t, im in enumerate(frames, start=1):
        cv2.imwrite(str(folder / f"{t:07d}.png"), cv2.cvtColor(im, cv2.COLOR_RGB2BGR))


@pytest.fixture(scope="module")
def quantized(tmp_path_factory):
    torch.manual_seed(0)
    model = build_model(TINY).eval()
    out = tmp_path_factory.mktemp("q")
    export_model(model, out, ExportConfig(trace_hw=(64, 96), verify_hw=None))
    frames = _frames(6)
    manifest = quantize_export(out, list(zip(frames[:-1], frames[1:])), QuantizeConfig(num_pairs=4), "panning noise")
    return out, manifest


def test_int8_variant_is_recorded_with_hashes_and_calibration(quantized):
    out, manifest = quantized
    data = json.loads((out / "model.json").read_text())
    assert set(data["variants"]) == {"fp32", "int8"}
    rec = data["variants"]["int8"]
    for part in ("backbone", "head"):
        assert rec[part]["sha256"] == sha256_file(out / rec[part]["file"])
    q = rec["quantization"]
    assert q["calibration_pairs"] == 4 and q["calibration_source"] == "panning noise"
    assert q["per_channel"] is True and q["format"] == "QDQ"
    assert set(q["agreement_with_fp32"]) == {"cls_logits", "id_logits", "reg", "ctr"}
    read_manifest(out)  # still valid


def _fp32_weight_convs(path):
    head = onnx.load(str(path)).graph
    producer = {o: n for n in head.node for o in n.output}
    convs = [n for n in head.node if n.op_type == "Conv"]
    fp32 = {n.name for n in convs if not (producer.get(n.input[1]) is not None
                                          and producer[n.input[1]].op_type == "DequantizeLinear")}
    return fp32, convs


def test_graphs_are_quantized_except_the_regression_output_conv(quantized):
    out, manifest = quantized
    for part in ("backbone", "head"):
        g = onnx.load(str(out / manifest.variants["int8"][part]["file"])).graph
        ops = [n.op_type for n in g.node]
        assert ops.count("QuantizeLinear") > 0 and ops.count("DequantizeLinear") > 0
    # the head's reg conv keeps fp32 weights (one node per level: the head's weights are shared over levels)
    kept = set(manifest.variants["int8"]["quantization"]["fp32_nodes"]["head"])
    assert len(kept) == len(TINY.strides)
    fp32, convs = _fp32_weight_convs(out / manifest.variants["int8"]["head"]["file"])
    assert fp32 == kept and len(convs) > len(kept)
    assert manifest.variants["int8"]["quantization"]["fp32_nodes"]["backbone"] == []


def test_fp32_outputs_selects_the_kept_convs(tmp_path):
    torch.manual_seed(2)
    export_model(build_model(TINY).eval(), tmp_path, ExportConfig(trace_hw=(64, 64), verify_hw=None))
    f = _frames(3)
    m = quantize_export(tmp_path, [(f[0], f[1])],
                        QuantizeConfig(num_pairs=1, fp32_outputs=("cls_logits", "id_logits", "reg", "ctr")))
    kept = set(m.variants["int8"]["quantization"]["fp32_nodes"]["head"])
    assert len(kept) == 4 * len(TINY.strides)
    assert _fp32_weight_convs(tmp_path / "head.int8.onnx")[0] == kept
    m = quantize_export(tmp_path, [(f[0], f[1])], QuantizeConfig(num_pairs=1, fp32_outputs=()))
    assert m.variants["int8"]["quantization"]["fp32_nodes"]["head"] == []
    assert _fp32_weight_convs(tmp_path / "head.int8.onnx")[0] == set()


def test_int8_outputs_stay_close_to_fp32(quantized, tmp_path):
    """The int8 graphs this CPU kind runs accurately stay close to fp32: the default 8-bit ones where the CPU has
    VNNI; where it has none (AVX2 only), the 8-bit graphs can saturate its kernels, ``auto`` does not run them, and
    7-bit ones are checked instead."""
    from mttjdt.precision import detect_capabilities

    out, manifest = quantized
    if detect_capabilities().vnni:
        _assert_int8_close(out)
        assert OnnxBackend(out).choice.precision == "int8"  # auto runs them here
    else:
        assert OnnxBackend(out).choice.precision == "fp32" and "saturate" in OnnxBackend(out).choice.reason
        torch.manual_seed(0)
        export_model(build_model(TINY).eval(), tmp_path, ExportConfig(trace_hw=(64, 96), verify_hw=None))
        f = _frames(6)
        quantize_export(tmp_path, list(zip(f[:-1], f[1:])), QuantizeConfig(num_pairs=4, reduce_range=True))
        _assert_int8_close(tmp_path)


def _assert_int8_close(out):
    fp = OnnxBackend(out, precision="fp32")
    q = OnnxBackend(out, precision="int8")
    assert q.name == "onnx-int8"
    frames = _frames(3, seed=1)  # other frames than the calibration ones
    x0, _ = fp.prepare(frames[0])
    x1, _ = fp.prepare(frames[1])
    a = fp.head(fp.extract(x0), fp.extract(x1))
    b = q.head(q.extract(x0), q.extract(x1))
    for k in a:
        assert b[k].shape == a[k].shape
        corr = np.corrcoef(a[k].ravel(), b[k].ravel())[0, 1]
        assert corr > 0.98, (k, corr)
    # differences are quantization-sized, not garbage
    assert np.abs(a["cls_logits"] - b["cls_logits"]).max() < 0.5


def test_7_bit_int8_weights_cannot_saturate_avx2_pair_sums(quantized, tmp_path):
    """7-bit weights (``reduce_range``) keep every pair of uint8 x int8 products inside the 16-bit lanes AVX2
    without VNNI adds them in, so such graphs compute the same integers on both CPU kinds; the default 8-bit weights
    overflow them (which is why ``auto`` runs an 8-bit export in fp32 on AVX2-only CPUs)."""
    from mttjdt.deploy.quantize import INT16_MAX, u8s8_pair_sum_bound

    out, manifest = quantized
    q = manifest.variants["int8"]["quantization"]
    assert q["reduce_range"] is False  # the default: 8-bit weights
    for part in ("backbone", "head"):
        bound = u8s8_pair_sum_bound(out / manifest.variants["int8"][part]["file"])
        assert bound > INT16_MAX and q["u8s8_pair_sum_bound"][part] == bound
    torch.manual_seed(0)
    export_model(build_model(TINY).eval(), tmp_path, ExportConfig(trace_hw=(64, 96), verify_hw=None))
    f = _frames(6)
    m7 = quantize_export(tmp_path, list(zip(f[:-1], f[1:])), QuantizeConfig(num_pairs=4, reduce_range=True))
    for part in ("backbone", "head"):
        assert 0 < u8s8_pair_sum_bound(tmp_path / m7.variants["int8"][part]["file"]) <= INT16_MAX
    assert u8s8_pair_sum_bound(tmp_path / "backbone.onnx") == 0  # fp32 graph: no int8 weights
    # 7-bit graphs run accurately on any kind (here: correlation with fp32 as in the test below)
    _assert_int8_close(tmp_path)


def _emulate_avx2_u8s8(a_u8: np.ndarray, w_s8: np.ndarray) -> np.ndarray:
    """``a (M, K) uint8 @ w (K, N) int8`` as AVX2 without VNNI computes it: each pair of adjacent products summed
    and saturated to int16 (vpmaddubsw), then the pairs added in int32."""
    prod = a_u8.astype(np.int32)[:, :, None] * w_s8.astype(np.int32)[None, :, :]  # (M, K, N)
    pairs = prod[:, 0::2, :] + prod[:, 1::2, :]  # (M, K/2, N)
    return np.clip(pairs, -32768, 32767).sum(axis=1)


def test_emulated_avx2_arithmetic_is_exact_with_7_bit_weights_only():
    rng = np.random.default_rng(0)
    a = rng.integers(200, 256, size=(64, 32)).astype(np.uint8)  # bright post-ReLU activations
    for qmax, exact in ((64, True), (127, False)):
        w = rng.integers(-qmax, qmax + 1, size=(32, 8)).astype(np.int8)
        w[:2] = qmax  # one pair of large same-sign weights
        ref = a.astype(np.int64) @ w.astype(np.int64)
        assert np.array_equal(_emulate_avx2_u8s8(a, w), ref) == exact


def test_reexport_drops_stale_int8_graphs(tmp_path):
    torch.manual_seed(1)
    model = build_model(TINY).eval()
    export_model(model, tmp_path, ExportConfig(trace_hw=(64, 64), verify_hw=None))
    f = _frames(3)
    quantize_export(tmp_path, [(f[0], f[1])], QuantizeConfig(num_pairs=1))
    assert "int8" in read_manifest(tmp_path).variants
    export_model(model, tmp_path, ExportConfig(trace_hw=(64, 64), verify_hw=None))
    assert set(read_manifest(tmp_path).variants) == {"fp32"}


def test_calibration_pairs_from_folders_and_splits(tmp_path):
    frames = _frames(10)
    _write_folder(tmp_path / "images", frames)
    pairs = calibration_pairs(tmp_path / "images", 3)
    assert len(pairs) == 3
    for prev, cur in pairs:  # consecutive frames: the panning shifts by 2 px
        np.testing.assert_array_equal(prev[:, 2:], cur[:, :-2])
    assert pairs[0][0].shape == (96, 128, 3) and pairs[0][0].dtype == np.uint8
    # more pairs than frames: every consecutive pair once
    assert len(calibration_pairs(tmp_path / "images", 50)) == 9
    # a VisDrone split with two sequences: pairs from both
    split = tmp_path / "split"
    _write_folder(split / "sequences" / "a", _frames(4, seed=2))
    _write_folder(split / "sequences" / "b", _frames(4, seed=3))
    pairs = calibration_pairs(split, 4)
    assert len(pairs) == 4
    with pytest.raises(InputError, match="not found"):
        calibration_pairs(tmp_path / "missing", 2)
    _write_folder(tmp_path / "single", frames[:1])
    with pytest.raises(InputError, match="two or more frames"):
        calibration_pairs(tmp_path / "single", 2)


def test_output_conv_nodes_on_a_toy_graph(tmp_path):
    class Toy(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.a = torch.nn.Conv2d(3, 4, 3, padding=1)
            self.b = torch.nn.Conv2d(4, 2, 1)
            self.c = torch.nn.Conv2d(4, 1, 1)

        def forward(self, x):
            h = torch.relu(self.a(x))
            return torch.exp(self.b(h)).flatten(1), self.c(h)

    path = tmp_path / "toy.onnx"
    prog = torch.onnx.export(Toy().eval(), (torch.randn(1, 3, 8, 8),), dynamo=True, opset_version=18,
                             external_data=False, verbose=False)
    prog.save(str(path))
    g = onnx.load(str(path)).graph
    convs = [n for n in g.node if n.op_type == "Conv"]
    found = output_conv_nodes(path)
    assert len(convs) == 3 and len(found) == 2
    assert len(output_conv_nodes(path, [g.output[0].name])) == 1
    with pytest.raises(ValueError, match="no graph output"):
        output_conv_nodes(path, ["nope"])
    first = [n.name for n in convs if n.input[0] == g.input[0].name]
    assert first and first[0] not in found


def test_quantize_config_validation():
    with pytest.raises(ValueError):
        QuantizeConfig(num_pairs=0)
    with pytest.raises(ValueError, match="unknown head output"):
        QuantizeConfig(fp32_outputs=("boxes",))


def test_nncf_refuses_onnxruntime_only_settings(tmp_path, capsys):
    assert QuantizeConfig(quantizer="nncf").quantizer == "nncf"
    for bad in ({"calibrate_method": "entropy"}, {"reduce_range": True}, {"activation_type": "int8"}):
        with pytest.raises(ValueError, match="onnxruntime's settings"):
            QuantizeConfig(quantizer="nncf", **bad)
    with pytest.raises(ValueError, match="quantizer"):
        QuantizeConfig(quantizer="tensorrt")
    from mttjdt.cli import main

    split = tmp_path / "calib"
    _write_folder(split, _frames(3))
    assert main(["export", "--weights", "mttjdt-synth-w16-fast-v1", "--out", str(tmp_path / "x"), "--int8",
                 "--calib-data", str(split), "--quantizer", "nncf", "--weight-bits", "7"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--weight-bits 7" in err and "onnxruntime's settings" in err
    assert not (tmp_path / "x").exists()  # refused before the export

"""OpenVinoBackend: fp32 gives the same detections and tracks as ONNX Runtime on the same export (and so as torch,
tests/deploy/test_onnx_backend.py), int8 runs the QDQ graphs with outputs near fp32, the CLI engine, the errors.

Run in a process of their own by tests/deploy/test_openvino_backend.py: with OpenVINO's runtime loaded, a later
test of the suite that trains with spawned DataLoader workers and aborts an attempt (tests/gpu/test_gpu_run.py)
crashed the pytest process (SIGSEGV, on the AVX2 machine, not reproduced with a toy OpenVINO graph); a deployed
tracker runs OpenVINO in its own process too."""

from __future__ import annotations

import numpy as np
import pytest

from mttjdt.cli import main
from mttjdt.deploy.export import ExportConfig, export_model
from mttjdt.deploy.onnx_backend import OnnxBackend
from mttjdt.deploy.openvino_backend import OpenVinoBackend, openvino_available
from mttjdt.deploy.quantize import QuantizeConfig, quantize_export
from mttjdt.errors import InputError
from tests.deploy.test_onnx_backend import TINY, _track, assert_same_stream, detecting_model, moving_boxes


def test_openvino_is_installed_with_the_models_dependencies():
    assert openvino_available()  # pyproject: a dependency, so no test below may skip for want of it


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    model = detecting_model()
    out = tmp_path_factory.mktemp("ov")
    export_model(model, out, ExportConfig(trace_hw=(64, 96), verify_hw=(64, 64)))
    frames = moving_boxes(6, 128, 160, seed=3)
    quantize_export(out, list(zip(frames[:-1], frames[1:])), QuantizeConfig(num_pairs=4), "moving boxes")
    return out


def test_fp32_gives_the_same_detections_and_tracks_as_onnx_runtime(export):
    frames = moving_boxes(8, 128, 160, seed=0)
    outs_o, _ = _track(OnnxBackend(export, providers="cpu", threads=2, precision="fp32"), frames)
    ov = OpenVinoBackend(export, threads=2, precision="fp32")
    assert (ov.name, ov.choice.label, ov.model_cfg) == ("openvino", "openvino fp32", TINY)
    outs_v, online_v = _track(ov, frames)
    assert online_v.extract_calls == len(frames)  # the feature cache: one backbone run per frame
    assert assert_same_stream(outs_o, outs_v) > 0


def test_the_raw_maps_match_onnx_runtime_in_fp32_and_in_int8(export):
    img = moving_boxes(1, 96, 128, seed=5)[0]
    o = OnnxBackend(export, providers="cpu", precision="fp32")
    oq = OnnxBackend(export, providers="cpu", precision="int8")
    v = OpenVinoBackend(export, precision="fp32")
    q = OpenVinoBackend(export, precision="int8")
    def raw(b):
        x, _ = b.prepare(img)  # each backend's own input: NCHW for ONNX Runtime, NHWC for OpenVINO
        f = b.extract(x)
        return b.head(f, f)

    ro, roq, rv, rq = (raw(b) for b in (o, oq, v, q))
    xo, _ = o.prepare(img)
    xv, meta = v.prepare(img)
    assert xv.shape == (1, *xo.shape[2:], 3) and np.array_equal(xv[0].transpose(2, 0, 1), xo[0])
    for a, b in zip(v.locations(xv), o.locations(xo)):
        np.testing.assert_array_equal(a, b)
    for k in ro:
        np.testing.assert_allclose(rv[k], ro[k], atol=1e-4, rtol=1e-4)
        # the int8 graphs: OpenVINO's int8 kernels on the same QDQ graph are as accurate as ONNX Runtime's (mean
        # absolute error against fp32; measured 0.19 against 0.20 on the class logits), and closer to ONNX
        # Runtime's int8 than ONNX Runtime's is to fp32 (their rounding and requantisation differ, so not equal;
        # on the AVX-512 BF16 AMD the id logits' distance was 0.77 of it)
        ov_err = float(np.abs(rq[k] - ro[k]).mean())
        ort_err = float(np.abs(roq[k] - ro[k]).mean())
        assert ov_err <= 1.2 * ort_err, (k, ov_err, ort_err)
        assert float(np.abs(rq[k] - roq[k]).mean()) < ort_err, k
        assert not np.array_equal(rq[k], rv[k])  # it really ran the int8 graphs
    # the features are copies: the next frame does not overwrite the cached ones
    f1 = v.extract(xv)
    keep = [a.copy() for a in f1]
    v.extract(np.zeros_like(xv))
    assert all(np.array_equal(a, b) for a, b in zip(f1, keep))


def test_bf16_runs_the_fp32_graphs_at_bf16_precision(export):
    """bf16 is OpenVINO's inference precision over the fp32 graphs (an export has no bf16 graphs of its own): the
    maps stay within bf16's rounding of fp32's (8 mantissa bits: relative error ~4e-3 a product)."""
    from mttjdt.precision import detect_capabilities

    caps = detect_capabilities()
    if not (caps.amx_bf16 or caps.avx512_bf16):  # e.g. AVX2 (or restricted to it): refused in words, not a crash
        with pytest.raises(InputError, match="OpenVINO bf16 needs a CPU with native bf16"):
            OpenVinoBackend(export, precision="bf16")
        return
    img = moving_boxes(1, 96, 128, seed=5)[0]
    v = OpenVinoBackend(export, precision="fp32")
    b = OpenVinoBackend(export, precision="bf16")
    assert (b.name, b.precision, b.choice.requested) == ("openvino-bf16", "bf16", "bf16")
    assert b._config["INFERENCE_PRECISION_HINT"] == "bf16"
    x, _ = v.prepare(img)
    fv, fb = v.extract(x), b.extract(x)
    rv, rb = v.head(fv, fv), b.head(fb, fb)
    for k in rv:
        scale = float(np.abs(rv[k]).max()) + 1e-6
        assert float(np.abs(rb[k] - rv[k]).max()) <= 0.1 * scale, k


def test_track_cli_openvino_engine_matches_onnx(export, tmp_path, capsys):
    import cv2

    folder = tmp_path / "frames"
    folder.mkdir()
    for t, im in enumerate(moving_boxes(6, 96, 128, seed=1), start=1):
        cv2.imwrite(str(folder / f"{t:07d}.png"), cv2.cvtColor(im, cv2.COLOR_RGB2BGR))
    base = ["track", "--source", str(folder), "--model", str(export), "--precision", "fp32", "--no-progress"]
    assert main(base + ["--engine", "onnx", "--providers", "cpu", "--out", str(tmp_path / "o")]) == 0
    assert main(base + ["--engine", "openvino", "--out", str(tmp_path / "v")]) == 0
    a = np.loadtxt(tmp_path / "o" / "frames.txt", delimiter=",", ndmin=2)
    b = np.loadtxt(tmp_path / "v" / "frames.txt", delimiter=",", ndmin=2)
    assert len(a) > 5 and a.shape == b.shape
    np.testing.assert_array_equal(a[:, [0, 1, 7]], b[:, [0, 1, 7]])
    np.testing.assert_allclose(a[:, 2:7], b[:, 2:7], atol=0.011)
    # --engine auto with an export: OpenVINO (it is installed), and the first line says so
    capsys.readouterr()
    assert main(base + ["--out", str(tmp_path / "auto")]) == 0
    assert capsys.readouterr().out.startswith("engine: openvino fp32 (asked for)")


def test_errors(export, tmp_path):
    with pytest.raises(InputError, match="precision must be one of"):
        OpenVinoBackend(export, precision="fp16")
    with pytest.raises(InputError, match="threads must be >= 1"):
        OpenVinoBackend(export, threads=0)
    with pytest.raises(InputError):
        OpenVinoBackend(tmp_path / "nothing")
    assert main(["track", "--source", str(tmp_path), "--engine", "openvino", "--out", str(tmp_path / "x")]) == 2


def test_nncf_int8_graphs_run_on_openvino(tmp_path):
    """OpenVINO's own post-training quantizer (``QuantizeConfig(quantizer="nncf")``): QDQ graphs recorded as the
    int8 variant, the regression output's conv kept fp32 (NNCF's ignored scope), and OpenVINO running them. On this
    toy model NNCF's backbone is as close to fp32 as onnxruntime's (feature correlations measured 0.974-0.991
    against 0.975-0.989) but its head is not (class logits 0.89 on fp32 features against 0.997 for onnxruntime's
    conv-only head; 0.85 end to end): the floors below are those measurements', and which quantizer the packaged
    models should use is measured on their own held-out split (docs/speed.md), not here."""
    import onnx

    export_model(detecting_model(), tmp_path, ExportConfig(trace_hw=(64, 96), verify_hw=None))
    frames = moving_boxes(12, 128, 160, seed=3)
    m = quantize_export(tmp_path, list(zip(frames[:-1], frames[1:])), QuantizeConfig(num_pairs=11, quantizer="nncf"),
                        "moving boxes")
    q = m.variants["int8"]["quantization"]
    assert q["quantizer"] == "nncf" and q["calibration_pairs"] == 11
    head = onnx.load(str(tmp_path / m.variants["int8"]["head"]["file"])).graph
    producer = {o: n for n in head.node for o in n.output}
    kept = set(q["fp32_nodes"]["head"])
    assert len(kept) == len(TINY.strides)  # the reg output's conv, once per level
    for n in head.node:
        if n.op_type == "Conv":
            w = producer.get(n.input[1])
            assert (w is not None and w.op_type == "DequantizeLinear") == (n.name not in kept), n.name
    img = moving_boxes(2, 96, 128, seed=7)
    v, qv = OpenVinoBackend(tmp_path, precision="fp32"), OpenVinoBackend(tmp_path, precision="int8")
    fa, fb = v.extract(v.prepare(img[0])[0]), qv.extract(qv.prepare(img[0])[0])
    for x, y in zip(fa, fb):
        assert np.corrcoef(x.ravel(), y.ravel())[0, 1] > 0.97
    f1 = v.extract(v.prepare(img[1])[0])
    a, b = v.head(fa, f1), qv.head(fa, f1)
    assert not np.array_equal(a["cls_logits"], b["cls_logits"])  # it ran the int8 head
    assert np.corrcoef(a["cls_logits"].ravel(), b["cls_logits"].ravel())[0, 1] > 0.85


def test_the_int8_accuracy_record_pools_its_sequences(export, tmp_path):
    """``record_int8_accuracy`` tracks a split with both precisions and writes, per sequence, the GT boxes and the
    FN + FP + IDSW of each: MOTA pooled from them is the recorded MOTA, and the recorded error is their jackknife's."""
    import shutil

    from mttjdt.deploy.accuracy import jackknife_mota_loss, record_int8_accuracy
    from mttjdt.deploy.export import read_manifest

    export = shutil.copytree(export, tmp_path / "export")  # the record changes model.json: not the shared fixture's
    split = tmp_path / "tune"
    assert main(["synth", str(split), "--sequences", "3", "--frames", "4", "--size", "160x128", "--seed", "11",
                 "--no-progress"]) == 0
    acc = record_int8_accuracy(export, split, "openvino", threads=2, progress=False)
    assert read_manifest(export).variants["int8"]["accuracy"] == acc  # written into model.json
    seqs = acc["per_sequence"]
    assert (acc["sequences"], acc["frames"], sorted(r["frames"] for r in seqs.values())) == (3, 12, [4, 4, 4])
    gt = sum(r["num_objects"] for r in seqs.values())
    assert gt > 0
    for p in ("fp32", "int8"):
        assert acc[f"mota_{p}"] == pytest.approx(1 - sum(r[f"errors_{p}"] for r in seqs.values()) / gt)
    loss, se = jackknife_mota_loss(seqs)
    assert loss == pytest.approx(acc["mota_fp32"] - acc["mota_int8"])
    assert acc["mota_loss_se"] == pytest.approx(se) and se >= 0

"""ONNX export: two graphs with dynamic H, W, a manifest that describes them, and torch/ONNX Runtime parity."""

from __future__ import annotations

import json

import numpy as np
import onnx
import pytest
import torch

from mttjdt.deploy.export import (
    MANIFEST_NAME,
    ExportConfig,
    export_checkpoint,
    export_model,
    read_manifest,
    sha256_file,
)
from mttjdt.infer.stream import TorchBackend
from mttjdt.deploy.onnx_backend import OnnxBackend
from mttjdt.errors import InputError
from mttjdt.model import ModelConfig, build_model, save_checkpoint

TINY = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)
FAST_EXPORT = ExportConfig(trace_hw=(64, 96), verify_hw=(64, 64))


def tiny_model(seed: int = 0, cfg: ModelConfig = TINY):
    torch.manual_seed(seed)
    model = build_model(cfg).eval()
    # Random BN statistics and affine params, so the backbone is not the identity-ish init (a stronger check).
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.2, 0.2)
                m.running_var.uniform_(0.5, 1.5)
                m.weight.uniform_(0.5, 1.5)
                m.bias.uniform_(-0.2, 0.2)
    return model


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    model = tiny_model()
    out = tmp_path_factory.mktemp("export")
    manifest = export_model(model, out, FAST_EXPORT)
    return model, out, manifest


def test_export_writes_two_graphs_and_manifest(exported):
    model, out, manifest = exported
    assert (out / "backbone.onnx").is_file() and (out / "head.onnx").is_file()
    data = json.loads((out / MANIFEST_NAME).read_text())
    assert data["opset"] == 18
    assert data["strides"] == [8, 16, 32]
    assert data["classes"]["model_class_to_category"] == list(range(1, 11))
    assert data["classes"]["names"][0] == "pedestrian" and len(data["classes"]["names"]) == 10
    assert data["input"]["pixel_mean"] == list(TINY.pixel_mean)
    assert data["input"]["pixel_std"] == list(TINY.pixel_std)
    assert data["backbone"]["outputs"] == ["p3", "p4", "p5"]
    assert data["head"]["inputs"] == ["prev_p3", "prev_p4", "prev_p5", "cur_p3", "cur_p4", "cur_p5"]
    assert data["head"]["outputs"] == ["cls_logits", "id_logits", "reg", "ctr"]
    for part in ("backbone", "head"):
        rec = data["variants"]["fp32"][part]
        assert rec["sha256"] == sha256_file(out / rec["file"])
    # the config round-trips exactly
    assert read_manifest(out).model_config == TINY
    # verification at export time was recorded and is tight
    assert max(data["verification"]["max_abs_diff"].values()) < 1e-4
    for name in ("backbone.onnx", "head.onnx"):
        opsets = {o.domain: o.version for o in onnx.load(str(out / name)).opset_import}
        assert opsets[""] == 18


def test_graph_inputs_have_dynamic_height_and_width(exported):
    _, out, _ = exported
    for name in ("backbone.onnx", "head.onnx"):
        g = onnx.load(str(out / name)).graph
        for inp in g.input:
            dims = inp.type.tensor_type.shape.dim
            assert dims[0].dim_value == 1  # batch of one frame
            assert dims[1].dim_value > 0  # channels fixed
            assert dims[2].dim_param and dims[3].dim_param, f"{name}:{inp.name} H/W not dynamic"


def _random_frames(rng, h, w, n=2):
    return [rng.integers(0, 256, (h, w, 3), dtype=np.uint8) for _ in range(n)]


@pytest.mark.parametrize("hw", [(608, 1088), (100, 150)])
def test_raw_outputs_match_torch_within_1e4(exported, hw):
    """The parity test: a random-init model, real-size (and unpadded odd-size) frames, prev != cur."""
    model, out, _ = exported
    tb = TorchBackend(model, TINY, precision="fp32")
    ob = OnnxBackend(out, threads=2)
    rng = np.random.default_rng(1)
    prev_img, cur_img = _random_frames(rng, *hw)
    tx_p, _ = tb.prepare(prev_img)
    tx_c, _ = tb.prepare(cur_img)
    ox_p, _ = ob.prepare(prev_img)
    ox_c, _ = ob.prepare(cur_img)
    np.testing.assert_array_equal(ox_c, tx_c.numpy())
    tf_p, tf_c = tb.extract(tx_p), tb.extract(tx_c)
    of_p, of_c = ob.extract(ox_p), ob.extract(ox_c)
    for a, b in zip(of_c, tf_c):
        np.testing.assert_allclose(a, b.numpy(), atol=1e-4, rtol=0)
    raw_t = tb.head(tf_p, tf_c)
    raw_o = ob.head(of_p, of_c)
    assert set(raw_o) == set(raw_t) == {"cls_logits", "id_logits", "reg", "ctr"}
    for k in raw_t:
        assert raw_o[k].shape == raw_t[k].shape
        # reg is in pixels (tens to hundreds): 1e-4 absolute plus 1e-5 relative
        np.testing.assert_allclose(raw_o[k], raw_t[k], atol=1e-4, rtol=1e-5, err_msg=k)
    # the head really uses both frames: swapping them changes the output
    swapped = ob.head(of_c, of_p)
    assert np.abs(swapped["reg"] - raw_o["reg"]).max() > 1e-3
    # locations agree with the model's
    pt, st = tb.locations(tx_c)
    po, so = ob.locations(ox_c)
    np.testing.assert_array_equal(po, pt)
    np.testing.assert_array_equal(so, st)
    assert raw_o["cls_logits"].shape[0] == len(po)


def test_read_manifest_rejects_tampered_or_foreign_folders(exported, tmp_path):
    _, out, _ = exported
    with pytest.raises(InputError, match="no such export folder"):
        read_manifest(tmp_path / "missing")
    with pytest.raises(InputError, match="no model.json"):
        read_manifest(tmp_path)
    # a copy whose head graph was replaced by another file
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    (copy / "head.onnx").write_bytes((copy / "backbone.onnx").read_bytes())
    with pytest.raises(InputError, match="does not match the hash"):
        read_manifest(copy)
    read_manifest(copy, check_hashes=False)  # allowed when asked
    (copy / "head.onnx").unlink()
    with pytest.raises(InputError, match="head graph missing"):
        read_manifest(copy, check_hashes=False)
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / MANIFEST_NAME).write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(InputError, match="not an mttjdt ONNX manifest"):
        read_manifest(bad)
    (bad / MANIFEST_NAME).write_text("{not json")
    with pytest.raises(InputError, match="unreadable manifest"):
        read_manifest(bad)


def test_export_config_validation():
    with pytest.raises(ValueError):
        ExportConfig(opset=11)
    with pytest.raises(ValueError):
        ExportConfig(trace_hw=(0, 64))
    with pytest.raises(ValueError):
        ExportConfig(verify_hw=(64,))


def test_export_checkpoint_records_its_source(tmp_path):
    model = tiny_model(seed=3)
    ckpt = tmp_path / "model.pt"
    save_checkpoint(ckpt, model, TINY)
    manifest = export_checkpoint(ckpt, tmp_path / "onnx", ExportConfig(trace_hw=(64, 64), verify_hw=None))
    assert manifest.data["source"]["checkpoint_sha256"] == sha256_file(ckpt)
    assert manifest.data["verification"] is None
    assert manifest.model_config == TINY


def test_cli_export_and_errors(tmp_path, capsys):
    from mttjdt.cli import main

    model = tiny_model(seed=4)
    ckpt = tmp_path / "model.pt"
    save_checkpoint(ckpt, model, TINY)
    out = tmp_path / "onnx"
    assert main(["export", "--weights", str(ckpt), "--out", str(out), "--trace-size", "64x64"]) == 0
    assert (out / MANIFEST_NAME).is_file()
    printed = capsys.readouterr().out
    assert "backbone.onnx" in printed and "head.onnx" in printed
    # bad input: one error line, exit 2
    assert main(["export", "--weights", str(tmp_path / "nope.pt"), "--out", str(out)]) == 2
    assert "error:" in capsys.readouterr().err
    assert main(["export", "--weights", str(ckpt), "--out", str(out), "--int8"]) == 2
    assert "--calib-data" in capsys.readouterr().err


# ---- the benchmark harness (mttjdt bench model) runs on exports like these: its bookkeeping, not its timings


def test_bench_worker_runs_both_pipelines_on_torch_and_onnx(exported, tmp_path):
    from mttjdt.bench.model import run_worker

    model, out, _ = exported
    ckpt = tmp_path / "tiny.pt"
    save_checkpoint(ckpt, model, TINY)
    for engine in ("torch", "torch-bf16", "onnx"):
        for pipeline in ("cache", "recompute"):
            spec = {"hw": [64, 96], "engine": engine, "pipeline": pipeline, "threads": 1, "frames": 2, "warmup": 1,
                    "seed": 0, "objects": 5, "weights": str(ckpt), "onnx_dir": str(out), "data": None}
            res = run_worker(spec)
            assert res["frames"] == 2
            for k in ("backbone", "head", "decode", "tracker", "e2e", "net"):
                assert res[k] >= 0.0
            assert res["e2e"] >= res["net"]


def test_bench_runs_each_configuration_in_a_process_and_writes_csv(tmp_path, capsys):
    import csv

    from mttjdt.cli import main
    from mttjdt.bench.model import BenchConfig, format_table, run_benchmark, synthetic_frames

    frames = synthetic_frames(3, (48, 80), objects=4, seed=1)
    assert len(frames) == 3 and frames[0].shape == (48, 80, 3) and frames[0].dtype == np.uint8
    assert not np.array_equal(frames[0], frames[1])  # things move
    ckpt = tmp_path / "tiny.pt"
    save_checkpoint(ckpt, tiny_model(seed=5), TINY)
    logs = []
    rows = run_benchmark(BenchConfig(sizes=((64, 64),), engines=("torch",), repeats=1, frames=1, warmup=0,
                                     recompute=False, threads=1), weights=ckpt, log=logs.append)
    assert len(rows) == 1 and rows[0].processes == 1 and not rows[0].error
    r = rows[0]
    assert r.fps == pytest.approx(1000.0 / r.e2e_ms)
    assert r.gflops_per_frame > 0 and r.gflops_per_s > 0
    assert "64x64" in format_table(rows)
    # the CLI: bad engine names and sizes are one-line errors
    assert main(["bench", "model", "--engines", "torch,tensorflow"]) == 2
    assert "unknown tensorflow" in capsys.readouterr().err
    assert main(["bench", "model", "--sizes", "640by384"]) == 2
    assert "WIDTHxHEIGHT" in capsys.readouterr().err
    csv_path = tmp_path / "bench.csv"
    assert main(["bench", "model", "--sizes", "64x64", "--engines", "torch", "--repeats", "1", "--frames", "1",
                 "--warmup", "0", "--no-recompute", "--threads", "1", "--weights", str(ckpt),
                 "--csv", str(csv_path)]) == 0
    printed = capsys.readouterr().out
    assert "backbone" in printed and "fps" in printed
    rows_csv = list(csv.DictReader(csv_path.open()))
    assert len(rows_csv) == 1 and rows_csv[0]["engine"] == "torch" and float(rows_csv[0]["fps"]) > 0


def test_bench_decodes_with_the_tuned_thresholds_and_counts_gflop_at_the_input_scale(tmp_path):
    # A model whose class prior makes every location score ~0.5 detects plenty; the same weights with per-class
    # thresholds above 1 stored with them (as a packaged model stores its tuned thresholds) must detect nothing
    # in the benchmark, as `mttjdt track` would.
    import dataclasses

    from mttjdt.bench.model import BenchConfig, _prepare, run_worker

    cfg = dataclasses.replace(TINY, cls_prior=0.5)
    model = tiny_model(seed=3, cfg=cfg)
    plain, tuned = tmp_path / "plain.pt", tmp_path / "tuned.pt"
    save_checkpoint(plain, model, cfg)
    save_checkpoint(tuned, model, cfg, extra={"postprocess": {"class_score_thresholds": [1.01] * 10}})
    spec = {"hw": [64, 96], "engine": "torch", "pipeline": "cache", "threads": 1, "frames": 1, "warmup": 0,
            "seed": 0, "objects": 5, "onnx_dir": None, "data": None}
    assert run_worker({**spec, "weights": str(plain)})["detections"] > 0
    assert run_worker({**spec, "weights": str(tuned)})["detections"] == 0
    # --input-scale: 64x64 and 128x128 are both multiples of the size divisor (32), so every level's cells, and
    # so the convolution FLOPs, grow exactly 4x at scale 2
    base = BenchConfig(sizes=((64, 64),), engines=("torch",))
    _, _, g1 = _prepare(base, plain, tmp_path / "w1", None, lambda m: None)
    path2, _, g2 = _prepare(dataclasses.replace(base, input_scale=2.0), tuned, tmp_path / "w2", None, lambda m: None)
    assert g2[(64, 64)][0] == pytest.approx(4 * g1[(64, 64)][0], rel=1e-9)
    assert g2[(64, 64)][1] == pytest.approx(4 * g1[(64, 64)][1], rel=1e-9)
    from mttjdt.model.checkpoint_file import read_checkpoint

    stored = read_checkpoint(path2)
    assert stored["model_config"]["input_scale"] == 2.0
    assert stored["extra"]["postprocess"]["class_score_thresholds"] == [1.01] * 10  # the tuned settings travel
    with pytest.raises(ValueError, match="input_scale"):
        BenchConfig(input_scale=9.0)
    from mttjdt.cli import main

    assert main(["bench", "model", "--input-scale", "9"]) == 2  # one line, no traceback

"""The engine/precision choice: decided from faked capability sets, explicit choices win, the first line says it,
and a kernel-restricted process really chooses fp32."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from mttjdt.precision import (
    Capabilities,
    EngineChoice,
    PrecisionConfig,
    cached_probe,
    choose_engine,
    choose_torch,
    detect_capabilities,
    int8_safe_on,
)
from mttjdt.errors import InputError

# capability sets of the CPUs and GPUs the project meets (flags as /proc/cpuinfo names them)
SAPPHIRE_RAPIDS = Capabilities(frozenset({"avx2", "fma", "avx512f", "avx512_vnni", "avx512_bf16", "amx_bf16",
                                          "amx_int8", "amx_tile", "avx_vnni"}), aten_isa="AVX512")
ZEN4 = Capabilities(frozenset({"avx2", "fma", "avx512f", "avx512_vnni", "avx512_bf16"}), aten_isa="AVX512")
EPYC_AVX2 = Capabilities(frozenset({"avx2", "fma"}), aten_isa="AVX2")
SKYLAKE_X = Capabilities(frozenset({"avx2", "fma", "avx512f"}), aten_isa="AVX512")
AMX_RESTRICTED = Capabilities(SAPPHIRE_RAPIDS.cpu_flags, aten_isa="AVX2", onednn_max_isa="AVX2")
CUDA_BF16 = Capabilities(EPYC_AVX2.cpu_flags, aten_isa="AVX2", cuda=True, cuda_bf16=True)
CUDA_NO_BF16 = Capabilities(EPYC_AVX2.cpu_flags, aten_isa="AVX2", cuda=True, cuda_bf16=False)


@pytest.mark.parametrize("caps, precision, reason", [
    (SAPPHIRE_RAPIDS, "bf16", "AMX: native bf16"),
    (EPYC_AVX2, "fp32", "AVX2: no native bf16"),
    (SKYLAKE_X, "fp32", "AVX-512: no native bf16"),
    (ZEN4, "fp32", "AVX-512 BF16 without AMX, not probed"),
])
def test_auto_on_each_cpu_kind(caps, precision, reason):
    c = choose_engine("torch", "auto", caps=caps)
    assert (c.engine, c.precision, c.reason, c.requested) == ("torch", precision, reason, "auto")


def test_the_line_names_the_choice_and_the_reason():
    c = choose_engine("torch", "auto", caps=EPYC_AVX2)
    assert c.line() == "engine: torch fp32 (AVX2: no native bf16)"
    assert c.to_dict()["label"] == "torch fp32" and json.loads(json.dumps(c.to_dict()))["precision"] == "fp32"


def test_cuda_takes_bf16_only_where_the_gpu_has_it():
    assert choose_engine("torch", caps=CUDA_BF16, device="cuda").precision == "bf16"
    c = choose_engine("torch", caps=CUDA_NO_BF16, device="cuda:1")
    assert c.precision == "fp32" and c.device == "cuda:1" and "CUDA" in c.reason
    assert choose_engine("torch", caps=CUDA_BF16, device="cuda", purpose="training").precision == "bf16"


def test_kernel_restrictions_count_as_the_cpu_they_emulate():
    assert not AMX_RESTRICTED.amx_bf16 and not AMX_RESTRICTED.avx512_bf16 and AMX_RESTRICTED.restricted()
    c = choose_engine("torch", caps=AMX_RESTRICTED)
    assert c.precision == "fp32" and c.reason.startswith("AVX2: no native bf16") and "restricted" in c.reason
    # oneDNN capped below AMX but at the bf16 level: AVX-512 BF16 without AMX (the probe decides)
    capped = Capabilities(SAPPHIRE_RAPIDS.cpu_flags, aten_isa="AVX512", onednn_max_isa="AVX512_CORE_BF16")
    assert capped.avx512_bf16 and not capped.amx_bf16
    # oneDNN capped at AVX-512 without bf16: no native bf16
    core = Capabilities(SAPPHIRE_RAPIDS.cpu_flags, aten_isa="AVX512", onednn_max_isa="avx512_core")
    assert choose_engine("torch", caps=core).precision == "fp32"
    # an unrestricted cap is no restriction
    assert Capabilities(SAPPHIRE_RAPIDS.cpu_flags, aten_isa="AVX512", onednn_max_isa="ALL").amx_bf16
    assert not SAPPHIRE_RAPIDS.restricted() and not EPYC_AVX2.restricted()


def test_the_probe_decides_where_flags_cannot():
    fast = lambda: {"fp32_ms": 100.0, "bf16_ms": 50.0}  # noqa: E731
    slow = lambda: {"fp32_ms": 100.0, "bf16_ms": 95.0}  # noqa: E731
    c = choose_engine("torch", caps=ZEN4, probe=fast)
    assert c.precision == "bf16" and "probe 100 ms fp32, 50 ms bf16" in c.reason
    assert choose_engine("torch", caps=ZEN4, probe=slow).precision == "fp32"  # 1.05x < min_bf16_speedup 1.2
    assert choose_engine("torch", caps=ZEN4, probe=slow,
                         config=PrecisionConfig(min_bf16_speedup=1.0)).precision == "bf16"
    # where the flags are enough the probe is never run
    boom = lambda: (_ for _ in ()).throw(AssertionError("probe ran"))  # noqa: E731
    assert choose_engine("torch", caps=SAPPHIRE_RAPIDS, probe=boom).precision == "bf16"
    assert choose_engine("torch", caps=EPYC_AVX2, probe=boom).precision == "fp32"


def test_an_explicit_choice_always_wins():
    c = choose_engine("torch", "bf16", caps=EPYC_AVX2)
    assert (c.precision, c.requested) == ("bf16", "bf16") and c.reason.startswith("asked for")
    assert choose_engine("torch", "fp32", caps=SAPPHIRE_RAPIDS).precision == "fp32"
    assert choose_torch("fp32", caps=SAPPHIRE_RAPIDS).precision == "fp32"
    assert choose_torch("bf16", caps=EPYC_AVX2).precision == "bf16"
    int8 = {"quantization": {"reduce_range": False}}
    assert choose_engine("onnx", "fp32", caps=SAPPHIRE_RAPIDS, int8_variant=int8).precision == "fp32"
    assert choose_engine("onnx", "int8", caps=EPYC_AVX2, int8_variant=int8).precision == "int8"


def test_impossible_requests_are_clear_errors():
    with pytest.raises(InputError, match="not available on the torch engine"):
        choose_engine("torch", "int8", caps=SAPPHIRE_RAPIDS)
    with pytest.raises(InputError, match="not available on the onnx engine"):
        choose_engine("onnx", "bf16", caps=SAPPHIRE_RAPIDS)
    with pytest.raises(InputError, match="no 'int8' graphs"):
        choose_engine("onnx", "int8", caps=SAPPHIRE_RAPIDS)
    with pytest.raises(InputError, match="torch engine only"):
        choose_engine("onnx", "fp32", purpose="training", caps=SAPPHIRE_RAPIDS)
    with pytest.raises(InputError, match="precision"):
        choose_engine("torch", "fp16", caps=SAPPHIRE_RAPIDS)
    with pytest.raises(InputError, match="engine"):
        choose_engine("tensorrt", caps=SAPPHIRE_RAPIDS)


def test_onnx_auto_takes_int8_only_where_it_is_accurate():
    """8-bit int8 on a VNNI CPU (MOTA within 0.1 of fp32, measured); never where 8-bit weights saturate (AVX2
    without VNNI) or where 7-bit weights cost more than 0.5 MOTA points (measured 0.56)."""
    eight_bit = {"quantization": {"reduce_range": False}}
    seven_bit = {"quantization": {"reduce_range": True}}
    assert choose_engine("onnx", caps=SAPPHIRE_RAPIDS).precision == "fp32"  # no int8 graphs
    c = choose_engine("onnx", caps=SAPPHIRE_RAPIDS, int8_variant=eight_bit)
    assert c.line() == "engine: onnx int8 (AMX: static int8, VNNI, 8-bit weights)"
    assert choose_engine("onnx", caps=ZEN4, int8_variant=eight_bit).precision == "int8"  # VNNI without AMX
    c = choose_engine("onnx", caps=EPYC_AVX2, int8_variant=eight_bit)
    assert c.precision == "fp32" and "saturate" in c.reason
    for caps in (EPYC_AVX2, SAPPHIRE_RAPIDS):
        c = choose_engine("onnx", caps=caps, int8_variant=seven_bit)
        assert c.precision == "fp32" and "cost 0.56 MOTA points" in c.reason
    assert int8_safe_on(SAPPHIRE_RAPIDS, False) and not int8_safe_on(EPYC_AVX2, False)
    assert int8_safe_on(EPYC_AVX2, True)


def test_explicit_choices_that_run_badly_here_say_so():
    c = choose_engine("onnx", "int8", caps=EPYC_AVX2, int8_variant={"quantization": {"reduce_range": False}})
    assert c.precision == "int8" and "WARNING" in c.reason and "saturate" in c.reason
    assert choose_engine("onnx", "int8", caps=EPYC_AVX2,
                         int8_variant={"quantization": {"reduce_range": True}}).reason == "asked for"
    c = choose_engine("torch", "bf16", caps=EPYC_AVX2)
    assert c.precision == "bf16" and c.reason == "asked for; AVX2 emulates bf16 (6-8x slower than fp32 here)"
    assert choose_engine("torch", "bf16", caps=SAPPHIRE_RAPIDS).reason == "asked for"


def test_cached_probe_measures_once_per_key(tmp_path):
    calls = []

    def measure():
        calls.append(1)
        return {"fp32_ms": 10.0 * len(calls), "bf16_ms": 5.0}

    path = tmp_path / "probe.json"
    a = cached_probe({"cpu": "x", "model": 1}, measure, path)
    b = cached_probe({"model": 1, "cpu": "x"}, measure, path)  # same key, other order
    assert a == b == {"fp32_ms": 10.0, "bf16_ms": 5.0} and len(calls) == 1
    assert cached_probe({"cpu": "x", "model": 2}, measure, path)["fp32_ms"] == 20.0 and len(calls) == 2
    path.write_text("{not json")  # a broken cache is only a slower start
    assert cached_probe({"cpu": "x", "model": 1}, measure, path)["fp32_ms"] == 30.0
    assert json.loads(path.read_text())  # and is rewritten whole
    ro = tmp_path / "ro" / "probe.json"
    ro.parent.mkdir()
    os.chmod(ro.parent, 0o500)
    try:
        assert cached_probe({"k": 1}, measure, ro)["bf16_ms"] == 5.0  # unwritable cache: measured, not kept
    finally:
        os.chmod(ro.parent, 0o700)


def test_torch_probe_times_the_model_and_is_cached(tmp_path, monkeypatch):
    from mttjdt.model import ModelConfig, build_model

    monkeypatch.setenv("MTTJDT_CACHE_DIR", str(tmp_path))
    cfg = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)
    model = build_model(cfg)
    c = choose_torch("auto", model, cfg, caps=ZEN4, config=PrecisionConfig(probe_hw=(64, 64), probe_repeats=1))
    assert c.precision in ("fp32", "bf16") and "probe" in c.reason
    table = json.loads((tmp_path / "precision_probe.json").read_text())
    (entry,) = table.values()
    assert entry["result"]["fp32_ms"] > 0 and entry["result"]["bf16_ms"] > 0
    assert entry["key"]["hw"] == [64, 64]


def test_detect_capabilities_reads_this_machine():
    import torch

    caps = detect_capabilities()
    assert caps.aten_isa == str(torch.backends.cpu.get_cpu_capability())
    if sys.platform.startswith("linux"):
        assert caps.cpu_flags  # /proc/cpuinfo was read
    assert isinstance(choose_torch("auto"), EngineChoice)


def _restricted_env():
    env = dict(os.environ)
    env.update(ATEN_CPU_CAPABILITY="avx2", ONEDNN_MAX_CPU_ISA="AVX2")
    return env


def test_a_kernel_restricted_process_chooses_fp32():
    """Whatever this CPU is, restricting torch's and oneDNN's kernels to AVX2 makes ``auto`` choose fp32 (the
    AVX2-only kind, checked on the kind we may not have)."""
    code = ("from mttjdt.precision import choose_torch, detect_capabilities as d; c = choose_torch('auto'); "
            "print(c.precision, d().aten_isa)")
    out = subprocess.run([sys.executable, "-c", code], env=_restricted_env(), capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["fp32", "AVX2"]


def test_track_cli_prints_its_engine_first(tmp_path):
    """The first line of ``mttjdt track`` names the engine; under the AVX2 restriction ``auto`` is torch fp32, and
    an explicit --precision wins over it."""
    import cv2
    import numpy as np

    from mttjdt.model import ModelConfig, build_model, save_checkpoint

    cfg = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)
    ckpt = tmp_path / "m.pt"
    save_checkpoint(ckpt, build_model(cfg), cfg)
    clip = tmp_path / "clip"
    clip.mkdir()
    rng = np.random.default_rng(0)
    for t in range(1, 4):
        cv2.imwrite(str(clip / f"{t:07d}.png"), (rng.random((64, 96, 3)) * 255).astype(np.uint8))

    def first_line(*extra, env=None):
        r = subprocess.run([sys.executable, "-m", "mttjdt", "track", "--source", str(clip), "--weights", str(ckpt),
                            "--out", str(tmp_path / f"o{len(extra)}"), "--no-progress", "--overwrite", *extra],
                           env=env, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        return r.stdout.splitlines()[0]

    assert first_line(env=_restricted_env()) == "engine: torch fp32 (AVX2: no native bf16" + (
        "; kernels restricted by ONEDNN_MAX_CPU_ISA / ATEN_CPU_CAPABILITY)" if detect_capabilities().cpu_flags
        & {"amx_bf16", "avx512_bf16"} else ")")
    assert first_line("--precision", "bf16", env=_restricted_env()).startswith("engine: torch bf16 (asked for; ")
    assert first_line("--precision", "fp32") == "engine: torch fp32 (asked for)"
    manifest = json.loads((tmp_path / "o2" / "manifest.json").read_text())
    assert manifest["engine"]["label"] == "torch fp32"


def test_bench_default_engines_leave_emulated_bf16_out():
    from mttjdt.bench.model import DEFAULT_ENGINES, engines_for

    amx = choose_engine("torch", caps=SAPPHIRE_RAPIDS)
    avx2 = choose_engine("torch", caps=EPYC_AVX2)
    assert engines_for(None, amx) == (DEFAULT_ENGINES, "")  # openvino is installed with the model's dependencies
    engines, note = engines_for(None, avx2)
    assert engines == ("torch", "onnx", "onnx-int8", "openvino", "openvino-int8")
    assert "torch-bf16 and openvino-bf16 left out (AVX2: no native bf16)" in note
    # asked for by name it is timed anyway; "auto" is the engine `mttjdt track` would run
    assert engines_for(("torch-bf16",), avx2) == (("torch-bf16",), "")
    assert engines_for(("auto", "onnx"), avx2)[0] == ("torch-cl", "onnx")  # fp32 NHWC, as TorchBackend runs it
    assert engines_for(("auto", "torch-bf16"), amx)[0] == ("torch-bf16",)


def test_openvino_auto_takes_bf16_on_amx_int8_only_when_its_loss_bound_is_within_a_point_else_fp32():
    amx = choose_engine("openvino", caps=SAPPHIRE_RAPIDS)
    assert amx.label == "openvino bf16" and "AMX" in amx.reason
    assert choose_engine("openvino", caps=EPYC_AVX2).label == "openvino fp32"  # no int8 graphs
    q = {"quantization": {"reduce_range": False}}
    unmeasured = choose_engine("openvino", caps=EPYC_AVX2, int8_variant=q)
    assert unmeasured.label == "openvino fp32" and "never measured" in unmeasured.reason

    def rec(fp32, int8, se):
        return {**q, "accuracy": {"mota_fp32": fp32, "mota_int8": int8, "mota_loss_se": se, "split": "tune"}}

    # 0.6 points lost, error 0.2: bound 0.6 + 1.645 * 0.2 = 0.93 <= 1
    c = choose_engine("openvino", caps=EPYC_AVX2, int8_variant=rec(0.418, 0.412, 0.002))
    assert c.label == "openvino int8" and "0.6 +- 0.2 MOTA points on tune, at most 0.9" in c.reason
    # the same loss measured less precisely: 0.6 + 1.645 * 0.3 = 1.09 > 1
    c = choose_engine("openvino", caps=EPYC_AVX2, int8_variant=rec(0.418, 0.412, 0.003))
    assert c.label == "openvino fp32" and "at most 1.1 (> 1)" in c.reason
    # int8 better than fp32 by 0.5, error 0.8: bound -0.5 + 1.32 = 0.82
    assert choose_engine("openvino", caps=EPYC_AVX2, int8_variant=rec(0.418, 0.423, 0.008)).precision == "int8"
    # a loss above the point fails whatever its error
    c = choose_engine("openvino", caps=EPYC_AVX2, int8_variant=rec(0.418, 0.405, 0.0))
    assert c.label == "openvino fp32" and "1.3 +- 0.0" in c.reason
    # a record without an error (one sequence, or an export recorded before the error was) is not enough
    old = {**q, "accuracy": {"mota_fp32": 0.418, "mota_int8": 0.417, "split": "tune"}}
    c = choose_engine("openvino", caps=EPYC_AVX2, int8_variant=old)
    assert c.label == "openvino fp32" and "without an error over sequences" in c.reason
    one = rec(0.418, 0.417, None)  # one sequence: no jackknife
    assert choose_engine("openvino", caps=EPYC_AVX2, int8_variant=one).label == "openvino fp32"
    # an explicit choice always wins
    assert choose_engine("openvino", "int8", caps=EPYC_AVX2, int8_variant=old).label == "openvino int8"
    with pytest.raises(InputError, match="no 'int8' graphs"):
        choose_engine("openvino", "int8", caps=EPYC_AVX2)


def test_the_probe_times_both_precisions_in_channels_last(tmp_path, monkeypatch):
    """The probe compares like with like: TorchBackend runs fp32 in channels_last on a CPU too, so fp32 timed in
    NCHW would credit bf16 with the layout's gain (measured: 1.39x against NCHW, 1.13x like for like, for the fast
    model on the AVX-512 BF16 AMD)."""
    import torch

    from mttjdt.precision import torch_bf16_probe

    monkeypatch.setenv("MTTJDT_CACHE_DIR", str(tmp_path))
    seen = []

    class Toy(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.conv = torch.nn.Conv2d(3, 4, 3)

        def extract(self, x):
            seen.append((x.is_contiguous(memory_format=torch.channels_last), torch.is_autocast_enabled("cpu")))
            return self.conv(x)

        def head(self, a, b):
            return a

    probe = torch_bf16_probe(Toy(), None, ZEN4, PrecisionConfig(probe_hw=(32, 32), probe_repeats=1), model_id="toy")
    ms = probe()
    assert set(seen) == {(True, False), (True, True)}  # fp32 and bf16 autocast, both channels_last
    assert ms["fp32_ms"] > 0 and ms["bf16_ms"] > 0
    assert "channels_last" in (tmp_path / "precision_probe.json").read_text()  # the key names the layout

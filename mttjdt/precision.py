"""Which engine and precision run here: ``auto`` decided from the machine, an explicit choice always wins.

The project's CPUs come in two kinds under the same machine name (``docs``/ENVIRONMENT notes, measured): Intel with
AMX, where bf16 autocast runs the packaged model 3.5x faster than fp32, and AMD with AVX2 only, where bf16 is
emulated and 6-8x *slower* than fp32. A hard-coded precision is therefore wrong on one of them. This module

1. reads the machine's capabilities (:func:`detect_capabilities`): the CPU's flags (``amx_bf16``,
   ``avx512_bf16``, ``avx512_vnni`` / ``avx_vnni``, ``avx2``), torch's kernel level
   (``torch.backends.cpu.get_cpu_capability()``, which ``ATEN_CPU_CAPABILITY`` lowers) and oneDNN's ISA cap
   (``ONEDNN_MAX_CPU_ISA``), so that a kernel restriction counts as the CPU it emulates, and CUDA's bf16 support;
2. decides (:func:`choose_engine`): bf16 where it is native (CUDA with bf16, AMX), fp32 where it is emulated
   (AVX2 only, or AVX-512 without bf16), and, where the flags are not enough (``avx512_bf16`` without AMX: native
   bf16 dot products but no tile unit, so bf16 may or may not beat fp32), a short measured probe of the model
   itself, cached per machine and model (:func:`cached_probe`);
3. says what it chose and why in one line (:meth:`EngineChoice.line`), e.g.
   ``engine: torch fp32 (AVX2: no native bf16)``, which every command prints first and records in its outputs.

The ONNX Runtime engine runs fp32 or the static int8 graphs of ``mttjdt export --int8``; ``auto`` takes int8 where
the export has it, its weights cannot saturate this CPU's int8 kernels (:func:`int8_safe_on`) and it was measured
within 0.5 MOTA points of fp32 (:data:`INT8_MOTA_VS_FP32`): 8-bit weights on a VNNI CPU.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Literal

from mttjdt.errors import InputError

__all__ = [
    "Capabilities",
    "EngineChoice",
    "PrecisionConfig",
    "detect_capabilities",
    "choose_engine",
    "choose_torch",
    "int8_safe_on",
    "cached_probe",
    "torch_bf16_probe",
    "PRECISIONS",
]

Engine = Literal["torch", "onnx", "openvino"]
Precision = Literal["fp32", "bf16", "int8"]
#: What a user may ask for where a precision is chosen (``auto`` = decided here).
PRECISIONS = ("auto", "fp32", "bf16", "int8")

# oneDNN ISA caps (ONEDNN_MAX_CPU_ISA values, lower to higher) at or above which each feature is allowed.
_ONEDNN_ORDER = ("SSE41", "AVX", "AVX2", "AVX2_VNNI", "AVX2_VNNI_2", "AVX512_CORE", "AVX512_CORE_VNNI",
                 "AVX512_CORE_BF16", "AVX10_1_512", "AVX512_CORE_FP16", "AVX512_CORE_AMX", "AVX10_1_512_AMX",
                 "AVX512_CORE_AMX_FP16", "AVX10_1_512_AMX_FP16")
_ONEDNN_ALL = ("ALL", "DEFAULT", "")


def _onednn_allows(cap: str | None, feature: str) -> bool:
    """Whether oneDNN's ISA cap ``cap`` (None = unset) lets it use ``feature`` (a name of ``_ONEDNN_ORDER``)."""
    if cap is None or cap.upper() in _ONEDNN_ALL:
        return True
    cap = cap.upper()
    if cap not in _ONEDNN_ORDER:  # an unknown cap: trust it to mean what it says only if it names the feature
        return feature in cap
    return _ONEDNN_ORDER.index(cap) >= _ONEDNN_ORDER.index(feature)


@dataclass(frozen=True)
class Capabilities:
    """What this machine offers the engines (restrictions by environment variables applied).

    ``cpu_flags``: the CPU's feature flags as Linux names them (``/proc/cpuinfo``); ``aten_isa``: torch's CPU
    kernel level (``AVX2``, ``AVX512``, ``DEFAULT``, ...); ``onednn_max_isa``: oneDNN's ISA cap if one is set.
    """

    cpu_flags: frozenset[str] = frozenset()
    aten_isa: str = "DEFAULT"
    onednn_max_isa: str | None = None
    cuda: bool = False
    cuda_bf16: bool = False
    cpu_name: str = ""

    def _aten_avx512(self) -> bool:
        return self.aten_isa.upper() in ("AVX512", "AMX")

    @property
    def amx_bf16(self) -> bool:
        """AMX bf16 tiles usable by torch's kernels (oneDNN, ATen at the AVX-512 level)."""
        return ("amx_bf16" in self.cpu_flags and self._aten_avx512()
                and _onednn_allows(self.onednn_max_isa, "AVX512_CORE_AMX"))

    @property
    def avx512_bf16(self) -> bool:
        """AVX-512 bf16 dot products usable by torch's kernels."""
        return ("avx512_bf16" in self.cpu_flags and self._aten_avx512()
                and _onednn_allows(self.onednn_max_isa, "AVX512_CORE_BF16"))

    @property
    def vnni(self) -> bool:
        """int8 dot products without 16-bit intermediate sums (AVX-512 VNNI or AVX-VNNI); ONNX Runtime reads the
        CPU itself, so no environment variable restricts this."""
        return bool({"avx512_vnni", "avx_vnni", "amx_int8"} & self.cpu_flags)

    @property
    def kind(self) -> str:
        """A short name of the CPU kind for messages: ``AMX``, ``AVX-512 BF16``, ``AVX-512``, ``AVX2``, ..."""
        if self.amx_bf16:
            return "AMX"
        if self.avx512_bf16:
            return "AVX-512 BF16"
        if self._aten_avx512():
            return "AVX-512"
        isa = self.aten_isa.upper()
        if isa == "DEFAULT" and "avx2" in self.cpu_flags:
            return "AVX2"  # torch without vector kernels on this platform, but the CPU has AVX2
        return isa if isa != "DEFAULT" else (platform.machine() or "CPU")

    def restricted(self) -> bool:
        """Whether an environment variable lowered what the CPU itself could do."""
        flags_bf16 = bool({"amx_bf16", "avx512_bf16"} & self.cpu_flags)
        return flags_bf16 and not (self.amx_bf16 or self.avx512_bf16)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["cpu_flags"] = sorted(f for f in self.cpu_flags if f in _REPORTED_FLAGS)
        d["kind"] = self.kind
        return d


_REPORTED_FLAGS = ("avx2", "fma", "avx512f", "avx512_bf16", "avx512_vnni", "avx_vnni", "amx_bf16", "amx_int8",
                   "amx_tile")


def _read_cpuinfo(path: str = "/proc/cpuinfo") -> tuple[frozenset[str], str]:
    flags: set[str] = set()
    name = ""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                key = key.strip()
                if key == "flags" and not flags:
                    flags = set(value.split())
                elif key == "model name" and not name:
                    name = value.strip()
                if flags and name:
                    break
    except OSError:
        pass
    return frozenset(flags), name


def detect_capabilities(device: str = "cpu") -> Capabilities:
    """This machine's capabilities as the engines will see them (``device``: ``cpu`` or ``cuda[:N]``)."""
    import torch

    flags, name = _read_cpuinfo()
    if not flags:  # not Linux: torch's own cpuinfo (which ignores ONEDNN_MAX_CPU_ISA; the env check below applies)
        probe = {"amx_bf16": "_is_amx_tile_supported", "avx512_bf16": "_is_avx512_bf16_supported",
                 "avx512_vnni": "_is_vnni_supported", "avx2": "_is_avx2_supported"}
        flags = frozenset(k for k, fn in probe.items() if getattr(torch.cpu, fn, lambda: False)())
        name = platform.processor()
    cuda = device.startswith("cuda") and torch.cuda.is_available()
    cap = os.environ.get("ONEDNN_MAX_CPU_ISA") or os.environ.get("DNNL_MAX_CPU_ISA")
    return Capabilities(cpu_flags=flags, aten_isa=str(torch.backends.cpu.get_cpu_capability()),
                        onednn_max_isa=cap, cuda=cuda, cuda_bf16=bool(cuda and torch.cuda.is_bf16_supported()),
                        cpu_name=name)


@dataclass(frozen=True)
class EngineChoice:
    """The engine and precision that run, why, and what was asked for."""

    engine: Engine
    precision: Precision
    reason: str
    requested: str = "auto"
    device: str = "cpu"

    @property
    def label(self) -> str:
        """``torch fp32``, ``torch bf16``, ``onnx fp32``, ``onnx int8``."""
        return f"{self.engine} {self.precision}"

    @property
    def bf16(self) -> bool:
        return self.precision == "bf16"

    def line(self) -> str:
        """The line every run prints first: ``engine: torch fp32 (AVX2: no native bf16)``."""
        return f"engine: {self.label} ({self.reason})"

    def to_dict(self) -> dict:
        return asdict(self) | {"label": self.label}


@dataclass(frozen=True)
class PrecisionConfig:
    """How ``auto`` decides where the CPU's flags are not enough."""

    #: bf16 is taken on an ambiguous CPU (``avx512_bf16`` without AMX) only if the probe measures it this many
    #: times faster than fp32 (bf16 also costs a little accuracy: within 0.5 MOTA points on the packaged model).
    #: Raising it keeps fp32 unless bf16 wins clearly.
    min_bf16_speedup: float = 1.2
    #: Input size ``(H, W)`` of the probe's forward passes (the packaged model at 256x448 takes well under 1 s a
    #: pass in fp32 on 2 cores). Larger = closer to the real frame, slower probe.
    probe_hw: tuple[int, int] = (256, 448)
    #: Timed repeats per precision (after one warm-up); the fastest counts.
    probe_repeats: int = 3

    def __post_init__(self):
        if self.min_bf16_speedup <= 0 or self.probe_repeats < 1 or min(self.probe_hw) < 32:
            raise ValueError("min_bf16_speedup > 0, probe_repeats >= 1 and probe_hw >= 32 px are required")


#: Measured on the demo's held-out split with the packaged model (ONNX Runtime, AMX machine; the integer arithmetic
#: of 7-bit graphs is the same on every kind): fp32 MOTA 41.50, int8 with 8-bit weights 41.51, with 7-bit weights
#: 40.94. ``auto`` takes int8 only where it stays within 0.5 MOTA points of fp32: 8-bit graphs on a VNNI CPU.
INT8_MOTA_VS_FP32 = {8: 0.01, 7: -0.56}
#: The largest MOTA loss ``auto`` accepts for int8's speed.
INT8_MAX_MOTA_LOSS = 0.5


def int8_safe_on(caps: Capabilities, reduce_range: bool) -> bool:
    """Whether static int8 graphs run accurately here: with VNNI the products are summed in 32 bits; without it
    (AVX2) ONNX Runtime's U8S8 kernels add pairs of uint8 x int8 products in saturating 16 bits, which 8-bit
    weights can overflow (2 * 255 * 128 > 32767) and 7-bit weights (``reduce_range``) cannot (2 * 255 * 64 <=
    32767)."""
    return caps.vnni or reduce_range


def choose_engine(engine: str = "torch", precision: str = "auto", *, caps: Capabilities | None = None,
                  purpose: Literal["inference", "training"] = "inference", device: str = "cpu",
                  int8_variant: dict | None = None, probe: Callable[[], dict] | None = None,
                  config: PrecisionConfig = PrecisionConfig()) -> EngineChoice:
    """The engine and precision to run.

    ``engine``: ``torch`` or ``onnx`` (the ONNX Runtime engine runs an export; training is torch only).
    ``precision``: ``auto`` or an explicit ``fp32`` / ``bf16`` (torch) / ``int8`` (onnx), which always wins.
    ``caps``: the machine (default: :func:`detect_capabilities`). ``int8_variant``: the export's int8 record from
    ``model.json`` (None: the export has no int8 graphs). ``probe``: measures bf16 against fp32 where the flags
    cannot tell (returns ``{"fp32_ms": ..., "bf16_ms": ...}``; see :func:`torch_bf16_probe`); without one such a
    CPU runs fp32.
    """
    if engine not in ("torch", "onnx", "openvino"):
        raise InputError(f"engine: expected 'torch', 'onnx' or 'openvino', got {engine!r}")
    if precision not in PRECISIONS:
        raise InputError(f"precision: expected one of {list(PRECISIONS)}, got {precision!r}")
    if purpose == "training" and engine != "torch":
        raise InputError("training runs on the torch engine only")
    allowed = {"torch": ("fp32", "bf16"), "onnx": ("fp32", "int8"), "openvino": ("fp32", "bf16", "int8")}[engine]
    if precision != "auto":
        if precision not in allowed:
            raise InputError(f"precision {precision!r} is not available on the {engine} engine "
                             f"(it runs {' or '.join(allowed)})")
        if precision == "int8" and int8_variant is None:
            raise InputError("this export has no 'int8' graphs (make them with `mttjdt export --int8`)")
        reason = "asked for"
        if precision == "int8" and engine == "onnx":
            q = int8_variant.get("quantization", int8_variant)
            c = caps if caps is not None else detect_capabilities(device)
            if not int8_safe_on(c, bool(q.get("reduce_range", False))):
                reason += f"; WARNING: {c.kind} has no VNNI and these 8-bit weights can saturate its int8 kernels " \
                          "(export with --weight-bits 7)"
        elif precision == "bf16":
            c = caps if caps is not None else detect_capabilities(device)
            if not device.startswith("cuda") and not (c.amx_bf16 or c.avx512_bf16):
                reason += f"; {c.kind} emulates bf16 (6-8x slower than fp32 here)"
        return EngineChoice(engine, precision, reason, requested=precision, device=device)
    caps = caps if caps is not None else detect_capabilities(device)
    if engine == "openvino":
        return _choose_openvino(caps, int8_variant, device)
    if engine == "onnx":
        if int8_variant is None:
            return EngineChoice("onnx", "fp32", "the export has no int8 graphs", device=device)
        q = int8_variant.get("quantization", int8_variant)
        bits = 7 if q.get("reduce_range", False) else 8
        if not int8_safe_on(caps, bits == 7):
            return EngineChoice("onnx", "fp32", f"{caps.kind}: no VNNI, so 8-bit int8 weights would saturate",
                                device=device)
        loss = -INT8_MOTA_VS_FP32[bits]
        if loss > INT8_MAX_MOTA_LOSS:
            return EngineChoice("onnx", "fp32", f"{caps.kind}: {bits}-bit int8 weights cost {loss:.2f} MOTA points "
                                f"(> {INT8_MAX_MOTA_LOSS}); --precision int8 runs them", device=device)
        return EngineChoice("onnx", "int8", f"{caps.kind}: static int8, VNNI, {bits}-bit weights", device=device)
    if device.startswith("cuda"):
        if caps.cuda_bf16:
            return EngineChoice("torch", "bf16", "CUDA: native bf16", device=device)
        return EngineChoice("torch", "fp32", "CUDA: no bf16 support", device=device)
    if caps.amx_bf16:
        return EngineChoice("torch", "bf16", "AMX: native bf16", device=device)
    if caps.avx512_bf16:
        if probe is None:
            return EngineChoice("torch", "fp32", "AVX-512 BF16 without AMX, not probed", device=device)
        ms = probe()
        speedup = ms["fp32_ms"] / max(ms["bf16_ms"], 1e-9)
        verdict = "bf16" if speedup >= config.min_bf16_speedup else "fp32"
        return EngineChoice("torch", verdict, f"AVX-512 BF16 without AMX: probe {ms['fp32_ms']:.0f} ms fp32, "
                            f"{ms['bf16_ms']:.0f} ms bf16", device=device)
    why = "no native bf16" + ("; kernels restricted by ONEDNN_MAX_CPU_ISA / ATEN_CPU_CAPABILITY"
                              if caps.restricted() else "")
    return EngineChoice("torch", "fp32", f"{caps.kind}: {why}", device=device)


#: The largest MOTA loss against fp32, in points, that ``auto`` accepts for OpenVINO's int8 (issue 33: more than 1
#: point is never picked automatically). The loss is the export's own, measured and recorded in its model.json
#: (``variants.int8.accuracy``, :func:`mttjdt.deploy.accuracy.record_int8_accuracy`); an export without that record
#: runs fp32 under ``auto``.
OV_INT8_MAX_MOTA_LOSS = 1.0
#: How many standard errors above the measured loss its bound lies: ``auto`` takes int8 only where the recorded
#: loss plus this many of its jackknife errors over the split's sequences is within :data:`OV_INT8_MAX_MOTA_LOSS`
#: (1.645: a one-sided 95% bound). Why a bound and not the loss itself: on 60-frame sequences the loss moves by
#: -6 to +9 points from one sequence to the next, so a 3 x 60 tune split read -0.7 for an export that lost 2.1 on
#: the demo's held-out split (the AVX-512 BF16 AMD, docs/speed.md); 12 x 60 frames still leave an error of 0.35-0.8
#: points. Raising it picks int8 less often; 0 is the bare loss.
OV_INT8_LOSS_Z = 1.645


def int8_loss_bound(accuracy: dict) -> tuple[float, float, float]:
    """``(loss, error, bound)`` in MOTA points of an export's int8 accuracy record: fp32 minus int8, its jackknife
    error over sequences (NaN when the record has none) and ``loss + OV_INT8_LOSS_Z * error``, which ``auto``
    compares with :data:`OV_INT8_MAX_MOTA_LOSS` (a NaN bound never passes)."""
    loss = 100 * (float(accuracy["mota_fp32"]) - float(accuracy["mota_int8"]))  # the record holds fractions
    se = accuracy.get("mota_loss_se")
    se = math.nan if se is None else 100 * float(se)
    return loss, se, loss + OV_INT8_LOSS_Z * se


def _choose_openvino(caps: Capabilities, int8_variant: dict | None, device: str) -> EngineChoice:
    """``auto`` for the OpenVINO engine: bf16 where it is native (AMX: OpenVINO's own default there), the export's
    int8 graphs where the upper bound of their measured MOTA loss is within :data:`OV_INT8_MAX_MOTA_LOSS`
    (:data:`OV_INT8_LOSS_Z`), else fp32."""
    if caps.amx_bf16:
        return EngineChoice("openvino", "bf16", "AMX: native bf16 (OpenVINO's default there)", device=device)
    if int8_variant is None:
        return EngineChoice("openvino", "fp32", f"{caps.kind}: the export has no int8 graphs", device=device)
    acc = int8_variant.get("accuracy")
    if not acc:
        return EngineChoice("openvino", "fp32", f"{caps.kind}: the export's int8 accuracy was never measured "
                            "(--precision int8 runs it)", device=device)
    loss, se, bound = int8_loss_bound(acc)
    where = acc.get("split", "its tune split")
    if not math.isfinite(se):
        return EngineChoice("openvino", "fp32", f"{caps.kind}: int8 measured {loss:.1f} MOTA points on {where} "
                            "without an error over sequences (one sequence, or recorded before the error was): "
                            "record it again with `mttjdt export --int8 --accuracy-data` on a split of several "
                            "sequences", device=device)
    measured = f"int8 costs {loss:.1f} +- {se:.1f} MOTA points on {where}, at most {bound:.1f}"
    if bound > OV_INT8_MAX_MOTA_LOSS:
        return EngineChoice("openvino", "fp32", f"{caps.kind}: {measured} (> {OV_INT8_MAX_MOTA_LOSS:g})",
                            device=device)
    return EngineChoice("openvino", "int8", f"{caps.kind}: {measured} (<= {OV_INT8_MAX_MOTA_LOSS:g})",
                        device=device)


def _cache_file() -> Path:
    root = os.environ.get("MTTJDT_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "mttjdt")
    return Path(root) / "precision_probe.json"


def cached_probe(key: dict, measure: Callable[[], dict], path: Path | None = None) -> dict:
    """``measure()``'s result for ``key`` (machine + model + settings), measured once and kept in a JSON file
    (``$MTTJDT_CACHE_DIR`` or ``~/.cache/mttjdt``). A cache that cannot be read or written is only a slower
    start."""
    from mttjdt.fileio import atomic_write_text

    path = path or _cache_file()
    digest = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:16]
    try:
        table = json.loads(path.read_text())
    except (OSError, ValueError):
        table = {}
    if digest in table:
        return table[digest]["result"]
    result = measure()
    table[digest] = {"key": key, "result": result, "measured_at": time.strftime("%Y-%m-%dT%H:%M:%S")}
    try:
        atomic_write_text(path, json.dumps(table, indent=1, sort_keys=True))
    except OSError:
        pass
    return result


def torch_bf16_probe(model, model_cfg, caps: Capabilities, config: PrecisionConfig = PrecisionConfig(),
                     model_id: str = "") -> Callable[[], dict]:
    """A probe for :func:`choose_engine`: the model's forward pass (backbone + head) timed in fp32 and in bf16
    autocast at ``config.probe_hw``, both channels_last (the layout :class:`~mttjdt.infer.stream.TorchBackend`
    runs either precision in on a CPU), cached per machine, torch version, threads and model."""
    import torch

    def measure() -> dict:
        m = model.eval()
        x = torch.zeros(1, 3, *config.probe_hw)
        out = {}
        mm = m.to(memory_format=torch.channels_last)
        xx = x.contiguous(memory_format=torch.channels_last)
        for name, bf16 in (("fp32", False), ("bf16", True)):
            times = []
            with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                for i in range(config.probe_repeats + 1):
                    t0 = time.perf_counter()
                    f = mm.extract(xx)
                    mm.head(f, f)
                    if i:
                        times.append(time.perf_counter() - t0)
            out[f"{name}_ms"] = 1000 * min(times)
        m.to(memory_format=torch.contiguous_format)
        return out

    from mttjdt.config import to_dict

    key = {"cpu": caps.cpu_name, "caps": caps.to_dict(), "torch": torch.__version__,
           "threads": torch.get_num_threads(), "model": model_id or to_dict(model_cfg),
           "hw": list(config.probe_hw), "repeats": config.probe_repeats, "layout": "channels_last"}
    return lambda: cached_probe(key, measure)


def choose_torch(precision: str = "auto", model=None, model_cfg=None, *, device: str = "cpu",
                 purpose: Literal["inference", "training"] = "inference", caps: Capabilities | None = None,
                 config: PrecisionConfig = PrecisionConfig(), model_id: str = "") -> EngineChoice:
    """:func:`choose_engine` for the torch engine with this machine's capabilities and, where the flags cannot
    tell, the cached probe of ``model`` (without a model such a CPU runs fp32)."""
    if precision not in PRECISIONS:
        raise InputError(f"precision: expected one of {list(PRECISIONS)}, got {precision!r}")
    if precision != "auto":
        return choose_engine("torch", precision, purpose=purpose, device=device, caps=caps, config=config)
    caps = caps if caps is not None else detect_capabilities(device)
    probe = None
    if model is not None and caps.avx512_bf16 and not caps.amx_bf16 and not device.startswith("cuda"):
        probe = torch_bf16_probe(model, model_cfg, caps, config, model_id)
    return choose_engine("torch", "auto", caps=caps, purpose=purpose, device=device, probe=probe, config=config)

"""Where a frame's network time goes: per-layer wall time and FLOPs of the streaming model (`mttjdt bench layers`).

The streaming pipeline runs, per frame, ``extract`` on the new frame (backbone + FPN; the previous frame's features
come from the cache) and ``head`` on the pair. This module times exactly that, in the engine asked for (torch fp32,
channels_last, or bf16 autocast, the backbone's BatchNorms folded as :class:`mttjdt.infer.stream.TorchBackend` runs
it), with forward hooks on every leaf module. Each leaf's time is charged to a **unit**:

- backbone: ``stem`` (7x7 conv, norm, ReLU, max-pool) and each BasicBlock ``layerS.B`` (with its shortcut);
- FPN: ``lateral`` and ``output`` convs per level ``P3..P5``;
- head (shared over levels, charged per level): ``fusion``, ``cls_tower``, ``reg_tower``, ``outputs`` (the four
  prediction convs and the level's scale).

Work outside any module (concatenations, the top-down upsampling and add, the exp of the distances, flattening) is
reported as ``other`` per part: the frame's total minus the units. FLOPs count 2 per multiply-add of the
convolutions (norms and activations are not counted). Hooks add a few microseconds a call (~80 calls a frame),
within the run-to-run spread of the totals.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

__all__ = ["LayerRow", "LayerProfileConfig", "profile_layers", "format_layer_table", "ENGINES"]

#: Engines the layer profile runs: torch fp32, fp32 channels_last, bf16 autocast (channels_last, as TorchBackend).
ENGINES = ("torch", "torch-cl", "torch-bf16")


@dataclass(frozen=True)
class LayerProfileConfig:
    """What to profile."""

    #: Frame size (width, height) before the model's input scale; the network sees it resized and padded.
    frame_wh: tuple[int, int] = (960, 540)
    #: One of :data:`ENGINES`.
    engine: str = "torch"
    #: Timed frames (the median per unit is reported). More frames = steadier medians.
    frames: int = 10
    #: Untimed frames first (allocator and oneDNN kernel caches warm up).
    warmup: int = 3
    #: Torch threads (None = leave torch's setting).
    threads: int | None = None

    def __post_init__(self):
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {self.engine!r}")
        if self.frames < 1 or self.warmup < 0:
            raise ValueError("frames must be >= 1 and warmup >= 0")
        if len(self.frame_wh) != 2 or min(self.frame_wh) < 1:
            raise ValueError(f"frame_wh must be (width, height) >= 1, got {self.frame_wh}")


@dataclass(frozen=True)
class LayerRow:
    """One unit's median time a frame."""

    part: str  # backbone, fpn, head
    unit: str  # e.g. layer2.0, output P3, fusion P3, other
    ms: float  # median wall time a frame
    gflop: float  # convolution GFLOPs a frame (0 for "other")
    share: float  # of the frame's network time (extract + head)

    @property
    def gflops_per_s(self) -> float:
        return self.gflop / (self.ms / 1e3) if self.ms > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "gflops_per_s": self.gflops_per_s}


def _unit_of(path: str, level_of_hw: dict[tuple[int, int], int], out_hw: tuple[int, int]) -> tuple[str, str]:
    """(part, unit) of a leaf module's dotted path (head units by the level their output's size says)."""
    parts = path.split(".")
    if parts[0] == "backbone":
        if parts[1].startswith("layer"):
            return "backbone", f"{parts[1]}.{parts[2]}"
        return "backbone", "stem"
    if parts[0] == "fpn":
        return "fpn", f"{parts[1]} P{level_of_hw[out_hw]}"
    if parts[0] == "head":
        name = parts[1]
        if name.endswith("_out") or name == "scales":
            name = "outputs"
        return "head", f"{name} P{level_of_hw.get(out_hw, '?')}"
    return parts[0], path


def _conv_flops(module, out) -> float:
    from torch import nn

    if not isinstance(module, nn.Conv2d):
        return 0.0
    kh, kw = module.kernel_size
    return 2.0 * out.numel() * (module.in_channels // module.groups) * kh * kw


def profile_layers(model, model_cfg, cfg: LayerProfileConfig = LayerProfileConfig(), image_rgb: np.ndarray | None = None) -> list[LayerRow]:
    """Median per-unit time a frame of the streaming network (see the module docstring); rows in execution order
    per part, each part's ``other`` last, then a ``total`` row per part and one for the frame (``part="frame"``).

    ``model``: an MTTJDT network (not modified: a folded copy runs). ``image_rgb``: the frame to run (H, W, 3) uint8
    at ``cfg.frame_wh`` (default: mid-grey noise; the network's time does not depend on the content).
    """
    import torch

    from mttjdt.model import preprocess_frame
    from mttjdt.model.fusion import fold_batchnorm

    w, h = cfg.frame_wh
    if image_rgb is None:
        image_rgb = np.random.default_rng(0).integers(96, 160, size=(h, w, 3), dtype=np.uint8)
    if image_rgb.shape != (h, w, 3):
        raise ValueError(f"profile_layers: image must be ({h}, {w}, 3) for frame_wh {cfg.frame_wh}, got {image_rgb.shape}")
    if cfg.threads:
        torch.set_num_threads(int(cfg.threads))
    net = fold_batchnorm(model)[0].eval()
    x, _ = preprocess_frame(image_rgb, model_cfg)
    cl = cfg.engine in ("torch-cl", "torch-bf16")
    if cl:
        net = net.to(memory_format=torch.channels_last)
        x = x.contiguous(memory_format=torch.channels_last)
    ctx = (lambda: torch.autocast("cpu", dtype=torch.bfloat16)) if cfg.engine == "torch-bf16" else contextlib.nullcontext
    hp, wp = x.shape[-2:]
    level_of_hw = {(-(-hp // (2**lvl)), -(-wp // (2**lvl))): lvl for lvl in model_cfg.fpn_levels}

    frame: dict[tuple[str, str], list[float]] = {}
    flops: dict[tuple[str, str], float] = {}
    order: list[tuple[str, str]] = []
    starts: dict[int, float] = {}
    handles = []

    def pre(mod, _inp):
        starts[id(mod)] = time.perf_counter()

    def post_for(path):
        def post(mod, _inp, out):
            dt = time.perf_counter() - starts.pop(id(mod))
            key = _unit_of(path, level_of_hw, tuple(out.shape[-2:]))
            if key not in frame:
                frame[key] = [0.0]
                order.append(key)
            frame[key][-1] += dt
            if not counting_done:
                flops[key] = flops.get(key, 0.0) + _conv_flops(mod, out)
        return post

    for path, mod in net.named_modules():
        if path and not list(mod.children()):
            handles.append(mod.register_forward_pre_hook(pre))
            handles.append(mod.register_forward_hook(post_for(path)))

    per_frame: list[dict[tuple[str, str], float]] = []
    part_totals: list[dict[str, float]] = []
    counting_done = False
    feats_prev = None
    try:
        with torch.inference_mode(), ctx():
            for i in range(cfg.warmup + cfg.frames):
                for v in frame.values():
                    v[-1] = 0.0
                t0 = time.perf_counter()
                feats = net.extract(x)
                t1 = time.perf_counter()
                net.head(feats if feats_prev is None else feats_prev, feats)
                t2 = time.perf_counter()
                feats_prev = feats
                counting_done = True
                if i >= cfg.warmup:
                    per_frame.append({k: v[-1] for k, v in frame.items()})
                    part_totals.append({"extract": t1 - t0, "head": t2 - t1})
    finally:
        for hd in handles:
            hd.remove()

    med = {k: float(np.median([f.get(k, 0.0) for f in per_frame])) * 1e3 for k in order}
    ext = float(np.median([p["extract"] for p in part_totals])) * 1e3
    head = float(np.median([p["head"] for p in part_totals])) * 1e3
    total = ext + head
    rows: list[LayerRow] = []
    def units_ms(*parts: str) -> float:
        return sum(med[k] for k in order if k[0] in parts)

    # what no module accounts for: extract - (backbone + fpn units) is the FPN's top-down upsampling and adds,
    # head - head units the concatenations, exp and flattening
    other = {"backbone": None, "fpn": max(0.0, ext - units_ms("backbone", "fpn")), "head": max(0.0, head - units_ms("head"))}
    for part in ("backbone", "fpn", "head"):
        rows += [LayerRow(part, k[1], med[k], flops.get(k, 0.0) / 1e9, med[k] / total) for k in order if k[0] == part]
        if other[part] is not None:
            rows.append(LayerRow(part, "other", other[part], 0.0, other[part] / total))
    for part in ("backbone", "fpn", "head"):
        sel = [r for r in rows if r.part == part]
        rows.append(LayerRow(part, "total", sum(r.ms for r in sel), sum(r.gflop for r in sel),
                             sum(r.ms for r in sel) / total))
    rows.append(LayerRow("frame", "total", total, sum(r.gflop for r in rows if r.unit != "total"), 1.0))
    return rows


def format_layer_table(rows: list[LayerRow], title: str = "") -> str:
    """A fixed-width table of :func:`profile_layers` rows."""
    lines = [title] if title else []
    lines.append(f"{'part':<9} {'unit':<16} {'ms':>8} {'GFLOP':>7} {'GFLOP/s':>8} {'share':>6}")
    lines.append("-" * 59)
    for r in rows:
        if r.unit == "total":
            lines.append("-" * 59) if r.part == "frame" else None
        lines.append(f"{r.part:<9} {r.unit:<16} {r.ms:8.2f} {r.gflop:7.2f} {r.gflops_per_s:8.1f} {100 * r.share:5.1f}%")
    return "\n".join(lines)

"""ONNX export: the per-frame half and the pair half of the network as two graphs, so Memory Sharing survives.

An export folder holds::

    backbone.onnx   image (1, 3, H, W) normalised float32 -> FPN levels p3, p4, p5 (1, C, H/s, W/s)
    head.onnx       prev_p3..prev_p5, cur_p3..cur_p5 -> cls_logits (1, L, 10), id_logits (1, L, 1),
                    reg (1, L, 8) pixel distances, ctr (1, L, 1)            (raw maps only; decoding stays in numpy)
    model.json      strides, classes, input normalisation, the ModelConfig, opset, tensor names, file hashes and
                    the torch-vs-ONNX Runtime check made at export time
    backbone.int8.onnx, head.int8.onnx   (optional, ``mttjdt export --int8``: static int8 QDQ, see
                    :mod:`mttjdt.deploy.quantize`)

H and W are dynamic (any multiple of ``size_divisor``); the batch is 1 (one frame at a time, the streaming case).
``model.json`` is written last, so a folder with a ``model.json`` is a complete export. Every file is written
atomically.
"""

from __future__ import annotations

import contextlib
import copy
import datetime as _dt
import hashlib
import io
import logging
import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mttjdt.config import from_dict, to_dict
from mttjdt.errors import InputError
from mttjdt.fileio import atomic_write_bytes, atomic_write_text

__all__ = [
    "ExportConfig",
    "ExportManifest",
    "MANIFEST_NAME",
    "MANIFEST_FORMAT",
    "MANIFEST_VERSION",
    "HEAD_OUTPUTS",
    "export_model",
    "export_checkpoint",
    "read_manifest",
    "write_manifest",
    "sha256_file",
    "level_names",
]

MANIFEST_NAME = "model.json"
MANIFEST_FORMAT = "mttjdt-onnx"
MANIFEST_VERSION = 1
#: Names of the head graph's outputs, in graph order (the keys of ``MTTJDT.head``'s dict).
HEAD_OUTPUTS = ("cls_logits", "id_logits", "reg", "ctr")
#: Name of the backbone graph's input.
IMAGE_INPUT = "image"
#: File names of each precision variant's two graphs.
VARIANT_FILES = {
    "fp32": {"backbone": "backbone.onnx", "head": "head.onnx"},
    "int8": {"backbone": "backbone.int8.onnx", "head": "head.int8.onnx"},
}


@dataclass(frozen=True)
class ExportConfig:
    """How the two ONNX graphs are produced."""

    #: ONNX opset of the graphs (the dynamo exporter's well-supported range; 18 is what was verified here).
    opset: int = 18
    #: Input size (H, W) traced for the export; any multiple of ``size_divisor`` works (shapes stay dynamic).
    #: Small keeps the export fast; it does not limit the sizes the graphs accept.
    trace_hw: tuple[int, int] = (256, 320)
    #: Largest image side (pixels, after padding) the dynamic H and W admit. Raising it only widens the export's
    #: shape constraint; it costs nothing at run time.
    max_side: int = 8192
    #: After export, run torch and ONNX Runtime on random inputs of this size (H, W) and record the largest
    #: differences in model.json; None skips the check.
    verify_hw: tuple[int, int] | None = (256, 320)
    #: The check fails (InputError) when ``|ort - torch| > verify_atol + verify_rtol * |torch|`` anywhere.
    #: Raw maps of fp32 graphs agree to ~1e-5; ``reg`` is in pixels, hence the relative part.
    verify_atol: float = 1e-4
    verify_rtol: float = 1e-5
    #: Seed of the random verification inputs.
    verify_seed: int = 0

    def __post_init__(self):
        if self.opset < 17:
            raise ValueError(f"opset must be >= 17 (GroupNorm/LayerNorm exports), got {self.opset}")
        if len(self.trace_hw) != 2 or min(self.trace_hw) < 1:
            raise ValueError(f"trace_hw must be (H, W) > 0, got {self.trace_hw}")
        if self.verify_hw is not None and (len(self.verify_hw) != 2 or min(self.verify_hw) < 1):
            raise ValueError(f"verify_hw must be (H, W) > 0 or None, got {self.verify_hw}")
        if self.max_side < max(self.trace_hw):
            raise ValueError("max_side must be at least the traced size")
        if self.verify_atol < 0 or self.verify_rtol < 0:
            raise ValueError("verify_atol and verify_rtol must be >= 0")


@dataclass(frozen=True)
class ExportManifest:
    """``model.json`` read back: what an ONNX engine needs to run the graphs like the torch model."""

    root: Path
    data: dict[str, Any]

    @property
    def model_config(self):
        """The :class:`~mttjdt.model.config.ModelConfig` the graphs came from."""
        from mttjdt.model.config import ModelConfig

        return from_dict(ModelConfig, self.data["model_config"], where=f"{self.root / MANIFEST_NAME}: model_config.")

    @property
    def postprocess(self) -> dict[str, Any]:
        """PostprocessConfig fields tuned with the model (empty for exports of untuned checkpoints)."""
        return dict(self.data.get("postprocess") or {})

    @property
    def variants(self) -> dict[str, dict[str, Any]]:
        """Precision variant name ("fp32", "int8") -> {"backbone": {...}, "head": {...}} file records."""
        return self.data["variants"]

    def graph_path(self, precision: str, part: str) -> Path:
        """Path of the ``part`` ("backbone" | "head") graph of variant ``precision``."""
        if precision not in self.variants:
            raise InputError(
                f"this export has no {precision!r} graphs (has {sorted(self.variants)}); "
                + ("re-export with `mttjdt export --int8 --calib-data DIR`" if precision == "int8" else ""),
                self.root,
            )
        return self.root / self.variants[precision][part]["file"]

    @property
    def backbone_outputs(self) -> list[str]:
        return list(self.data["backbone"]["outputs"])

    @property
    def head_inputs(self) -> list[str]:
        return list(self.data["head"]["inputs"])

    @property
    def head_outputs(self) -> list[str]:
        return list(self.data["head"]["outputs"])


def level_names(fpn_levels: tuple[int, ...]) -> list[str]:
    """Output names of the backbone graph: ``p3``, ``p4``, ... per FPN level."""
    return [f"p{lvl}" for lvl in fpn_levels]


def sha256_file(path: str | Path) -> str:
    """Hex SHA-256 of a file (streamed)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _wrappers(model):
    import torch

    n_levels = len(model.cfg.fpn_levels)

    class BackboneGraph(torch.nn.Module):
        """image -> FPN levels (the per-frame half, cached while tracking)."""

        def __init__(self, net):
            super().__init__()
            self.net = net

        def forward(self, image):
            return tuple(self.net.extract(image))

    class HeadGraph(torch.nn.Module):
        """(levels of t-1, levels of t) -> raw maps (the pair half)."""

        def __init__(self, net):
            super().__init__()
            self.net = net

        def forward(self, feats_prev, feats_cur):
            raw = self.net.head(tuple(feats_prev), tuple(feats_cur))
            return tuple(raw[k] for k in HEAD_OUTPUTS)

    return BackboneGraph(model), HeadGraph(model), n_levels


def _export_graphs(model, export_cfg: ExportConfig) -> tuple[bytes, bytes, dict[str, Any]]:
    """Trace both halves with dynamic H, W; returns (backbone bytes, head bytes, tensor-name record)."""
    import torch
    from torch.export import Dim

    cfg = model.cfg
    d = cfg.size_divisor
    th, tw = (-(-v // d) * d for v in export_cfg.trace_hw)  # round the traced size up to the divisor
    backbone, head, _ = _wrappers(model)
    names = level_names(cfg.fpn_levels)
    gen = torch.Generator().manual_seed(export_cfg.verify_seed)
    # Two *different* example frames: the exporter de-duplicates aliased example inputs, and a head traced with
    # prev is cur silently reads one input twice.
    x_prev = torch.randn(1, 3, th, tw, generator=gen)
    x_cur = torch.randn(1, 3, th, tw, generator=gen)
    hs = Dim("h", min=1, max=max(1, export_cfg.max_side // d))
    ws = Dim("w", min=1, max=max(1, export_cfg.max_side // d))
    with torch.no_grad():
        f_prev = tuple(t.clone() for t in model.extract(x_prev))
        f_cur = tuple(t.clone() for t in model.extract(x_cur))
    level_shapes = [{2: (d // s) * hs, 3: (d // s) * ws} for s in cfg.strides]
    head_inputs = [f"prev_{n}" for n in names] + [f"cur_{n}" for n in names]
    # the exporter prints its progress to stdout, warns about axis renaming and logs that torchvision (not used
    # here) is missing: keep all of it out of the CLI's output
    reg_log = logging.getLogger("torch.onnx._internal.exporter._registration")
    old_level = reg_log.level
    reg_log.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            prog_b = torch.onnx.export(
                backbone, (x_prev,), dynamo=True, opset_version=export_cfg.opset, external_data=False,
                input_names=[IMAGE_INPUT], output_names=names, verbose=False,
                dynamic_shapes={"image": {2: d * hs, 3: d * ws}},
            )
            prog_h = torch.onnx.export(
                head, (f_prev, f_cur), dynamo=True, opset_version=export_cfg.opset, external_data=False,
                input_names=head_inputs, output_names=list(HEAD_OUTPUTS), verbose=False,
                dynamic_shapes={"feats_prev": tuple(level_shapes), "feats_cur": tuple(level_shapes)},
            )
    finally:
        reg_log.setLevel(old_level)
    io_names = {
        "backbone": {"inputs": [IMAGE_INPUT], "outputs": names},
        "head": {"inputs": head_inputs, "outputs": list(HEAD_OUTPUTS)},
    }
    return prog_b.model_proto.SerializeToString(), prog_h.model_proto.SerializeToString(), io_names


def _verify(model, out_dir: Path, export_cfg: ExportConfig, io_names: dict[str, Any]) -> dict[str, Any]:
    """torch vs ONNX Runtime (CPU) on random frames of ``verify_hw``; InputError if outside tolerance."""
    import onnxruntime as ort
    import torch

    cfg = model.cfg
    d = cfg.size_divisor
    h, w = (-(-v // d) * d for v in export_cfg.verify_hw)
    gen = torch.Generator().manual_seed(export_cfg.verify_seed + 1)
    x_prev = torch.randn(1, 3, h, w, generator=gen)
    x_cur = torch.randn(1, 3, h, w, generator=gen)
    with torch.no_grad():
        fp, fc = model.extract(x_prev), model.extract(x_cur)
        ref = {k: v.numpy() for k, v in model.head(fp, fc).items()}
    so = ort.SessionOptions()
    so.log_severity_level = 3
    sb = ort.InferenceSession(str(out_dir / VARIANT_FILES["fp32"]["backbone"]), so, providers=["CPUExecutionProvider"])
    sh = ort.InferenceSession(str(out_dir / VARIANT_FILES["fp32"]["head"]), so, providers=["CPUExecutionProvider"])
    of_prev = sb.run(None, {IMAGE_INPUT: x_prev.numpy()})
    of_cur = sb.run(None, {IMAGE_INPUT: x_cur.numpy()})
    diffs = {f"backbone.{n}": float(np.max(np.abs(a - b.numpy()))) for n, a, b in
             zip(io_names["backbone"]["outputs"], of_cur, fc)}
    feeds = dict(zip(io_names["head"]["inputs"], list(of_prev) + list(of_cur)))
    outs = dict(zip(io_names["head"]["outputs"], sh.run(None, feeds)))
    bad = []
    for k, r in ref.items():
        o = outs[k]
        diffs[f"head.{k}"] = float(np.max(np.abs(o - r)))
        excess = np.abs(o - r) - (export_cfg.verify_atol + export_cfg.verify_rtol * np.abs(r))
        if np.any(excess > 0):
            bad.append(f"{k} (max |diff| {diffs[f'head.{k}']:.3g})")
    if bad:
        raise InputError(f"ONNX Runtime disagrees with torch after export: {', '.join(bad)}", out_dir)
    return {"hw": [h, w], "max_abs_diff": diffs, "atol": export_cfg.verify_atol, "rtol": export_cfg.verify_rtol}


def _class_record(num_classes: int) -> dict[str, Any]:
    from mttjdt.data.categories import CATEGORY_NAMES

    # model class k is VisDrone category k + 1 (see mttjdt.data.categories)
    cats = list(range(1, num_classes + 1))
    return {
        "model_class_to_category": cats,
        "names": [CATEGORY_NAMES[c] if c < len(CATEGORY_NAMES) else f"class{c}" for c in cats],
    }


def export_model(
    model,
    out_dir: str | Path,
    export_cfg: ExportConfig | None = None,
    source: dict[str, Any] | None = None,
    postprocess: dict[str, Any] | None = None,
) -> ExportManifest:
    """Export ``model`` (an :class:`~mttjdt.model.MTTJDT`) as ``backbone.onnx`` + ``head.onnx`` + ``model.json``.

    ``source`` is recorded in model.json (e.g. the checkpoint's path and hash); ``postprocess``, the settings
    tuned with the model (a checkpoint's ``extra["postprocess"]``, e.g. per-class thresholds), too, so the ONNX
    engine decodes as the torch one does. Existing int8 graphs in
    ``out_dir`` are dropped from the manifest (they belong to the old weights). Returns the manifest.
    """
    import onnx
    import torch

    export_cfg = export_cfg or ExportConfig()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    model = copy.deepcopy(model).eval().float().to("cpu")  # the caller's model stays where and as it was
    cfg = model.cfg
    b_bytes, h_bytes, io_names = _export_graphs(model, export_cfg)
    files = VARIANT_FILES["fp32"]
    atomic_write_bytes(out_dir / files["backbone"], b_bytes)
    atomic_write_bytes(out_dir / files["head"], h_bytes)
    verification = _verify(model, out_dir, export_cfg, io_names) if export_cfg.verify_hw is not None else None
    data = {
        "format": MANIFEST_FORMAT,
        "version": MANIFEST_VERSION,
        "opset": export_cfg.opset,
        "model_config": to_dict(cfg),
        "strides": list(cfg.strides),
        "fpn_levels": list(cfg.fpn_levels),
        "size_divisor": cfg.size_divisor,
        "classes": _class_record(cfg.num_classes),
        "input": {
            "name": IMAGE_INPUT,
            "layout": "NCHW, batch 1",
            "dtype": "float32",
            "color": "RGB",
            "normalisation": "(pixel - pixel_mean) / pixel_std, pixels on the 0..255 scale",
            "pixel_mean": list(cfg.pixel_mean),
            "pixel_std": list(cfg.pixel_std),
            "padding": "bottom and right to a multiple of size_divisor, zeros after normalisation",
        },
        "backbone": io_names["backbone"],
        "head": io_names["head"],
        "raw_outputs": {
            "cls_logits": "(1, L, num_classes) class logits",
            "id_logits": "(1, L, 1) ID-verification logit",
            "reg": "(1, L, 8) pixel distances l, t, r, b of the t-1 box then of the t box",
            "ctr": "(1, L, 1) quality logit: centre-ness (BM) or IoU (iou_quality); used only when the model trains it",
            "locations": "level by level (strides order), row-major y then x; point = (j*s + s//2, i*s + s//2)",
        },
        "variants": {"fp32": {part: {"file": name, "sha256": sha256_file(out_dir / name)} for part, name in files.items()}},
        "export": to_dict(export_cfg),
        "verification": verification,
        "source": source or {},
        "postprocess": dict(postprocess or {}),
        "versions": {"torch": torch.__version__, "onnx": onnx.__version__},
        "created_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    return write_manifest(out_dir, data)


def export_checkpoint(
    weights: str | Path, out_dir: str | Path, export_cfg: ExportConfig | None = None
) -> ExportManifest:
    """Load a checkpoint written by ``save_checkpoint`` and export it (its path and SHA-256 go into model.json)."""
    from mttjdt.model import load_checkpoint
    from mttjdt.model.zoo import resolve_weights

    weights = resolve_weights(weights)  # a path, or a packaged model's name (hash-checked)
    model, _, extra = load_checkpoint(weights)
    return export_model(model, out_dir, export_cfg,
                        source={"checkpoint": str(weights.resolve()), "checkpoint_sha256": sha256_file(weights)},
                        postprocess=extra.get("postprocess"))


def write_manifest(out_dir: str | Path, data: dict[str, Any]) -> ExportManifest:
    """Write ``model.json`` atomically and return it read back."""
    out_dir = Path(out_dir)
    atomic_write_text(out_dir / MANIFEST_NAME, json.dumps(data, indent=2, sort_keys=False) + "\n")
    return ExportManifest(out_dir, data)


def read_manifest(model_dir: str | Path, check_hashes: bool = True) -> ExportManifest:
    """Read and validate ``model_dir/model.json``; ``check_hashes`` compares every graph file's SHA-256.

    InputError for a missing folder or manifest, a foreign or newer format, a missing graph or a hash mismatch
    (a graph replaced after export).
    """
    model_dir = Path(model_dir)
    path = model_dir / MANIFEST_NAME
    if not model_dir.is_dir():
        raise InputError("no such export folder (write one with `mttjdt export --weights CKPT --out DIR`)", model_dir)
    if not path.is_file():
        raise InputError(f"not an ONNX export folder: no {MANIFEST_NAME} (write one with `mttjdt export`)", model_dir)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"unreadable manifest: {exc}", path) from None
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        raise InputError(f"not an mttjdt ONNX manifest (format {data.get('format') if isinstance(data, dict) else None!r})", path)
    if data.get("version") != MANIFEST_VERSION:
        raise InputError(f"manifest version {data.get('version')} is not supported (expected {MANIFEST_VERSION})", path)
    for key in ("model_config", "variants", "backbone", "head"):
        if key not in data:
            raise InputError(f"manifest lacks {key!r}", path)
    manifest = ExportManifest(model_dir, data)
    manifest.model_config  # validates the config (InputError naming the field)
    for variant, parts in manifest.variants.items():
        for part in ("backbone", "head"):
            rec = parts.get(part)
            if not rec or "file" not in rec:
                raise InputError(f"manifest variant {variant!r} lacks its {part} graph", path)
            f = model_dir / rec["file"]
            if not f.is_file():
                raise InputError(f"{variant} {part} graph missing (listed in {MANIFEST_NAME})", f)
            if check_hashes and rec.get("sha256") and sha256_file(f) != rec["sha256"]:
                raise InputError(f"{variant} {part} graph does not match the hash in {MANIFEST_NAME} "
                                 "(replaced after export? re-export)", f)
    return manifest

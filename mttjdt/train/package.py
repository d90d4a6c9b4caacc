"""Packaging a trained checkpoint as a shipped model: float16 weights + a model card (``mttjdt.model.zoo``).

The packaged file is a plain model checkpoint (no optimizer or training state) whose floating-point tensors are
stored as float16 (half the bytes; loading casts them back to the model's float32), written atomically beside its
card ``<name>.json``. The card records the SHA-256 of the written file, which every load checks.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

from mttjdt.errors import InputError
from mttjdt.fileio import atomic_write_bytes, atomic_write_text

__all__ = ["package_model", "MAX_PACKAGED_BYTES"]

#: Packaged weights stay within this size (the repository's limit for a shipped weights file).
MAX_PACKAGED_BYTES = 25 * 1024 * 1024


def package_model(checkpoint: str | Path, name: str, card: dict[str, Any] | None = None,
                  out_dir: str | Path | None = None, default: bool = False,
                  postprocess: dict[str, Any] | None = None, input_scale: float | None = None) -> dict[str, Any]:
    """Write ``out_dir/<name>.pt`` (fp16) and ``out_dir/<name>.json`` from ``checkpoint``; return the card.

    ``card``: extra card fields (training, scores, ...); ``name``, ``file``, ``sha256``, ``default``,
    ``architecture``, ``model_config``, ``postprocess``, ``size_bytes`` and ``dtype`` are filled in here.
    ``postprocess``: PostprocessConfig fields tuned for the model (e.g. ``class_score_thresholds``), stored in
    the packaged checkpoint (so every engine decodes with them) and the card; default: the checkpoint's own.
    ``input_scale``: the packaged model's ``ModelConfig.input_scale`` (default: the checkpoint's).
    With ``default`` the other cards in ``out_dir`` lose their ``default`` flag.
    """
    import torch

    from mttjdt.config import to_dict
    from mttjdt.model.checkpoint_file import CHECKPOINT_FORMAT, CHECKPOINT_VERSION, read_checkpoint
    from mttjdt.model.zoo import WEIGHTS_DIR, sha256_file

    if not name or not name.replace("-", "").replace("_", "").replace(".", "").isalnum():
        raise InputError(f"model name {name!r}: use letters, digits, '-', '_' and '.' only")
    out = Path(out_dir) if out_dir is not None else WEIGHTS_DIR
    obj = read_checkpoint(checkpoint)
    from mttjdt.config import from_dict
    from mttjdt.model.config import ModelConfig

    model_cfg = from_dict(ModelConfig, obj["model_config"], where="model_config.")
    if input_scale is not None:
        model_cfg = from_dict(ModelConfig, {**to_dict(model_cfg), "input_scale": float(input_scale)},
                              where="--input-scale: ")
    sd = {k: (v.half() if v.is_floating_point() else v) for k, v in obj["state_dict"].items()}
    extra = obj.get("extra", {})
    if postprocess is None:
        postprocess = dict(extra.get("postprocess") or {})
    from mttjdt.model import postprocess_config_for

    postprocess_config_for(model_cfg, tuned=postprocess)  # validates the fields before anything is written
    slim = {
        "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "model_config": to_dict(model_cfg),
        "state_dict": sd,
        "extra": {"packaged_as": name, "step": extra.get("step"), "ema": extra.get("ema", False),
                  "postprocess": postprocess},
    }
    buf = io.BytesIO()
    torch.save(slim, buf)
    data = buf.getvalue()
    if len(data) > MAX_PACKAGED_BYTES:
        raise InputError(f"packaged weights would be {len(data) / 2**20:.1f} MiB, over the "
                         f"{MAX_PACKAGED_BYTES / 2**20:.0f} MiB limit: choose a narrower model")
    out.mkdir(parents=True, exist_ok=True)
    pt = out / f"{name}.pt"
    atomic_write_bytes(pt, data)
    n_params = sum(int(v.numel()) for v in sd.values() if v.is_floating_point())
    full = {
        **(card or {}),
        "name": name,
        "file": pt.name,
        "sha256": sha256_file(pt),
        "size_bytes": len(data),
        "dtype": "float16",
        "default": bool(default),
        "architecture": (f"ResNet-18 (width {model_cfg.backbone_width}) + FPN P{model_cfg.fpn_levels[0]}-"
                         f"P{model_cfg.fpn_levels[-1]} ({model_cfg.fpn_channels} ch) + FCOSx paired head "
                         f"({model_cfg.head_convs} convs per tower); {n_params:,} parameters"
                         + (f"; frames resized x{model_cfg.input_scale:g} before the network"
                            if model_cfg.input_scale != 1.0 else "")),
        "model_config": to_dict(model_cfg),
        "postprocess": postprocess,
    }
    if default:
        for other in out.glob("*.json"):
            if other.name == f"{name}.json":
                continue
            c = json.loads(other.read_text())
            if c.get("default"):
                c["default"] = False
                atomic_write_text(other, json.dumps(c, indent=2) + "\n")
    atomic_write_text(out / f"{name}.json", json.dumps(full, indent=2, default=float) + "\n")
    return full

"""Rebuilding a model from its checkpoint file (:mod:`mttjdt.model.checkpoint_file` reads and writes the file)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from mttjdt.config import from_dict, to_dict
from mttjdt.errors import InputError
from mttjdt.model.checkpoint_file import read_checkpoint
from mttjdt.model.config import INFERENCE_ONLY_FIELDS, ModelConfig

__all__ = ["load_checkpoint", "with_inference_fields_of"]


def load_checkpoint(
    path: str | Path, expected_config: ModelConfig | None = None
) -> tuple[torch.nn.Module, ModelConfig, dict[str, Any]]:
    """Rebuild the model of a checkpoint: ``(model in eval mode, its ModelConfig, extra)``.

    ``path``: a checkpoint file or a packaged model's name (``mttjdt models``; hash-checked).
    ``expected_config``: if given and different, InputError naming the differing fields (the inference-only
    fields, :data:`~mttjdt.model.config.INFERENCE_ONLY_FIELDS`, may differ: the weights fit any value). A state
    dict that does not fit the stored architecture is an InputError listing missing/unexpected/mis-shaped keys.
    """
    from mttjdt.model.detector import build_model
    from mttjdt.model.zoo import resolve_weights

    path = resolve_weights(path)
    obj = read_checkpoint(path)
    try:
        cfg = from_dict(ModelConfig, obj["model_config"], where="model_config.")
    except (InputError, ValueError, TypeError) as exc:
        raise InputError(f"checkpoint of another architecture or version: {exc}", path) from None
    if expected_config is not None:
        a, b = to_dict(cfg), to_dict(expected_config)
        diff = [f"{k}: checkpoint {a[k]!r} vs expected {b[k]!r}" for k in a
                if a[k] != b.get(k) and k not in INFERENCE_ONLY_FIELDS]
        if diff:
            same = ", ".join(f"model.{k}={a[k]!r}" for k in a if a[k] != b.get(k) and k not in INFERENCE_ONLY_FIELDS)
            raise InputError(f"checkpoint has another model config: {'; '.join(diff)} (to start from it, use the "
                             f"checkpoint's: {same})", path)
    model = build_model(cfg)
    own = model.state_dict()
    sd = obj["state_dict"]
    missing = sorted(set(own) - set(sd))
    unexpected = sorted(set(sd) - set(own))
    wrong = sorted(k for k in set(own) & set(sd) if tuple(own[k].shape) != tuple(sd[k].shape))
    if missing or unexpected or wrong:
        raise InputError(
            "checkpoint weights do not fit its architecture: "
            f"missing {missing[:5]}, unexpected {unexpected[:5]}, wrong shapes {wrong[:5]}",
            path,
        )
    model.load_state_dict(sd, strict=True)
    model.eval()
    return model, cfg, obj.get("extra", {})


def with_inference_fields_of(model_cfg: ModelConfig, path: str | Path, keep=()) -> ModelConfig:
    """``model_cfg`` with the inference-only fields (:data:`~mttjdt.model.config.INFERENCE_ONLY_FIELDS`, e.g.
    ``input_scale``) of the checkpoint at ``path`` (or a packaged model's name), except the fields named in
    ``keep``: how a fine-tuning run inherits its parent's input scale. Other fields are not touched (a mismatch
    there is :func:`load_checkpoint`'s error)."""
    obj = read_checkpoint(path)
    stored = obj.get("model_config") or {}
    take = {k: stored[k] for k in INFERENCE_ONLY_FIELDS if k in stored and k not in set(keep)}
    if not take:
        return model_cfg
    base = to_dict(model_cfg)
    base.update(take)
    return from_dict(ModelConfig, base, where=f"{path}: model_config.")

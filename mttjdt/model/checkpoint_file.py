"""The checkpoint file: one file with the architecture (``ModelConfig``), the weights and free-form extras.

File format (``torch.save`` of a dict, loaded with ``weights_only=True``): ``format`` = "mttjdt-checkpoint",
``version``, ``model_config`` (plain dict), ``state_dict``, ``extra`` (tensors and plain Python values only, e.g. the
training state of :mod:`mttjdt.train.state`). Writes are atomic.

This module reads and writes the file and builds no model, so that the backbone (which can start from a
checkpoint's backbone tensors) and the model builder both sit above it; :mod:`mttjdt.model.checkpoint` rebuilds a
model from a file.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import torch

from mttjdt.config import to_dict
from mttjdt.errors import InputError
from mttjdt.fileio import atomic_write_bytes
from mttjdt.model.config import ModelConfig

__all__ = ["save_checkpoint", "read_checkpoint", "CHECKPOINT_FORMAT", "CHECKPOINT_VERSION"]

CHECKPOINT_FORMAT = "mttjdt-checkpoint"
CHECKPOINT_VERSION = 1


def _unwrap(model: torch.nn.Module) -> torch.nn.Module:
    return model.module if hasattr(model, "module") and isinstance(model.module, torch.nn.Module) else model


def save_checkpoint(path: str | Path, model: torch.nn.Module, model_cfg: ModelConfig, extra: dict[str, Any] | None = None) -> None:
    """Write ``model``'s weights, its config and ``extra`` to ``path`` atomically (a DDP wrapper is unwrapped)."""
    state = {k: v.detach().cpu() for k, v in _unwrap(model).state_dict().items()}
    obj = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "model_config": to_dict(model_cfg),
        "state_dict": state,
        "extra": extra or {},
    }
    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(path, buf.getvalue())


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The raw checkpoint dict, validated; InputError for a missing, corrupt or foreign file.

    ``path`` may also name a packaged model (``mttjdt models``; an existing path wins); a packaged file's SHA-256
    is checked against its card (:func:`mttjdt.model.zoo.resolve_weights`).
    """
    from mttjdt.model.zoo import resolve_weights

    path = resolve_weights(path)
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001
        raise InputError(f"corrupt or unreadable checkpoint ({type(exc).__name__}: {str(exc)[:200]})", path) from None
    if not isinstance(obj, dict) or obj.get("format") != CHECKPOINT_FORMAT:
        raise InputError("not an mttjdt checkpoint (written by `mttjdt train` / save_checkpoint)", path)
    if obj.get("version") != CHECKPOINT_VERSION:
        raise InputError(f"checkpoint version {obj.get('version')} is not supported (expected {CHECKPOINT_VERSION})", path)
    return obj

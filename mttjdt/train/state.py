"""Training-state checkpoints: a model checkpoint (``mttjdt.model.save_checkpoint``) whose ``extra`` holds
everything ``--resume`` needs to continue exactly: the train config, step, data position (epoch, batch within
epoch), accumulated training time, optimizer state, torch RNG state and the loss history.

Such a file also loads with ``mttjdt.model.load_checkpoint`` for tracking.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from mttjdt.errors import InputError
from mttjdt.model.checkpoint_file import read_checkpoint, save_checkpoint
from mttjdt.model.config import ModelConfig

__all__ = ["save_training_state", "load_training_state", "TRAINING_STATE_KEY"]

TRAINING_STATE_KEY = "training_state"


def save_training_state(path: str | Path, model: torch.nn.Module, model_cfg: ModelConfig, state: dict[str, Any],
                        extra: dict[str, Any] | None = None) -> None:
    """Atomically write model + training ``state`` (plain values and tensors only)."""
    payload = dict(extra or {})
    payload[TRAINING_STATE_KEY] = state
    save_checkpoint(path, model, model_cfg, payload)


def load_training_state(path: str | Path) -> tuple[dict[str, Any], dict[str, torch.Tensor], dict[str, Any]]:
    """``(training state, model state dict, model config dict)``; InputError if ``path`` has no training state."""
    obj = read_checkpoint(path)
    state = obj.get("extra", {}).get(TRAINING_STATE_KEY)
    if not isinstance(state, dict):
        raise InputError("checkpoint has no training state to resume from (a final model file?)", path)
    return state, obj["state_dict"], obj["model_config"]

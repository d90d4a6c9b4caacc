"""Weight-space interpolation between a fine-tuned model and the model it started from (WiSE-FT: Wortsman et al.,
"Robust fine-tuning of zero-shot models", CVPR 2022).

``theta = mix * theta_fine_tuned + (1 - mix) * theta_start`` for every floating-point tensor of the state dict,
BatchNorm running statistics included; integer buffers (``num_batches_tracked``) are the fine-tuned model's. Both
models must share one architecture (the inference-only fields may differ; the fine-tuned model's are kept).
``mix = 1`` is the fine-tuned model and ``0`` the starting one. A fine-tune started from a trained model stays in
its basin, where the straight line between the two ends holds models at least as good as the worse end and often
better than both (the paper's finding, measured for this project's demo in ``docs/finetune/``).
"""

from __future__ import annotations

from pathlib import Path

import torch

from mttjdt.errors import InputError

__all__ = ["interpolate_state", "interpolate_checkpoint"]


def interpolate_state(fine_tuned: dict[str, torch.Tensor], start: dict[str, torch.Tensor],
                      mix: float) -> dict[str, torch.Tensor]:
    """``mix * fine_tuned + (1 - mix) * start``, tensor by tensor, in float32 then each fine-tuned tensor's dtype;
    ``mix`` in [0, 1]. Keys or shapes that differ are a ValueError naming them."""
    if not 0.0 <= mix <= 1.0:
        raise ValueError(f"mix must lie in [0, 1], got {mix}")
    if fine_tuned.keys() != start.keys():
        odd = sorted(set(fine_tuned) ^ set(start))
        raise ValueError(f"the two state dicts have different keys: {odd[:5]}")
    out = {}
    for k, a in fine_tuned.items():
        b = start[k]
        if a.shape != b.shape:
            raise ValueError(f"{k}: shape {tuple(a.shape)} (fine-tuned) vs {tuple(b.shape)} (start)")
        if a.is_floating_point():
            out[k] = torch.lerp(b.float(), a.float(), float(mix)).to(a.dtype)
        else:
            out[k] = a.clone()
    return out


def interpolate_checkpoint(fine_tuned: str | Path, start: str | Path, mix: float,
                           out: str | Path | None = None) -> Path:
    """Write the interpolation of two checkpoints (files or packaged names) to ``out`` (default: over
    ``fine_tuned``, atomically) with the fine-tuned checkpoint's config and extra, plus ``extra["interpolated"]``
    (``mix`` and ``start``); returns the path written. A fine-tuned checkpoint already interpolated is an
    InputError (interpolating twice would move it again)."""
    from mttjdt.model import load_checkpoint, save_checkpoint

    model, cfg, extra = load_checkpoint(fine_tuned)
    if "interpolated" in extra:
        raise InputError(f"already interpolated (mix {extra['interpolated']['mix']}) with "
                         f"{extra['interpolated']['start']}", fine_tuned)
    start_model, _, _ = load_checkpoint(start, expected_config=cfg)
    try:
        mixed = interpolate_state(model.state_dict(), start_model.state_dict(), mix)
    except ValueError as exc:
        raise InputError(str(exc), fine_tuned) from None
    model.load_state_dict(mixed, strict=True)
    path = Path(out if out is not None else fine_tuned)
    save_checkpoint(path, model, cfg, {**extra, "interpolated": {"mix": float(mix), "start": str(start)}})
    return path

"""An exponential moving average of a model's weights (Polyak averaging), used for evaluation and export.

``ema = d * ema + (1 - d) * weights`` after every optimizer step, with a warm-up on the decay
``d = min(decay, (1 + n) / (10 + n))`` (n = updates so far) so the average is not dominated by the random
initialisation in a short run. Floating-point buffers (BatchNorm running statistics) are averaged the same way;
integer buffers (``num_batches_tracked``) are copied. The average lives on the model's device in float32 and is
part of the training state, so ``--resume`` continues it exactly.
"""

from __future__ import annotations

import torch

__all__ = ["ModelEMA", "ema_decay_at"]


def ema_decay_at(decay: float, updates: int) -> float:
    """The decay used for update number ``updates`` (0-based): ``min(decay, (1 + n) / (10 + n))``."""
    return min(float(decay), (1.0 + updates) / (10.0 + updates))


class ModelEMA:
    """Running average of ``model.state_dict()``; ``decay`` in (0, 1). Raising ``decay`` averages over more steps
    (smoother, but slower to follow the weights: about ``1 / (1 - decay)`` steps)."""

    def __init__(self, model: torch.nn.Module, decay: float):
        if not 0.0 < decay < 1.0:
            raise ValueError(f"EMA decay must lie in (0, 1), got {decay}")
        self.decay = float(decay)
        self.updates = 0
        self.state = {k: v.detach().clone().float() if v.is_floating_point() else v.detach().clone()
                      for k, v in model.state_dict().items()}

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        d = ema_decay_at(self.decay, self.updates)
        for k, v in model.state_dict().items():
            avg = self.state[k]
            if avg.is_floating_point():
                avg.mul_(d).add_(v.detach().float(), alpha=1.0 - d)
            else:
                avg.copy_(v)
        self.updates += 1

    def state_dict(self) -> dict:
        """What the training state stores: the averaged tensors (on the CPU) and the update count."""
        return {"updates": self.updates, "weights": {k: v.detach().cpu() for k, v in self.state.items()}}

    def load_state_dict(self, sd: dict) -> None:
        missing = set(self.state) - set(sd["weights"])
        if missing:
            raise ValueError(f"EMA state lacks {sorted(missing)[:5]}")
        for k, v in sd["weights"].items():
            self.state[k].copy_(v)
        self.updates = int(sd["updates"])

    def copy_to(self, model: torch.nn.Module) -> None:
        """Load the averaged weights into ``model`` (cast to each parameter's own dtype)."""
        own = model.state_dict()
        model.load_state_dict({k: v.to(own[k].dtype) for k, v in self.state.items()}, strict=True)

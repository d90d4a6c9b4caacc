"""Training settings: ``TrainConfig`` (every field named and documented), the named configs (``cpu``, ``paper``),
the learning-rate schedule as a pure function of the step (``lr_at``, ``progress``), and reading a config from a
name, a file or a run's saved dict (``load_train_config``, ``train_config_from_dict``). The loop that uses them is
:mod:`mttjdt.train.loop`.

Named configs (``named_config``):

- ``"paper"`` - Sec. IV-C: Adam at lr 5e-5, 50 epochs, step decays (x ``step_gamma``, not stated in the paper) after
  epochs 10/20/30/40, batch 1, pairs up to 3 frames apart, the paper's augmentations, FCOS-sized head. Meant for
  an ImageNet-initialised backbone (``--backbone-weights``) and a GPU.
- ``"cpu"`` - what learns from scratch on 2 CPU cores in minutes: AdamW lr 1e-3, linear warm-up, cosine decay over
  a time budget (``time_budget_s``) or a step budget, precision auto (bf16 where native), batches of random
  384 x 384 crops, the ResNet-18 at half width (``backbone_width=32``: 1.7x the steps per second of the standard width, and better
  held-out AP50 within a 5-minute budget: car 0.14 vs 0.08), a 96-channel head with 2 convs per tower, crops centred
  on an object chosen with weight 1/share of its class (docs/model-study.md). Half width
  cannot load ImageNet weights: with ``--backbone-weights`` set ``model.backbone_width=64``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from mttjdt.data.pairs import AugmentConfig, PairConfig
from mttjdt.errors import InputError
from mttjdt.losses.multi import LossConfig
from mttjdt.model.config import ModelConfig

__all__ = ["TrainConfig", "NAMED_CONFIGS", "named_config", "load_train_config", "train_config_from_dict", "lr_at",
           "progress"]


#: The values of ``TrainConfig.freeze`` (what each fixes: ``mttjdt.train.freeze``).
FREEZE_MODES: tuple[str, ...] = ("none", "batchnorm", "backbone")


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on (saved in every checkpoint)."""

    #: Name of the preset this config came from (informational).
    name: str = "cpu"
    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    pairs: PairConfig = field(default_factory=PairConfig)
    #: "adamw" (CPU config), "adam" (paper), or "sgd" (momentum ``momentum``).
    optimizer: Literal["adamw", "adam", "sgd"] = "adamw"
    #: Peak learning rate (after warm-up). Paper: 5e-5 (pretrained backbone); from scratch ~1e-3 learns.
    lr: float = 1e-3
    #: Decoupled weight decay (AdamW) or L2 (Adam/SGD); norms and biases are excluded.
    weight_decay: float = 0.05
    momentum: float = 0.9
    #: "cosine" over the budget, "step" (x step_gamma at step_milestones epochs), or "constant".
    schedule: Literal["cosine", "step", "constant"] = "cosine"
    #: Linear warm-up steps from ``warmup_start_factor * lr``. More = gentler start.
    warmup_steps: int = 100
    warmup_start_factor: float = 0.01
    #: Cosine ends at ``lr * min_lr_ratio``.
    min_lr_ratio: float = 0.02
    #: Step schedule: epochs after which the rate is multiplied by ``step_gamma``.
    step_milestones: tuple[int, ...] = ()
    step_gamma: float = 0.1
    #: Budgets (0 = unused; the first one reached ends training, at least one must be set).
    epochs: int = 0
    max_steps: int = 0
    time_budget_s: float = 0.0
    #: Pairs per step per process.
    batch_size: int = 4
    #: Precision of the forward pass: "auto" (bf16 autocast where bf16 is native -- AMX: 2.3-2.5x faster a step,
    #: a CUDA GPU with bf16 -- else fp32: on an AVX2-only CPU bf16 is emulated and ~20x slower a step; see
    #: mttjdt.precision), "bf16" or "fp32" (an explicit choice always wins). Losses are computed in float32.
    precision: Literal["auto", "fp32", "bf16"] = "auto"
    #: Model and input images in channels_last memory format. Off by default: on the CPU it made training about 30x
    #: slower; on a GPU it lets bf16 convolutions use NHWC tensor-core kernels without layout conversions.
    channels_last: bool = False
    #: Backpropagate through the backbone for frame t-1 too (True), or extract t-1 without gradients as the
    #: streaming cache does (False: about a third cheaper per step; the head still learns from both frames).
    prev_frame_grad: bool = True
    #: Clip the gradient norm (0 = off).
    grad_clip_norm: float = 10.0
    #: Exponential moving average of the weights (``mttjdt.train.ema``): 0 = off; else the decay per step, about
    #: ``1 / (1 - ema_decay)`` steps averaged (0.999: the last ~1,000). With it on, ``model.pt`` holds the averaged
    #: weights (what evaluation, tracking and export use) and ``model_raw.pt`` the optimizer's own.
    ema_decay: float = 0.0
    #: Write RUN_DIR/last.pt every this many steps (and at the end).
    checkpoint_every: int = 100
    #: Record the loss terms every this many steps.
    log_every: int = 10
    seed: int = 0
    #: DataLoader worker processes (0 = load in the training process). Workers persist across epochs; on a GPU the
    #: batches are pinned and the training targets are assigned on the CPU by the workers.
    num_workers: int = 0
    #: How DataLoader workers start: "spawn" (default: a fresh interpreter, safe whatever threads the parent
    #: runs), "forkserver", or "fork" (fastest start, but a fork of a process whose other threads hold locks --
    #: OpenMP, ONNX Runtime, a viewer -- can hang the workers; seen in the test suite).
    worker_start_method: Literal["spawn", "forkserver", "fork"] = "spawn"
    #: torch intra-op threads. 0 = auto: a short matmul probe at start picks all cores or 1 thread, whichever is
    #: faster now (on a shared machine two threads fighting other processes ran a step 10-16x slower than one); on
    #: a GPU the cores left over by the DataLoader workers (at least 1).
    num_threads: int = 0
    #: What the optimizer leaves fixed (``mttjdt.train.freeze``): "none" (everything learns; training from
    #: scratch), "batchnorm" (the backbone's BatchNorm layers keep the statistics and affine parameters the model
    #: came with, as detectron2's FrozenBatchNorm: for fine-tuning a trained model on small CPU batches) or
    #: "backbone" (the whole backbone fixed; only the FPN and head learn, and a step is cheaper).
    freeze: Literal["none", "batchnorm", "backbone"] = "none"

    def __post_init__(self):
        if self.lr <= 0 or self.batch_size < 1 or self.checkpoint_every < 1 or self.log_every < 1:
            raise ValueError("lr must be > 0; batch_size, checkpoint_every, log_every >= 1")
        if min(self.epochs, self.max_steps, self.time_budget_s, self.warmup_steps) < 0:
            raise ValueError("budgets and warmup_steps must be >= 0")
        if not (self.epochs or self.max_steps or self.time_budget_s):
            raise ValueError("set at least one budget: epochs, max_steps or time_budget_s")
        if not 0.0 <= self.ema_decay < 1.0:
            raise ValueError(f"ema_decay must lie in [0, 1), got {self.ema_decay}")
        if self.precision not in ("auto", "fp32", "bf16"):
            raise ValueError(f"precision must be 'auto', 'fp32' or 'bf16', got {self.precision!r}")
        if self.freeze not in FREEZE_MODES:
            raise ValueError(f"freeze must be one of {FREEZE_MODES}, got {self.freeze!r}")


def train_config_from_dict(data: dict, where: str = "train_config.") -> TrainConfig:
    """A TrainConfig from its dict (a run's config.json or a checkpoint's ``train_config``); runs written before
    ``precision`` existed stored ``bf16: true/false``, read as ``precision: bf16/fp32``."""
    from mttjdt.config import from_dict

    if isinstance(data, dict) and "bf16" in data and "precision" not in data:
        data = {k: v for k, v in data.items() if k != "bf16"} | {"precision": "bf16" if data["bf16"] else "fp32"}
    return from_dict(TrainConfig, data, where=where)


def _paper() -> TrainConfig:
    return TrainConfig(
        name="paper",
        model=ModelConfig(fpn_channels=256, head_convs=4),
        loss=LossConfig(weight_reading="literal"),
        pairs=PairConfig(max_frame_gap=3, augment=AugmentConfig()),
        optimizer="adam",
        lr=5e-5,
        weight_decay=0.0,
        schedule="step",
        warmup_steps=0,
        step_milestones=(10, 20, 30, 40),
        step_gamma=0.5,
        epochs=50,
        batch_size=1,
        precision="fp32",
        checkpoint_every=1000,
        log_every=50,
    )


def _cpu() -> TrainConfig:
    return TrainConfig(
        name="cpu",
        model=ModelConfig(backbone_width=32, fpn_channels=96, head_convs=2),
        loss=LossConfig(weight_reading="plain"),
        pairs=PairConfig(
            max_frame_gap=3,
            # object-centred, class-balanced crops: at 1,840 steps, two seeds, held-out mAP50 0.134 +- 0.006 vs
            # 0.121 +- 0.005 for uniform crops; with per-class thresholds IDF1 34.5 +- 0.8 vs 30.7 +- 2.0
            # (docs/model-study.md)
            augment=AugmentConfig(scale_range=(0.8, 1.25), crop_prob=0.0, output_size=384, photometric_prob=0.3,
                                  object_centred_prob=1.0, class_balance_power=1.0),
        ),
        optimizer="adamw",
        lr=1e-3,
        weight_decay=0.05,
        schedule="cosine",
        warmup_steps=30,
        time_budget_s=600.0,
        batch_size=4,
        precision="auto",
        prev_frame_grad=False,
        checkpoint_every=50,
        log_every=10,
    )


#: The named configs of ``--config NAME``.
NAMED_CONFIGS = {"paper": _paper, "cpu": _cpu}


def named_config(name: str) -> TrainConfig:
    if name not in NAMED_CONFIGS:
        raise InputError(f"unknown config {name!r}; named configs: {sorted(NAMED_CONFIGS)} (or a .json/.toml file)")
    return NAMED_CONFIGS[name]()


def lr_at(cfg: TrainConfig, step: int, steps_per_epoch: int, elapsed_s: float = 0.0) -> float:
    """Learning rate of optimizer step ``step`` (0-based) - a pure function, so resuming needs no scheduler object."""
    warm = 1.0
    if cfg.warmup_steps and step < cfg.warmup_steps:
        warm = cfg.warmup_start_factor + (1 - cfg.warmup_start_factor) * step / cfg.warmup_steps
    if cfg.schedule == "constant":
        return cfg.lr * warm
    if cfg.schedule == "step":
        epoch = step // max(steps_per_epoch, 1)
        return cfg.lr * warm * cfg.step_gamma ** sum(epoch >= m for m in cfg.step_milestones)
    return cfg.lr * warm * _cosine(progress(cfg, step, steps_per_epoch, elapsed_s), cfg.min_lr_ratio)


def _cosine(p: float, floor: float) -> float:
    p = min(max(p, 0.0), 1.0)
    return floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * p))


def progress(cfg: TrainConfig, step: int, steps_per_epoch: int, elapsed_s: float) -> float:
    """Fraction of the budget used (the largest over the configured budgets)."""
    fr = []
    if cfg.max_steps:
        fr.append(step / cfg.max_steps)
    if cfg.epochs:
        fr.append(step / max(cfg.epochs * steps_per_epoch, 1))
    if cfg.time_budget_s:
        fr.append(elapsed_s / cfg.time_budget_s)
    return max(fr) if fr else 0.0


def load_train_config(spec: str | None, overrides: list[str] | None = None) -> TrainConfig:
    """``spec`` = a named config, a .json/.toml file, or None (cpu); then ``--set`` overrides."""
    from mttjdt.config import apply_overrides, load_config_file

    if spec is None:
        cfg = named_config("cpu")
    elif spec in NAMED_CONFIGS:
        cfg = named_config(spec)
    else:
        cfg = load_config_file(TrainConfig, spec)
    return apply_overrides(cfg, overrides or [])

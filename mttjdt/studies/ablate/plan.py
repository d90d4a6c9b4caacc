"""What an ablation is: configuration names (:class:`Modules`), the training budget (:class:`Budget`), the
whole run's settings (:class:`AblationConfig`) and their expansion into one :class:`RunSpec` per (configuration,
repeat) by :func:`plan_runs`, with the trackers that M4 switches between."""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from typing import Any, Literal, Sequence

from mttjdt.config import apply_overrides, parse_override
from mttjdt.errors import InputError

__all__ = ["PAPER_CONFIGS", "Modules", "parse_configs", "Budget", "AblationConfig", "RunSpec",
           "chaining_only_tracker", "tracker_for", "plan_runs"]

#: The five rows of the paper's Table 2, in its order.
PAPER_CONFIGS: tuple[str, ...] = ("BM", "BM+M1", "BM+M1+M2", "BM+M1+M3", "BM+M1+M3+M4")


@dataclass(frozen=True)
class Modules:
    """Which of the paper's modules (Section V-A) a configuration switches on on top of the base model BM."""

    #: M1 ``get_point``: centre-region positives + CIoU localisation instead of FCOS centre-ness.
    m1: bool = False
    #: M2 ``cls_attention``: class features multiplied into the regression features.
    m2: bool = False
    #: M3: Gaussian soft-NMS over paired boxes instead of plain NMS.
    m3: bool = False
    #: M4: ChainingX tracking instead of chaining-only association.
    m4: bool = False

    @property
    def name(self) -> str:
        """Canonical name, e.g. ``"BM+M1+M3"``."""
        return "+".join(["BM"] + [f"M{i}" for i, on in enumerate((self.m1, self.m2, self.m3, self.m4), 1) if on])

    @property
    def model_label(self) -> str:
        """Name of the part that changes the network (M1, M2): configurations with one label share a model."""
        return "+".join(["BM"] + [f"M{i}" for i, on in enumerate((self.m1, self.m2), 1) if on])

    @property
    def detection_label(self) -> str:
        """Name of the part that changes the detections (M1, M2, M3)."""
        return "+".join(["BM"] + [f"M{i}" for i, on in enumerate((self.m1, self.m2, self.m3), 1) if on])

    @classmethod
    def parse(cls, text: str) -> "Modules":
        """``"BM+M1+M3"`` (also ``"bm+m3+m1"``, ``"M1+M3"``) -> Modules(m1=True, m3=True)."""
        parts = [p.strip().upper() for p in str(text).split("+") if p.strip()]
        if not parts:
            raise InputError(f"empty configuration name {text!r}; expected e.g. BM or BM+M1+M3")
        flags = dict(m1=False, m2=False, m3=False, m4=False)
        for p in parts:
            if p == "BM":
                continue
            m = re.fullmatch(r"M([1-4])", p)
            if not m:
                raise InputError(f"configuration {text!r}: unknown module {p!r}; expected BM, M1, M2, M3 or M4")
            key = f"m{m.group(1)}"
            if flags[key]:
                raise InputError(f"configuration {text!r}: module {p} given twice")
            flags[key] = True
        return cls(**flags)


def parse_configs(text: str | Sequence[str]) -> tuple[str, ...]:
    """``"BM,BM+M1"`` (or a list of names) -> canonical names, order kept; duplicates are an error."""
    items = [t for t in (text.split(",") if isinstance(text, str) else text) if str(t).strip()]
    if not items:
        raise InputError("no configurations given; expected e.g. BM,BM+M1,BM+M1+M3")
    names = [Modules.parse(t).name for t in items]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"configuration(s) given twice: {dup}")
    return tuple(names)


@dataclass(frozen=True)
class Budget:
    """The training budget of every configuration: a number of optimizer steps or of minutes (wall clock).

    Steps make runs reproducible from the seed; minutes make configurations of different speed comparable at
    equal cost (the number of steps reached is recorded in each model's manifest).
    """

    steps: int | None = None
    minutes: float | None = None

    def __post_init__(self):
        if (self.steps is None) == (self.minutes is None):
            raise ValueError("Budget: give exactly one of steps or minutes")
        if self.steps is not None and self.steps < 1:
            raise ValueError(f"Budget: steps must be >= 1, got {self.steps}")
        if self.minutes is not None and not self.minutes > 0:
            raise ValueError(f"Budget: minutes must be > 0, got {self.minutes}")

    @classmethod
    def parse(cls, text: str | int) -> "Budget":
        """``"300"`` -> 300 steps; ``"5m"`` / ``"5min"`` -> 5 minutes; ``"90s"`` -> 1.5 minutes."""
        s = str(text).strip().lower()
        m = re.fullmatch(r"(\d+(?:\.\d+)?)\s*(m|min|mins|minutes|s|sec|seconds|steps?)?", s)
        if not m:
            raise InputError(f"--budget: expected a number of steps (300) or minutes (5m), got {text!r}")
        value, unit = float(m.group(1)), m.group(2) or "steps"
        if unit.startswith("step"):
            if value != int(value) or value < 1:
                raise InputError(f"--budget: a step budget must be a whole number >= 1, got {text!r}")
            return cls(steps=int(value))
        minutes = value / 60.0 if unit.startswith("s") else value
        if minutes <= 0:
            raise InputError(f"--budget: must be > 0, got {text!r}")
        return cls(minutes=minutes)

    @property
    def label(self) -> str:
        return f"{self.steps} steps" if self.steps is not None else f"{self.minutes:g} min"


@dataclass(frozen=True)
class AblationConfig:
    """Everything that defines an ablation (besides the data folders)."""

    #: Configuration names (see the module docstring), in table order.
    configs: tuple[str, ...] = PAPER_CONFIGS
    #: Training budget of every configuration.
    budget: Budget = Budget(steps=300)
    #: Seed of the first repeat; repeat r uses seed + r (training data order, initialisation, augmentation).
    seed: int = 0
    #: Runs per configuration; tables give mean ± sample std over them (std needs repeats >= 2).
    repeats: int = 1
    #: Evaluation protocol: "visdrone" (the official toolkit's rules) or "mot" (motmetrics/MOTChallenge).
    protocol: Literal["visdrone", "mot"] = "visdrone"
    #: Scored classes: "all" (10 categories, as the paper) or "challenge" (the toolkit's 5).
    classes: Literal["all", "challenge"] = "all"
    #: ``name=value`` overrides of the base ModelConfig (e.g. a tiny model for tests); M1/M2 are set after them.
    model_overrides: tuple[str, ...] = ()
    #: ``name=value`` overrides of the base training config.
    train_overrides: tuple[str, ...] = ()
    #: ``name=value`` overrides of the PostprocessConfig, applied after M3 is set (so ``nms=`` here wins).
    post_overrides: tuple[str, ...] = ()
    #: ``name=value`` overrides of the TrackerConfig of every configuration, applied after M4 is chosen.
    tracker_overrides: tuple[str, ...] = ()
    #: Also run the tracker-level ablation (cheap: no training, re-tracks cached detections).
    tracker_ablation: bool = True
    #: Configuration whose detections (first repeat) the tracker-level ablation uses; None = the last
    #: configuration with M1 and M3 (MTTJDT's detector), else the last one.
    tracker_ablation_from: str | None = None
    #: Torch device for training and inference ("cpu", "cuda", ...).
    device: str = "cpu"
    #: Frames per second of the data (scales the tracker buffer as ByteTrack does).
    frame_rate: int = 30
    #: torch intra-op threads for training and inference (0 = torch's default). Execution only: not part of any
    #: fingerprint. On a shared machine 1-2 avoids the oversubscription that makes small models crawl.
    threads: int = 0
    #: Where every configuration's backbone starts from (None = from scratch): a torchvision ``resnet18`` ImageNet
    #: state-dict file (fits backbone width 64 only), or an mttjdt model checkpoint or packaged model's name, whose
    #: ``backbone.*`` tensors are copied; then every configuration's model config takes that checkpoint's
    #: ``backbone_width`` (see :func:`plan_runs`). FPN and head start fresh either way. The file's SHA-256 is part of
    #: the models' fingerprint, so other weights retrain.
    backbone_weights: str | None = None
    #: Precision of the network when detecting: "auto" (bf16 autocast where bf16 is native -- AMX: about 3x
    #: faster -- else fp32; mttjdt.precision), "fp32" or "bf16". Detections differ slightly between them, so
    #: the precision that ran is part of the detections' fingerprint. Training's precision is the training
    #: config's (``train.precision``, "auto" by default).
    inference_precision: Literal["auto", "fp32", "bf16"] = "auto"
    #: Write the PNG plots (``plots/``); the tables are always written.
    plots: bool = True
    #: > 0: evaluate on the first ``eval_frames`` frames of every evaluation sequence only (a derived split in
    #: ``OUT/eval_split``, frames linked, annotations cut), which makes detection proportionally cheaper.
    #: 0 = every frame.
    eval_frames: int = 0

    def __post_init__(self):
        object.__setattr__(self, "configs", parse_configs(self.configs))
        if self.repeats < 1:
            raise ValueError(f"repeats must be >= 1, got {self.repeats}")
        if self.protocol not in ("visdrone", "mot"):
            raise ValueError(f"protocol: expected 'visdrone' or 'mot', got {self.protocol!r}")
        if self.classes not in ("all", "challenge"):
            raise ValueError(f"classes: expected 'all' or 'challenge', got {self.classes!r}")
        if self.tracker_ablation_from is not None:
            name = Modules.parse(self.tracker_ablation_from).name
            if name not in self.configs:
                raise ValueError(f"tracker_ablation_from {name!r} is not one of the configurations {list(self.configs)}")
            object.__setattr__(self, "tracker_ablation_from", name)
        if self.frame_rate < 1:
            raise ValueError("frame_rate must be >= 1")
        if self.threads < 0:
            raise ValueError("threads must be >= 0")
        if self.eval_frames < 0:
            raise ValueError("eval_frames must be >= 0")

    @property
    def seeds(self) -> tuple[int, ...]:
        return tuple(self.seed + r for r in range(self.repeats))

    def source_config(self) -> str:
        """The configuration whose detections the tracker-level ablation re-tracks."""
        if self.tracker_ablation_from is not None:
            return self.tracker_ablation_from
        with_det = [c for c in self.configs if Modules.parse(c).m1 and Modules.parse(c).m3]
        return (with_det or list(self.configs))[-1]



def chaining_only_tracker(base=None):
    """M4 off: CTracker-style chaining-only association.

    A track continues only through the chain cue (IoU of its box at t-1 with a detection's paired box at t-1),
    with no low-score second association (``low_score_thresh = high_score_thresh``) and no buffer of lost tracks
    (``track_buffer = 0``). Thresholds otherwise as the ``mttjdt`` preset (``base``).
    """
    from mttjdt.tracking.config import preset

    base = base if base is not None else preset("mttjdt")
    return dataclasses.replace(base, chain_mode="chain_only", low_score_thresh=base.high_score_thresh, track_buffer=0)


def tracker_for(modules: Modules):
    """The TrackerConfig of a configuration: the ``mttjdt`` preset (M4 on) or chaining-only (M4 off)."""
    from mttjdt.tracking.config import preset

    return preset("mttjdt") if modules.m4 else chaining_only_tracker()


@dataclass(frozen=True)
class RunSpec:
    """One (configuration, repeat): every config that determines its training, detections and tracking."""

    config: str
    modules: Modules
    repeat: int
    seed: int
    model_cfg: Any  # ModelConfig
    train_cfg: Any  # the training config of mttjdt.train.loop (opaque here)
    post_cfg: Any  # PostprocessConfig
    tracker_cfg: Any  # TrackerConfig
    use_chain: bool = True


def _overrides_field(overrides: Sequence[str], name: str) -> bool:
    """Whether one of the ``name=value`` overrides sets field ``name`` (dotted for nested fields)."""
    return any(parse_override(o)[0] == name for o in overrides)


def plan_runs(cfg: AblationConfig, base_model: Any, base_train: Any, base_post: Any | None = None,
              backbone_width: int | None = None) -> list[RunSpec]:
    """The runs of an ablation, configuration-major, with every module switch applied to the base configs.

    ``base_train`` is a :class:`mttjdt.train.loop.TrainConfig` (or anything with its ``model``, ``seed``,
    ``epochs``, ``max_steps`` and ``time_budget_s`` fields): the training overrides are applied to it first, the
    model overrides then to its ``model`` (``base_model`` when it has none), then ``backbone_width``, M1/M2, the
    seed and the budget.

    ``backbone_width``: the ``backbone_width`` of an mttjdt checkpoint that ``cfg.backbone_weights`` names; every
    configuration's model takes it, so that the checkpoint's backbone loads. An override that sets another width
    explicitly (``model.backbone_width=N``) is an InputError rather than being silently replaced.
    """
    from mttjdt.model.postprocess import PostprocessConfig

    base_train = apply_overrides(base_train, cfg.train_overrides)
    own = getattr(base_train, "model", None)
    base_model = apply_overrides(own if own is not None else base_model, cfg.model_overrides)
    if backbone_width is not None and base_model.backbone_width != backbone_width:
        if (_overrides_field(cfg.model_overrides, "backbone_width")
                or _overrides_field(cfg.train_overrides, "model.backbone_width")):
            raise InputError(f"model.backbone_width={base_model.backbone_width} is set, but the backbone weights are "
                             f"a checkpoint of backbone_width {backbone_width}, which every configuration takes: "
                             "drop the --set of model.backbone_width")
        base_model = dataclasses.replace(base_model, backbone_width=backbone_width)
    base_post = base_post if base_post is not None else PostprocessConfig()
    budget = (dict(epochs=0, max_steps=cfg.budget.steps, time_budget_s=0.0) if cfg.budget.steps is not None
              else dict(epochs=0, max_steps=0, time_budget_s=60.0 * cfg.budget.minutes))
    specs = []
    for name in cfg.configs:
        mod = Modules.parse(name)
        model_cfg = dataclasses.replace(base_model, get_point=mod.m1, cls_attention=mod.m2)
        post = dataclasses.replace(base_post, use_quality=model_cfg.uses_quality, nms="soft" if mod.m3 else "hard")
        post = apply_overrides(post, cfg.post_overrides)
        tracker = apply_overrides(tracker_for(mod), cfg.tracker_overrides)
        for r, seed in enumerate(cfg.seeds):
            train_cfg = dataclasses.replace(base_train, model=model_cfg, seed=seed, **budget)
            specs.append(RunSpec(name, mod, r, seed, model_cfg, train_cfg, post, tracker, True))
    return specs

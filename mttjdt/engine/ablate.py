"""The paper's ablation (Table 2) on any data, as one resumable run — plus a tracker-level ablation at fixed
detections.

What a configuration name means (``"BM+M1+M3+M4"``; the order of the modules does not matter, ``BM`` is implied):

* **BM** — the base model: FCOS centre-ness and standard positive sampling (``ModelConfig(get_point=False)``),
  plain NMS (``PostprocessConfig(nms="hard")``), chaining-only association (CTracker-style, see
  :func:`chaining_only_tracker`).
* **M1** ``get_point`` — ``ModelConfig(get_point=True)``: centre-region positives, CIoU instead of centre-ness.
* **M2** ``cls_attention`` — ``ModelConfig(cls_attention=True)``.
* **M3** Gaussian soft-NMS over paired boxes — ``PostprocessConfig(nms="soft")``.
* **M4** ChainingX — the ``mttjdt`` tracker preset (Kalman + chain cue, low-score second association, a buffer of
  lost tracks) instead of chaining-only association.

Only M1 and M2 change the network, so configurations that differ in M3/M4 alone share one trained model, whose
network runs once over the evaluation split and is decoded with and without soft-NMS (M3); configurations that
differ in M4 alone share one set of detections, re-tracked by :func:`mttjdt.engine.infer.retrack_cache`. Every
run goes through three cached stages, each a folder with a ``stage.json`` holding the fingerprint of everything
that determines it::

    OUT/models/<label>-s<seed>-<fp>/      model.pt, last.pt     model config, train config (seed, budget), data
    OUT/detections/<label>-s<seed>-<fp>/  <seq>.dets.npz        + post-processing config, bf16, evaluation data
    OUT/runs/<config>/seed<seed>/          results/, metrics.json  + tracker config, protocol, classes

A stage whose ``stage.json`` says ``done`` with the same fingerprint is reused, never recomputed; so an interrupted
ablation resumes where it stopped, raising ``repeats`` only trains the new seeds, and changing the protocol only
re-evaluates. Repeat ``r`` uses seed ``seed + r``.

Outputs (``OUT/``): ``table.md`` / ``table.csv`` (mean ± std over repeats of MOTA, MOTP, IDF1, Prcn, Rcll, IDP, IDR,
FN, FP, IDSW, HOTA; rates in percent), ``runs.csv`` (every run, rates as fractions), ``paper_table2.csv`` (the
paper's numbers, labelled), ``plots/<metric>.png``, ``tracker_table.md`` / ``tracker_table.csv`` and
``plots/trackers.png`` (the tracker-level ablation) and ``ablation.json`` (the configuration and where each run
lives). Each run's per-sequence metrics are in ``runs/<config>/seed<seed>/metrics.json`` and its tracker output in
``.../results/`` (the input of ``mttjdt analyze --pred``).

The network-facing work (train, detect, evaluate) goes through an :class:`AblationStages` object;
:class:`TorchStages` is the real one, tests can hand in a fake to check the bookkeeping alone.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping, Protocol, Sequence

import numpy as np
import pandas as pd

from mttjdt.config import apply_overrides, to_dict
from mttjdt.engine.paper_tables import (
    PAPER_TABLE2_COLUMNS,
    PAPER_TABLE2_LABEL,
    RATE_METRICS,
    paper_table2,
)
from mttjdt.errors import InputError
from mttjdt.fileio import atomic_write, atomic_write_text

__all__ = [
    "PAPER_CONFIGS",
    "METRICS",
    "Modules",
    "Budget",
    "AblationConfig",
    "RunSpec",
    "TrackerVariant",
    "AblationStages",
    "TorchStages",
    "AblationResult",
    "parse_configs",
    "chaining_only_tracker",
    "tracker_for",
    "plan_runs",
    "split_fingerprint",
    "run_ablation",
    "summarize_runs",
    "format_table_md",
    "default_tracker_variants",
    "run_tracker_ablation",
    "retrack_dir",
]

#: The five rows of the paper's Table 2, in its order.
PAPER_CONFIGS: tuple[str, ...] = ("BM", "BM+M1", "BM+M1+M2", "BM+M1+M3", "BM+M1+M3+M4")
#: The metrics of the ablation tables, in the paper's column order (+ HOTA, which the paper does not report).
METRICS: tuple[str, ...] = PAPER_TABLE2_COLUMNS + ("HOTA",)
#: Metrics where lower is better (the arrow in the tables).
LOWER_IS_BETTER: frozenset[str] = frozenset({"FN", "FP", "IDSW"})

#: Each stage folder's record (not "manifest.json": track_sources keeps its own of that name in the same folder).
MANIFEST = "stage.json"
#: The final model file a training stage leaves in its folder (what ``mttjdt.engine.train.train`` writes).
CHECKPOINT_NAME = "model.pt"

# Names under which an evaluator may report a metric (first match wins).
_METRIC_ALIASES: dict[str, tuple[str, ...]] = {
    "MOTA": ("MOTA", "mota"),
    "MOTP": ("MOTP", "motp"),
    "IDF1": ("IDF1", "idf1"),
    "Prcn": ("Prcn", "precision", "Precision"),
    "Rcll": ("Rcll", "recall", "Recall"),
    "IDP": ("IDP", "idp"),
    "IDR": ("IDR", "idr"),
    "FN": ("FN", "num_misses", "CLR_FN"),
    "FP": ("FP", "num_false_positives", "CLR_FP"),
    "IDSW": ("IDSW", "IDs", "num_switches", "IDSWs"),
    "HOTA": ("HOTA", "hota"),
}


# ----------------------------------------------------------------------------------------------------------------
# Configuration
# ----------------------------------------------------------------------------------------------------------------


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
    #: torchvision ``resnet18`` ImageNet weights file for every configuration's backbone (None = from scratch).
    #: Its content is part of the models' fingerprint.
    backbone_weights: str | None = None
    #: Run the network under bf16 autocast when detecting (about 3x faster on AMX/AVX-512 CPUs; detections
    #: differ slightly from fp32). Part of the detections' fingerprint.
    bf16_inference: bool = False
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


# ----------------------------------------------------------------------------------------------------------------
# Per-run settings
# ----------------------------------------------------------------------------------------------------------------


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
    train_cfg: Any  # the training config of mttjdt.engine.train (opaque here)
    post_cfg: Any  # PostprocessConfig
    tracker_cfg: Any  # TrackerConfig
    use_chain: bool = True


def plan_runs(cfg: AblationConfig, base_model: Any, base_train: Any, base_post: Any | None = None) -> list[RunSpec]:
    """The runs of an ablation, configuration-major, with every module switch applied to the base configs.

    ``base_train`` is a :class:`mttjdt.engine.train.TrainConfig` (or anything with its ``model``, ``seed``,
    ``epochs``, ``max_steps`` and ``time_budget_s`` fields): the training overrides are applied to it first, the
    model overrides then to its ``model`` (``base_model`` when it has none), then M1/M2, the seed and the budget.
    """
    from mttjdt.model.postprocess import PostprocessConfig

    base_train = apply_overrides(base_train, cfg.train_overrides)
    own = getattr(base_train, "model", None)
    base_model = apply_overrides(own if own is not None else base_model, cfg.model_overrides)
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


def _fp(*parts: Any) -> str:
    """Short stable hash of configs and plain values."""
    blob = json.dumps([to_dict(p) if dataclasses.is_dataclass(p) and not isinstance(p, type) else p for p in parts],
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def first_frames_split(src: str | Path, dst: str | Path, num_frames: int) -> Path:
    """A split with the first ``num_frames`` frames of every sequence of ``src``: frames symlinked (copied where
    links are not possible), annotation lines of later frames dropped. Rebuilt from scratch each time (cheap)."""
    import os
    import shutil

    src, dst = Path(src), Path(dst)
    if dst.exists():
        shutil.rmtree(dst)
    (dst / "annotations").mkdir(parents=True)
    for seq_dir in sorted(p for p in (src / "sequences").iterdir() if p.is_dir()):
        images = sorted(p for p in seq_dir.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png"))[:num_frames]
        out_seq = dst / "sequences" / seq_dir.name
        out_seq.mkdir(parents=True)
        for img in images:
            try:
                os.symlink(img.resolve(), out_seq / img.name)
            except OSError:
                shutil.copy2(img, out_seq / img.name)
        ann = src / "annotations" / f"{seq_dir.name}.txt"
        if ann.is_file():
            keep = [ln for ln in ann.read_text().splitlines(keepends=True)
                    if ln.strip() and int(float(ln.split(",", 1)[0])) <= num_frames]
            atomic_write_text(dst / "annotations" / ann.name, "".join(keep))
    return dst


def split_fingerprint(root: str | Path) -> str:
    """Hash of a VisDrone split's content that matters here: every annotation file's bytes and every sequence's
    name and frame count (images are not read, so this is cheap)."""
    root = Path(root)
    h = hashlib.sha256()
    ann = root / "annotations"
    if ann.is_dir():
        for p in sorted(ann.glob("*.txt")):
            h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    seqs = root / "sequences"
    if seqs.is_dir():
        for d in sorted(p for p in seqs.iterdir() if p.is_dir()):
            n = sum(1 for q in d.iterdir() if q.suffix.lower() in (".jpg", ".jpeg", ".png"))
            h.update(f"{d.name}:{n}\0".encode())
    return h.hexdigest()[:16]


# ----------------------------------------------------------------------------------------------------------------
# Stages (what touches torch, the tracker and the evaluator)
# ----------------------------------------------------------------------------------------------------------------


class AblationStages(Protocol):
    """The three expensive steps of a run. Implementations must write their outputs atomically."""

    def base_configs(self) -> tuple[Any, Any]:
        """``(ModelConfig, training config)`` the module switches and overrides are applied to."""

    def train(self, train_dir: Path, run_dir: Path, spec: RunSpec, budget: Budget, resume: bool,
              progress: bool) -> dict[str, Any]:
        """Train ``spec.model_cfg`` with ``spec.train_cfg`` and ``spec.seed`` on ``train_dir`` within ``budget``;
        write ``run_dir / CHECKPOINT_NAME``; return facts for the manifest (e.g. steps, seconds). ``resume``: a
        previous attempt with the same fingerprint was interrupted; continue from its last checkpoint if possible."""

    def detect(self, checkpoint: Path, eval_dir: Path, model_cfg: Any, jobs: Sequence[tuple[Path, Any]],
               progress: bool) -> None:
        """Run the network of ``checkpoint`` once over every sequence of ``eval_dir`` and, for each ``(out_dir,
        post_cfg)`` of ``jobs``, write ``out_dir/<seq>.dets.npz``: the paired detections decoded and suppressed
        with that post-processing config (:func:`mttjdt.engine.infer.save_detection_cache` format). A sequence
        whose caches all exist already is skipped (the caller guarantees they are current)."""

    def track(self, det_dir: Path, out_dir: Path, tracker_cfg: Any, use_chain: bool, frame_rate: int) -> None:
        """Re-run a tracker over the detection caches of ``det_dir``, writing ``out_dir/<seq>.txt``."""

    def evaluate(self, gt_root: Path, pred_dir: Path, protocol: str, classes: str) -> dict[str, Any]:
        """Overall metrics of the results in ``pred_dir`` (rates as fractions) plus ``"per_sequence"``:
        ``{sequence: {metric: value}}``."""


class _RecordingBackend:
    """Wraps a backend and keeps the last frame's meta, raw head outputs and locations, so one network pass can be
    decoded with several post-processing configs."""

    def __init__(self, inner):
        self.inner = inner
        self.name = inner.name
        self.meta = self.raw = self.loc = None

    def prepare(self, image_rgb):
        x, self.meta = self.inner.prepare(image_rgb)
        return x, self.meta

    def extract(self, x):
        return self.inner.extract(x)

    def head(self, feats_prev, feats_cur):
        self.raw = self.inner.head(feats_prev, feats_cur)
        return self.raw

    def locations(self, x):
        self.loc = self.inner.locations(x)
        return self.loc


class TorchStages:
    """The real stages: :func:`mttjdt.engine.train.train`, :func:`mttjdt.engine.infer.track_sources`,
    :func:`mttjdt.engine.infer.retrack_cache` and :func:`mttjdt.eval.evaluate`.

    ``base_train``: the training config every configuration starts from (default: the ``cpu`` named config).
    """

    def __init__(self, device: str = "cpu", frame_rate: int = 30, base_train: Any | None = None, threads: int = 0,
                 backbone_weights: str | Path | None = None, bf16: bool = False):
        self.backbone_weights = backbone_weights
        self.bf16 = bf16
        self.device = device
        self.frame_rate = frame_rate
        self.threads = threads
        self._base_train = base_train

    def base_configs(self):
        from mttjdt.engine.train import named_config

        base = self._base_train if self._base_train is not None else named_config("cpu")
        return base.model, base

    def train(self, train_dir, run_dir, spec, budget, resume, progress):
        from mttjdt.engine.train import train

        train_cfg = dataclasses.replace(spec.train_cfg, num_threads=self.threads) if self.threads else spec.train_cfg
        t0 = time.perf_counter()
        info = train(train_dir, run_dir, train_cfg, resume=resume, progress_bar=progress,
                     backbone_weights=self.backbone_weights)
        if info.get("interrupted"):
            raise RuntimeError(f"training in {run_dir} stopped before its budget")
        facts = {k: v for k, v in info.items() if isinstance(v, (int, float, str, bool))}
        facts["wall_s"] = time.perf_counter() - t0
        return facts

    def detect(self, checkpoint, eval_dir, model_cfg, jobs, progress):
        from tqdm.auto import tqdm

        from mttjdt.data.visdrone import open_split
        from mttjdt.engine.infer import OnlineTracker, TorchBackend, save_detection_cache
        from mttjdt.model import load_checkpoint
        from mttjdt.model.postprocess import decode_paired
        from mttjdt.tracking.config import preset

        model, model_cfg, _ = load_checkpoint(checkpoint, expected_config=model_cfg)
        tee = _RecordingBackend(TorchBackend(model, model_cfg, device=self.device, bf16=self.bf16,
                                             threads=self.threads or None))
        (_, first_post), rest = jobs[0], list(jobs[1:])
        # OnlineTracker.detect does the pairing with the cached previous frame; its tracker is not used
        online = OnlineTracker(tee, first_post, preset("mttjdt"), frame_rate=self.frame_rate)
        split = open_split(eval_dir, require_annotations=False)
        for seq in split.sequences:
            outs = [Path(d) / f"{seq.name}.dets.npz" for d, _ in jobs]
            if all(p.is_file() for p in outs):
                continue
            online.reset()
            frames, dets = [], [[] for _ in jobs]
            for t in tqdm(range(1, seq.num_frames + 1), desc=seq.name, disable=not progress, leave=False):
                d0, _ = online.detect(seq.image(t))
                frames.append(t)
                dets[0].append(d0)
                for k, (_, post) in enumerate(rest, start=1):
                    dets[k].append(decode_paired(tee.raw, *tee.loc, post, tee.meta))
            for path, d in zip(outs, dets):
                save_detection_cache(path, frames, d)

    def track(self, det_dir, out_dir, tracker_cfg, use_chain, frame_rate):
        retrack_dir(det_dir, out_dir, tracker_cfg, use_chain, frame_rate=frame_rate)

    def evaluate(self, gt_root, pred_dir, protocol, classes):
        from mttjdt.eval import evaluate

        res = evaluate(gt_root, pred_dir, protocol=protocol, classes=classes)
        out = dict(res.overall)
        out["per_sequence"] = {str(k): dict(v) for k, v in res.per_sequence.items()}
        return out


# ----------------------------------------------------------------------------------------------------------------
# Bookkeeping
# ----------------------------------------------------------------------------------------------------------------


def _read_manifest(folder: Path) -> dict[str, Any]:
    path = folder / MANIFEST
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}  # a damaged manifest means "not done": the stage is redone


def _is_done(folder: Path, fingerprint: str) -> dict[str, Any] | None:
    m = _read_manifest(folder)
    return m if m.get("fingerprint") == fingerprint and m.get("status") == "done" else None


def _write_manifest(folder: Path, data: dict[str, Any]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(folder / MANIFEST, json.dumps(_jsonable(data), indent=2, sort_keys=True))


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, (str, int, bool)) or x is None:
        return x
    if dataclasses.is_dataclass(x):
        return _jsonable(to_dict(x))
    return str(x)


def pick_metrics(overall: Mapping[str, Any]) -> dict[str, float]:
    """The ablation metrics from an evaluator's overall dict (rates as fractions); missing ones are NaN."""
    out = {}
    for m in METRICS:
        val = next((overall[a] for a in _METRIC_ALIASES[m] if a in overall and overall[a] is not None), float("nan"))
        out[m] = float(val)
    return out


def retrack_dir(det_dir: Path, out_dir: Path, tracker_cfg, use_chain: bool, frame_rate: int = 30) -> list[str]:
    """Re-run a tracker over every ``<seq>.dets.npz`` of ``det_dir``, writing ``out_dir/<seq>.txt``."""
    from mttjdt.data.visdrone import write_results
    from mttjdt.engine.infer import load_detection_cache, retrack_cache

    names = []
    caches = sorted(Path(det_dir).glob("*.dets.npz"))
    if not caches:
        raise InputError("no detection caches (<seq>.dets.npz) to re-track", det_dir)
    for path in caches:
        name = path.name[: -len(".dets.npz")]
        rows, _ = retrack_cache(load_detection_cache(path), tracker_cfg, use_chain=use_chain, frame_rate=frame_rate)
        # rows (M, 8): frame, id, x1, y1, x2, y2, score, category
        write_results(out_dir / f"{name}.txt", rows[:, 0], rows[:, 1], rows[:, 2:6], rows[:, 6], rows[:, 7])
        names.append(name)
    return names


@dataclass
class AblationResult:
    """What :func:`run_ablation` produced."""

    out_dir: Path
    #: One row per configuration (index), columns ``<metric>`` (mean) and ``<metric>_std``; rates in percent.
    table: pd.DataFrame
    #: One row per run: config, repeat, seed, the metrics (rates as fractions), and the run's folders.
    runs: pd.DataFrame
    #: The tracker-level ablation (None when not run): one row per variant, rates in percent.
    tracker_table: pd.DataFrame | None
    #: How often each stage was computed vs reused: keys ``trained``, ``reused_model``, ``detected``,
    #: ``reused_detections``, ``tracked``, ``reused_run``, ``retracked``, ``reused_variant``.
    counts: Counter = field(default_factory=Counter)


def run_ablation(
    cfg: AblationConfig,
    train_dir: str | Path,
    eval_dir: str | Path,
    out_dir: str | Path,
    stages: AblationStages | None = None,
    progress: bool = True,
    variants: Sequence["TrackerVariant"] | None = None,
) -> AblationResult:
    """Train (or reuse), detect, track and evaluate every configuration x repeat; write the tables and plots.

    ``train_dir`` / ``eval_dir``: VisDrone split folders (``sequences/`` + ``annotations/``). ``variants``: the
    tracker-level ablation's trackers (default :func:`default_tracker_variants`).
    """
    from tqdm.auto import tqdm

    train_dir, eval_dir, out = Path(train_dir), Path(eval_dir), Path(out_dir)
    stages = stages if stages is not None else TorchStages(device=cfg.device, frame_rate=cfg.frame_rate,
                                                           threads=cfg.threads, backbone_weights=cfg.backbone_weights,
                                                           bf16=cfg.bf16_inference)
    base_model, base_train = stages.base_configs()
    specs = plan_runs(cfg, base_model, base_train)  # first: a bad override fails before any work
    variants = variants if variants is not None else default_tracker_variants()
    if cfg.tracker_ablation:
        for v in variants:
            v.tracker_config()
    for d, what in ((train_dir, "training"), (eval_dir, "evaluation")):
        if not (d / "sequences").is_dir():
            raise InputError(f"expected the {what} split here (a folder with sequences/ and annotations/)", d)
    if not (eval_dir / "annotations").is_dir():
        raise InputError("the evaluation split needs annotations/ (ground truth) to be scored", eval_dir)
    out.mkdir(parents=True, exist_ok=True)
    if cfg.eval_frames:
        eval_dir = first_frames_split(eval_dir, out / "eval_split", cfg.eval_frames)
    train_fp, eval_fp = split_fingerprint(train_dir), split_fingerprint(eval_dir)
    if cfg.backbone_weights is not None:
        weights = Path(cfg.backbone_weights)
        if not weights.is_file():
            raise InputError("backbone weights file not found", weights)
        train_fp = _fp(train_fp, hashlib.sha256(weights.read_bytes()).hexdigest())
    counts: Counter = Counter()

    # the folders of every run's three stages (several runs share a model or a detection set)
    plan = []
    for spec in specs:
        model_fp = _fp("model", spec.model_cfg, spec.train_cfg, spec.seed, dataclasses.asdict(cfg.budget), train_fp)
        model_dir = out / "models" / f"{_slug(spec.modules.model_label)}-s{spec.seed}-{model_fp[:8]}"
        det_fp = _fp("det", model_fp, spec.post_cfg, eval_fp, {"bf16": cfg.bf16_inference})
        det_dir = out / "detections" / f"{_slug(spec.modules.detection_label)}-s{spec.seed}-{det_fp[:8]}"
        run_fp = _fp("run", det_fp, spec.tracker_cfg, spec.use_chain, cfg.protocol, cfg.classes, cfg.frame_rate)
        run_dir = out / "runs" / _slug(spec.config) / f"seed{spec.seed}"
        plan.append((spec, model_fp, model_dir, det_fp, det_dir, run_fp, run_dir))

    # 1. training: one per distinct (M1, M2, seed)
    models = list({m_dir: (spec, m_fp) for spec, m_fp, m_dir, *_ in plan}.items())
    for model_dir, (spec, model_fp) in tqdm(models, desc="ablation: train", disable=not progress):
        ckpt = model_dir / CHECKPOINT_NAME
        if _is_done(model_dir, model_fp) and ckpt.is_file():
            counts["reused_model"] += 1
            continue
        resume = _read_manifest(model_dir).get("fingerprint") == model_fp  # an interrupted attempt
        _write_manifest(model_dir, {"fingerprint": model_fp, "status": "training", "config": spec.modules.model_label,
                                    "seed": spec.seed, "budget": dataclasses.asdict(cfg.budget),
                                    "model_cfg": spec.model_cfg, "train_cfg": spec.train_cfg,
                                    "train_data": str(train_dir)})
        facts = stages.train(train_dir, model_dir, spec, cfg.budget, resume, progress)
        if not ckpt.is_file():
            raise RuntimeError(f"training wrote no {CHECKPOINT_NAME} in {model_dir}")
        m = _read_manifest(model_dir)
        m.update(status="done", facts=facts or {})
        _write_manifest(model_dir, m)
        counts["trained"] += 1

    # 2. detections: one network pass per model, decoded with each distinct post-processing config (M3 or not)
    for model_dir, (mspec, _) in tqdm(models, desc="ablation: detect", disable=not progress):
        jobs: dict[Path, tuple[str, Any]] = {}
        for spec, _, m_dir, det_fp, det_dir, *_ in plan:
            if m_dir != model_dir or det_dir in jobs:
                continue
            if _is_done(det_dir, det_fp) and any(det_dir.glob("*.dets.npz")):
                counts["reused_detections"] += 1
                jobs[det_dir] = ("", None)
                continue
            if _read_manifest(det_dir).get("fingerprint") != det_fp:  # caches of other settings: start afresh
                for stale in det_dir.glob("*.dets.npz"):
                    stale.unlink()
            _write_manifest(det_dir, {"fingerprint": det_fp, "status": "detecting", "model": str(model_dir),
                                      "post_cfg": spec.post_cfg, "eval_data": str(eval_dir)})
            jobs[det_dir] = (det_fp, spec.post_cfg)
        todo = [(d, post) for d, (_, post) in jobs.items() if post is not None]
        if not todo:
            continue
        stages.detect(model_dir / CHECKPOINT_NAME, eval_dir, mspec.model_cfg, todo, progress)
        for det_dir, _ in todo:
            m = _read_manifest(det_dir)
            m.update(status="done")
            _write_manifest(det_dir, m)
            counts["detected"] += 1

    # 3. tracking with each configuration's tracker, and evaluation
    rows: list[dict[str, Any]] = []
    det_dirs: dict[tuple[str, int], Path] = {}
    for spec, _, model_dir, _, det_dir, run_fp, run_dir in tqdm(plan, desc="ablation: track", disable=not progress):
        det_dirs[(spec.config, spec.repeat)] = det_dir
        if _is_done(run_dir, run_fp) and (run_dir / "metrics.json").is_file():
            metrics = json.loads((run_dir / "metrics.json").read_text())
            counts["reused_run"] += 1
        else:
            metrics = _track_and_score(stages, det_dir, run_dir, eval_dir, spec.tracker_cfg, spec.use_chain, cfg)
            _write_manifest(run_dir, {"fingerprint": run_fp, "status": "done", "config": spec.config,
                                      "seed": spec.seed, "model": str(model_dir), "detections": str(det_dir),
                                      "tracker_cfg": spec.tracker_cfg, "protocol": cfg.protocol,
                                      "classes": cfg.classes})
            counts["tracked"] += 1
        row = {"config": spec.config, "repeat": spec.repeat, "seed": spec.seed}
        row.update(pick_metrics(metrics))
        steps = (_read_manifest(model_dir).get("facts") or {}).get("step")
        row.update(train_steps=steps if steps is not None else float("nan"), model_dir=str(model_dir),
                   detections_dir=str(det_dir), run_dir=str(run_dir))
        rows.append(row)

    runs = pd.DataFrame(rows)
    table = summarize_runs(runs, cfg.configs)
    with atomic_write(out / "runs.csv") as fh:
        runs.to_csv(fh, index=False)
    with atomic_write(out / "table.csv") as fh:
        table.to_csv(fh, float_format="%.6g")
    ptab = paper_table2()
    with atomic_write(out / "paper_table2.csv") as fh:
        fh.write(f"# {PAPER_TABLE2_LABEL}\n")
        ptab.to_csv(fh)

    tracker_table = None
    if cfg.tracker_ablation:
        src = cfg.source_config()
        src_dirs = [det_dirs[(src, r)] for r in range(cfg.repeats)]
        tracker_table = run_tracker_ablation(src_dirs, eval_dir, out / "trackers", variants, cfg, stages,
                                             counts=counts, progress=progress)
        with atomic_write(out / "tracker_table.csv") as fh:
            tracker_table.to_csv(fh, float_format="%.6g")
        atomic_write_text(out / "tracker_table.md", format_tracker_table_md(tracker_table, cfg, src, src_dirs))
        if cfg.plots:
            write_tracker_plot(tracker_table, out / "plots" / "trackers.png")

    atomic_write_text(out / "table.md", format_table_md(table, cfg, train_dir, eval_dir, tracker_table, runs=runs))
    if cfg.plots:
        write_plots(table, out / "plots", runs=runs)
    summary = {"config": cfg, "train_dir": str(train_dir), "eval_dir": str(eval_dir),
               "runs": rows, "counts": dict(counts)}
    atomic_write_text(out / "ablation.json", json.dumps(_jsonable(summary), indent=2))
    return AblationResult(out, table, runs, tracker_table, counts)


def _track_and_score(stages, det_dir: Path, run_dir: Path, eval_dir: Path, tracker_cfg, use_chain: bool,
                     cfg: AblationConfig) -> dict[str, Any]:
    res_dir = run_dir / "results"
    res_dir.mkdir(parents=True, exist_ok=True)
    for stale in res_dir.glob("*.txt"):  # from an earlier attempt with other settings
        stale.unlink()
    stages.track(det_dir, res_dir, tracker_cfg, use_chain, cfg.frame_rate)
    metrics = stages.evaluate(eval_dir, res_dir, cfg.protocol, cfg.classes)
    atomic_write_text(run_dir / "metrics.json", json.dumps(_jsonable(metrics), indent=2))
    return metrics


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9+._-]+", "_", name)


# ----------------------------------------------------------------------------------------------------------------
# Tables and plots
# ----------------------------------------------------------------------------------------------------------------


def summarize_runs(runs: pd.DataFrame, order: Sequence[str] | None = None, key: str = "config") -> pd.DataFrame:
    """Mean and sample std (ddof=1; NaN for one repeat) per configuration of every metric in ``runs``.

    Rates (fractions in ``runs``) come out in percent, counts as they are. Columns: ``repeats``, then for each
    metric ``<m>`` and ``<m>_std``; index ``key`` in ``order`` (default: first appearance).
    """
    order = list(order) if order is not None else list(dict.fromkeys(runs[key]))
    cols = {"repeats": runs.groupby(key).size()}
    for m in METRICS:
        if m not in runs:
            continue
        vals = runs[m].astype(float) * (100.0 if m in RATE_METRICS else 1.0)
        g = vals.groupby(runs[key])
        cols[m] = g.mean()
        cols[f"{m}_std"] = g.std(ddof=1)
    table = pd.DataFrame(cols).reindex(order)
    table.index.name = key
    table["repeats"] = table["repeats"].fillna(0).astype(int)
    return table


def _fmt(value: float, std: float | None, metric: str) -> str:
    if value is None or not math.isfinite(value):
        return "—"
    if metric in RATE_METRICS:
        text = f"{value:.1f}"
        if std is not None and math.isfinite(std):
            text += f" ± {std:.1f}"
        return text
    text = f"{value:,.0f}" if abs(value - round(value)) < 1e-9 else f"{value:,.1f}"
    if std is not None and math.isfinite(std):
        text += f" ± {std:,.1f}"
    return text


def _arrow(m: str) -> str:
    return "↓" if m in LOWER_IS_BETTER else "↑"


def _md_table(df: pd.DataFrame, metrics: Sequence[str], first: str, with_std: bool) -> str:
    head = f"| {first} | " + " | ".join(f"{m} {_arrow(m)}" for m in metrics) + " |"
    sep = "|---|" + "|".join("---:" for _ in metrics) + "|"
    lines = [head, sep]
    for name, row in df.iterrows():
        cells = [_fmt(row.get(m, float("nan")), row.get(f"{m}_std") if with_std else None, m) for m in metrics]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def format_table_md(table: pd.DataFrame, cfg: AblationConfig, train_dir: Path | str | None = None,
                    eval_dir: Path | str | None = None, tracker_table: pd.DataFrame | None = None,
                    runs: pd.DataFrame | None = None) -> str:
    """``table.md``: our ablation (mean ± std), then the paper's Table 2 clearly labelled, then notes."""
    steps = ""
    if runs is not None and "train_steps" in runs and runs["train_steps"].notna().any():
        per = runs.groupby("config", sort=False)["train_steps"].apply(
            lambda v: "/".join(str(int(x)) for x in v if x == x))
        steps = "- optimizer steps reached (per seed): " + ", ".join(f"{c} {per[c]}" for c in table.index if c in per)
    reps = f"mean ± sample std over {cfg.repeats} seeds ({', '.join(map(str, cfg.seeds))})" if cfg.repeats > 1 \
        else f"one run, seed {cfg.seed} (use --repeats K for mean ± std)"
    parts = [
        "# Ablation study (this workbench's run)",
        "",
        f"- training data: `{train_dir}`; evaluated on: `{eval_dir}`" if train_dir is not None else None,
        f"- evaluation restricted to the first {cfg.eval_frames} frames of every sequence" if cfg.eval_frames else None,
        f"- budget per configuration: {cfg.budget.label}; {reps}",
        steps or None,
        f"- protocol: {cfg.protocol}; classes: {cfg.classes}; rates in %",
        "",
        _md_table(table, METRICS, "Models", with_std=True),
        "",
        f"## {PAPER_TABLE2_LABEL.split(' — ')[0]} (for reference — NOT our numbers)",
        "",
        PAPER_TABLE2_LABEL,
        "",
        _md_table(paper_table2(), PAPER_TABLE2_COLUMNS, "Models", with_std=False),
        "",
        "The paper's numbers come from real VisDrone2019 video and an ImageNet-initialised model trained on a GPU;"
        " compare directions (which module helps or hurts), not absolute values.",
    ]
    if tracker_table is not None:
        parts += ["", "The tracker-level ablation at fixed detections is in `tracker_table.md`."]
    return "\n".join(p for p in parts if p is not None) + "\n"


def write_plots(table: pd.DataFrame, folder: Path, runs: pd.DataFrame | None = None,
                metrics: Sequence[str] = METRICS) -> list[Path]:
    """One PNG per metric: a bar per configuration (mean, std error bar, each run as a dot); for rates the
    paper's Table 2 value is drawn as a hollow marker labelled as the paper's."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    paper = paper_table2()
    written = []
    names = list(table.index)
    x = np.arange(len(names))
    for m in metrics:
        if m not in table:
            continue
        fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(names) + 1.5), 3.6))
        mean = table[m].to_numpy(dtype=float)
        std = table.get(f"{m}_std", pd.Series(np.nan, index=table.index)).to_numpy(dtype=float)
        ax.bar(x, np.nan_to_num(mean), yerr=np.where(np.isfinite(std), std, 0.0) if np.isfinite(std).any() else None,
               capsize=4, color="#4c72b0",
               label="this run" if (runs is None or table["repeats"].max() <= 1) else "this run (mean ± std)")
        if runs is not None and m in runs and table["repeats"].max() > 1:
            scale = 100.0 if m in RATE_METRICS else 1.0
            for i, name in enumerate(names):
                v = runs.loc[runs["config"] == name, m].to_numpy(dtype=float) * scale
                ax.plot(np.full(len(v), i), v, "k.", ms=4)
        if m in RATE_METRICS and m in paper:
            pv = [paper[m].get(n, np.nan) for n in names]
            if np.isfinite(pv).any():
                ax.plot(x, pv, "o", mfc="none", mec="#dd8452", ms=9, mew=2,
                        label="paper, VisDrone2019 val (not ours)")
        ax.set_xticks(x, names, rotation=20, ha="right")
        ax.set_ylabel(f"{m} (%)" if m in RATE_METRICS else m)
        ax.set_title(f"{m} {_arrow(m)} per configuration")
        ax.legend(fontsize=7, loc="best")
        fig.tight_layout()
        path = folder / f"{m}.png"
        with atomic_write(path, "wb") as fh:
            fig.savefig(fh, format="png", dpi=110)
        plt.close(fig)
        written.append(path)
    return written


# ----------------------------------------------------------------------------------------------------------------
# Tracker-level ablation at fixed detections
# ----------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackerVariant:
    """One tracker of the tracker-level ablation: a preset plus ``(field, value)`` overrides."""

    #: Row name in the table.
    name: str
    #: What the variant varies ("preset", "chain_mode", "track_buffer", "threshold", ...): groups the table.
    group: str
    #: Tracker preset to start from ("mttjdt", "bytetrack"), or "chaining_only" (M4 off).
    preset: str = "mttjdt"
    #: Field overrides of the preset, as ``(name, value)`` pairs.
    overrides: tuple[tuple[str, Any], ...] = ()
    #: Hand the detections' paired previous-frame boxes to the tracker.
    use_chain: bool = True

    def tracker_config(self):
        from mttjdt.tracking.config import preset

        base = chaining_only_tracker() if self.preset == "chaining_only" else preset(self.preset)
        try:
            return dataclasses.replace(base, **dict(self.overrides))
        except (TypeError, ValueError) as exc:
            raise InputError(f"tracker variant {self.name!r}: {exc}") from None


def default_tracker_variants(buffers: Sequence[int] = (0, 5, 10, 30, 60),
                             thresholds: Sequence[float] = (0.2, 0.3, 0.4, 0.5)) -> tuple[TrackerVariant, ...]:
    """ByteTrack's preset, chaining-only (M4 off), ChainingX (the ``mttjdt`` preset) with every chain mode, with
    several lost-track buffers, and with several detection thresholds (high-score = new-track threshold)."""
    from mttjdt.tracking.config import CHAIN_MODES

    out = [
        TrackerVariant("ByteTrack preset", "preset", "bytetrack", (), use_chain=False),
        TrackerVariant("chaining only (M4 off)", "preset", "chaining_only"),
        TrackerVariant("ChainingX (mttjdt preset)", "preset", "mttjdt"),
    ]
    out += [TrackerVariant(f"ChainingX chain_mode={m}", "chain_mode", "mttjdt", (("chain_mode", m),))
            for m in CHAIN_MODES]
    out += [TrackerVariant(f"ChainingX track_buffer={b}", "track_buffer", "mttjdt", (("track_buffer", int(b)),))
            for b in buffers]
    out += [TrackerVariant(f"ChainingX det. threshold={t:g}", "threshold", "mttjdt",
                           (("high_score_thresh", float(t)), ("new_track_thresh", float(t))))
            for t in thresholds]
    return tuple(out)


def run_tracker_ablation(
    det_dirs: Sequence[str | Path] | str | Path,
    eval_dir: str | Path,
    out_dir: str | Path,
    variants: Sequence[TrackerVariant],
    cfg: AblationConfig,
    stages: AblationStages,
    counts: Counter | None = None,
    progress: bool = True,
) -> pd.DataFrame:
    """Re-track cached detections (``<det_dir>/<seq>.dets.npz``; one folder per seed of one model) with every
    variant and evaluate.

    Results of variant v on the i-th folder live in ``out_dir/<v>/seed<i>/`` with a manifest; finished ones are
    reused. Returns one row per variant (index = name): ``group``, ``repeats``, then each metric's mean and
    ``<metric>_std`` over the folders (rates in percent), as :func:`summarize_runs`.
    """
    from tqdm.auto import tqdm

    if isinstance(det_dirs, (str, Path)):
        det_dirs = [det_dirs]
    det_dirs = [Path(d) for d in det_dirs]
    eval_dir, out_dir = Path(eval_dir), Path(out_dir)
    counts = counts if counts is not None else Counter()
    names = [v.name for v in variants]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"tracker variants with the same name: {dup}")
    rows = []
    jobs = [(v, i, d) for v in variants for i, d in enumerate(det_dirs)]
    for v, i, det_dir in tqdm(jobs, desc="tracker ablation", disable=not progress):
        det_fp = _read_manifest(det_dir).get("fingerprint") or _fp(
            [p.name for p in sorted(det_dir.glob("*.dets.npz"))])
        tcfg = v.tracker_config()
        fp = _fp("variant", det_fp, tcfg, v.use_chain, cfg.protocol, cfg.classes, cfg.frame_rate)
        vdir = out_dir / _slug(v.name) / f"seed{i}"
        if _is_done(vdir, fp) and (vdir / "metrics.json").is_file():
            metrics = json.loads((vdir / "metrics.json").read_text())
            counts["reused_variant"] += 1
        else:
            metrics = _track_and_score(stages, det_dir, vdir, eval_dir, tcfg, v.use_chain, cfg)
            _write_manifest(vdir, {"fingerprint": fp, "status": "done", "variant": v.name, "tracker_cfg": tcfg,
                                   "use_chain": v.use_chain, "detections": str(det_dir)})
            counts["retracked"] += 1
        row = {"variant": v.name, "repeat": i}
        row.update(pick_metrics(metrics))
        rows.append(row)
    table = summarize_runs(pd.DataFrame(rows), names, key="variant")
    table.insert(0, "group", [v.group for v in variants])
    return table


def write_tracker_plot(table: pd.DataFrame, path: Path, metrics: Sequence[str] = ("MOTA", "IDF1", "IDSW")) -> Path:
    """One PNG with a horizontal bar per tracker variant for each of ``metrics`` (std as error bars)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = list(table.index)
    y = np.arange(len(names))
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.2 * len(metrics) + 2.5, 0.32 * len(names) + 1.4),
                             sharey=True)
    for ax, m in zip(np.atleast_1d(axes), metrics):
        std = table.get(f"{m}_std", pd.Series(np.nan, index=table.index)).to_numpy(dtype=float)
        ax.barh(y, np.nan_to_num(table[m].to_numpy(dtype=float)),
                xerr=np.where(np.isfinite(std), std, 0.0) if np.isfinite(std).any() else None,
                color="#55a868", capsize=2)
        ax.set_title(f"{m} {_arrow(m)}" + (" (%)" if m in RATE_METRICS else ""), fontsize=9)
        ax.tick_params(labelsize=7)
    axes[0].set_yticks(y, names)
    axes[0].invert_yaxis()
    fig.suptitle("Tracker-level ablation at fixed detections", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
    return path


def format_tracker_table_md(table: pd.DataFrame, cfg: AblationConfig, source: str,
                            det_dirs: Sequence[Path]) -> str:
    """``tracker_table.md``: every tracker variant on one model's fixed detections."""
    reps = (f"mean ± sample std over the detections of {len(det_dirs)} seeds" if len(det_dirs) > 1
            else f"seed {cfg.seed}")
    return "\n".join([
        "# Tracker-level ablation at fixed detections (this workbench's run)",
        "",
        f"- detections: configuration {source} ({reps}), re-tracked without the network: "
        + ", ".join(f"`{d}`" for d in det_dirs),
        f"- protocol: {cfg.protocol}; classes: {cfg.classes}; rates in %",
        "- `chaining only (M4 off)` is the tracker of the configurations without M4; `ChainingX (mttjdt preset)`"
        " the tracker of those with M4 (paper: buffer 10, detection threshold 0.3); `ByteTrack preset` ignores"
        " the paired boxes (its own thresholds: 0.5 / 0.6, buffer 30).",
        "",
        _md_table(table, METRICS, "Tracker", with_std=len(det_dirs) > 1),
        "",
    ])

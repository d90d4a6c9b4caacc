"""One whole ablation, resumable: :func:`run_ablation` plans the runs, trains / detects / tracks through the
stages (reusing every finished stage folder) and writes the tables and plots."""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import pandas as pd

from mttjdt.studies.ablate.backbone import check_backbone_fits, read_backbone_init
from mttjdt.studies.ablate.effects import format_effects_md, module_effects
from mttjdt.studies.ablate.manifests import fingerprint_of, is_done, jsonable, read_manifest, slug, write_manifest
from mttjdt.studies.ablate.plan import AblationConfig, plan_runs
from mttjdt.studies.ablate.plots import write_plots, write_tracker_plot
from mttjdt.studies.ablate.splits import first_frames_split, split_fingerprint
from mttjdt.studies.ablate.stages import CHECKPOINT_NAME, AblationStages, TorchStages, machine_facts, track_and_score
from mttjdt.studies.ablate.tables import METRICS, format_table_md, format_tracker_table_md, pick_metrics, summarize_runs
from mttjdt.studies.ablate.tracker import TrackerVariant, default_tracker_variants, run_tracker_ablation
from mttjdt.studies.paper_tables import PAPER_TABLE2_LABEL, paper_table2
from mttjdt.studies.executor import Executor, LocalExecutor, Task
from mttjdt.errors import InputError
from mttjdt.fileio import atomic_write, atomic_write_text

__all__ = ["AblationResult", "run_ablation"]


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
    executor: "Executor | None" = None,
) -> AblationResult:
    """Train (or reuse), detect, track and evaluate every configuration x repeat; write the tables and plots.

    ``train_dir`` / ``eval_dir``: VisDrone split folders (``sequences/`` + ``annotations/``). ``variants``: the
    tracker-level ablation's trackers (default :func:`default_tracker_variants`). ``cfg.backbone_weights`` is read
    and checked against every planned backbone before any work (:mod:`mttjdt.studies.ablate.backbone`); the default
    stages train from it, a ``stages`` object handed in must have been given the same weights.

    ``executor``: where the trainings, detection passes and scorings run (:mod:`mttjdt.studies.executor`; default
    :class:`~mttjdt.studies.executor.LocalExecutor`, one after another here). Whichever it is, only this process
    writes ``out_dir``, and the same seeds give the same files. On Ray, ``stages`` is sent to the workers, so it
    must pickle.
    """
    from mttjdt.precision import choose_torch

    train_dir, eval_dir, out = Path(train_dir), Path(eval_dir), Path(out_dir)
    precision = choose_torch(cfg.inference_precision, device=cfg.device).precision  # the one that runs
    stages = stages if stages is not None else TorchStages(device=cfg.device, frame_rate=cfg.frame_rate,
                                                           threads=cfg.threads, backbone_weights=cfg.backbone_weights,
                                                           precision=precision)
    base_model, base_train = stages.base_configs()
    backbone = None  # first: bad weights or a bad override fail before any work
    if cfg.backbone_weights is not None:
        backbone, backbone_tensors = read_backbone_init(cfg.backbone_weights)
    specs = plan_runs(cfg, base_model, base_train, backbone_width=backbone.backbone_width if backbone else None)
    if backbone is not None:
        check_backbone_fits(backbone_tensors, (s.model_cfg.backbone_width for s in specs))
        del backbone_tensors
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
    if backbone is not None:  # the weights' identity is part of every model's fingerprint
        train_fp = fingerprint_of(train_fp, backbone.sha256)
    counts: Counter = Counter()

    # the folders of every run's three stages (several runs share a model or a detection set)
    plan = []
    for spec in specs:
        model_fp = fingerprint_of("model", spec.model_cfg, spec.train_cfg, spec.seed, dataclasses.asdict(cfg.budget),
                                  train_fp)
        model_dir = out / "models" / f"{slug(spec.modules.model_label)}-s{spec.seed}-{model_fp[:8]}"
        det_fp = fingerprint_of("det", model_fp, spec.post_cfg, eval_fp, {"precision": precision})
        det_dir = out / "detections" / f"{slug(spec.modules.detection_label)}-s{spec.seed}-{det_fp[:8]}"
        run_fp = fingerprint_of("run", det_fp, spec.tracker_cfg, spec.use_chain, cfg.protocol, cfg.classes,
                                cfg.frame_rate)
        run_dir = out / "runs" / slug(spec.config) / f"seed{spec.seed}"
        plan.append((spec, model_fp, model_dir, det_fp, det_dir, run_fp, run_dir))

    # Every stage below: the driver (this function) decides what is done, the executor runs the rest as tasks,
    # and the driver records each result as it arrives (mttjdt.studies.executor).
    executor = executor if executor is not None else LocalExecutor()
    task_progress = progress and executor.name == "local"  # a remote worker's bars would go nowhere
    cpus = float(max(1, cfg.threads))

    # 1. training: one per distinct (M1, M2, seed)
    models = list({m_dir: (spec, m_fp) for spec, m_fp, m_dir, *_ in plan}.items())
    todo = []
    for model_dir, (spec, model_fp) in models:
        ckpt = model_dir / CHECKPOINT_NAME
        if is_done(model_dir, model_fp) and ckpt.is_file():
            counts["reused_model"] += 1
            continue
        resume = read_manifest(model_dir).get("fingerprint") == model_fp  # an interrupted attempt
        write_manifest(model_dir, {"fingerprint": model_fp, "status": "training", "config": spec.modules.model_label,
                                    "seed": spec.seed, "budget": dataclasses.asdict(cfg.budget),
                                    "model_cfg": spec.model_cfg, "train_cfg": spec.train_cfg,
                                    "train_data": str(train_dir), "backbone_weights": backbone})
        todo.append(Task(f"train-{model_dir.name}", _train_task, (model_dir,),
                         (stages, train_dir, spec, cfg.budget, resume, task_progress), num_cpus=cpus, resumable=True))
    for task, facts in executor.run(todo, desc="ablation: train", progress=progress):
        model_dir = task.outputs[0]
        if not (model_dir / CHECKPOINT_NAME).is_file():
            raise RuntimeError(f"training wrote no {CHECKPOINT_NAME} in {model_dir}")
        m = read_manifest(model_dir)
        m.update(status="done", facts=facts or {})
        write_manifest(model_dir, m)
        counts["trained"] += 1

    # 2. detections: one network pass per model, decoded with each distinct post-processing config (M3 or not)
    todo = []
    for model_dir, (mspec, _) in models:
        jobs: dict[Path, tuple[str, Any]] = {}
        for spec, _, m_dir, det_fp, det_dir, *_ in plan:
            if m_dir != model_dir or det_dir in jobs:
                continue
            if is_done(det_dir, det_fp) and any(det_dir.glob("*.dets.npz")):
                counts["reused_detections"] += 1
                jobs[det_dir] = ("", None)
                continue
            if read_manifest(det_dir).get("fingerprint") != det_fp:  # caches of other settings: start afresh
                for stale in det_dir.glob("*.dets.npz"):
                    stale.unlink()
            write_manifest(det_dir, {"fingerprint": det_fp, "status": "detecting", "model": str(model_dir),
                                      "post_cfg": spec.post_cfg, "eval_data": str(eval_dir)})
            jobs[det_dir] = (det_fp, spec.post_cfg)
        pending = [(d, post) for d, (_, post) in jobs.items() if post is not None]
        if pending:
            todo.append(Task(f"detect-{model_dir.name}", _detect_task, tuple(d for d, _ in pending),
                             (stages, model_dir / CHECKPOINT_NAME, eval_dir, mspec.model_cfg,
                              tuple(post for _, post in pending), task_progress), num_cpus=cpus))
    for task, facts in executor.run(todo, desc="ablation: detect", progress=progress):
        for det_dir in task.outputs:
            m = read_manifest(det_dir)
            m.update(status="done", facts=facts or {})
            write_manifest(det_dir, m)
            counts["detected"] += 1

    # 3. tracking with each configuration's tracker, and evaluation
    det_dirs: dict[tuple[str, int], Path] = {}
    metrics_of: dict[Path, dict[str, Any]] = {}
    todo = []
    for spec, _, model_dir, _, det_dir, run_fp, run_dir in plan:
        det_dirs[(spec.config, spec.repeat)] = det_dir
        if is_done(run_dir, run_fp) and (run_dir / "metrics.json").is_file():
            metrics_of[run_dir] = json.loads((run_dir / "metrics.json").read_text())
            counts["reused_run"] += 1
            continue
        todo.append(Task(f"score-{slug(spec.config)}-seed{spec.seed}", _score_task, (run_dir,),
                         (stages, det_dir, eval_dir, spec, cfg),
                         num_cpus=1.0))
    by_dir = {run_dir: (spec, model_dir, det_dir, run_fp) for spec, _, model_dir, _, det_dir, run_fp, run_dir in plan}
    for task, metrics in executor.run(todo, desc="ablation: track", progress=progress):
        run_dir = task.outputs[0]
        spec, model_dir, det_dir, run_fp = by_dir[run_dir]
        metrics_of[run_dir] = metrics
        write_manifest(run_dir, {"fingerprint": run_fp, "status": "done", "config": spec.config,
                                  "seed": spec.seed, "model": str(model_dir), "detections": str(det_dir),
                                  "tracker_cfg": spec.tracker_cfg, "protocol": cfg.protocol,
                                  "classes": cfg.classes})
        counts["tracked"] += 1
    rows: list[dict[str, Any]] = []
    for spec, _, model_dir, _, det_dir, _, run_dir in plan:  # the plan's order, whatever order tasks finished in
        row = {"config": spec.config, "repeat": spec.repeat, "seed": spec.seed}
        row.update(pick_metrics(metrics_of[run_dir]))
        steps = (read_manifest(model_dir).get("facts") or {}).get("step")
        row.update(train_steps=steps if steps is not None else float("nan"), model_dir=str(model_dir),
                   detections_dir=str(det_dir), run_dir=str(run_dir))
        rows.append(row)

    runs = pd.DataFrame(rows)
    by_seq = [{"config": spec.config, "repeat": spec.repeat, "seed": spec.seed, "sequence": name, **pick_metrics(m)}
              for spec, *_, run_dir in plan
              for name, m in sorted((metrics_of[run_dir].get("per_sequence") or {}).items())]
    with atomic_write(out / "runs_by_sequence.csv") as fh:  # one row per (configuration, seed, sequence)
        pd.DataFrame(by_seq, columns=["config", "repeat", "seed", "sequence", *METRICS]
                     ).to_csv(fh, index=False)
    with atomic_write(out / "costs.csv") as fh:
        stage_costs(out, models, plan).to_csv(fh, index=False, float_format="%.6g")
    table = summarize_runs(runs, cfg.configs)
    with atomic_write(out / "runs.csv") as fh:  # folders relative to OUT_DIR: the CSV can be shipped as it is
        runs.assign(**{c: [os.path.relpath(v, out) for v in runs[c]] for c in ("model_dir", "detections_dir",
                                                                               "run_dir") if c in runs}
                    ).to_csv(fh, index=False)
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

    effects = module_effects(runs, cfg.configs)
    with atomic_write(out / "effects.csv") as fh:
        effects.to_csv(fh, index=False, float_format="%.6g")
    effects_md = format_effects_md(effects)
    atomic_write_text(out / "table.md", format_table_md(table, cfg, train_dir, eval_dir, tracker_table, runs=runs,
                                                      backbone=backbone, effects_md=effects_md))
    if cfg.plots:
        write_plots(table, out / "plots", runs=runs)
    summary = {"config": cfg, "train_dir": str(train_dir), "eval_dir": str(eval_dir),
               "runs": rows, "counts": dict(counts)}
    atomic_write_text(out / "ablation.json", json.dumps(jsonable(summary), indent=2))
    return AblationResult(out, table, runs, tracker_table, counts)


# The task functions (module level, so that Ray can send them to its workers). Each gets its output folders first.
def _train_task(out_dirs, stages, train_dir, spec, budget, resume, progress):
    (model_dir,) = out_dirs
    # on Ray, a retry on the same node finds the killed attempt's last.pt in its scratch folder and continues
    resume = resume or (model_dir / "last.pt").is_file()
    return stages.train(train_dir, model_dir, spec, budget, resume, progress)


def _detect_task(out_dirs, stages, checkpoint, eval_dir, model_cfg, posts, progress):
    t0 = time.perf_counter()
    stages.detect(checkpoint, eval_dir, model_cfg, list(zip(out_dirs, posts)), progress)
    # one network pass shared by len(posts) detection sets: its time is the pass's, recorded with each
    facts = {"wall_s": time.perf_counter() - t0, "outputs": len(posts)}
    facts.update(machine_facts())  # the node it ran on (on Ray, not necessarily the training's)
    return facts


def _score_task(out_dirs, stages, det_dir, eval_dir, spec, cfg):
    (run_dir,) = out_dirs
    return track_and_score(stages, det_dir, run_dir, eval_dir, spec.tracker_cfg, spec.use_chain, cfg)


#: Columns of ``costs.csv``: one row per training and per network pass over the evaluation split.
COST_COLUMNS = ("stage", "label", "seed", "steps", "wall_s", "threads", "cpu_kind", "cpu_name", "precision", "folder")


def stage_costs(out: Path, models, plan) -> pd.DataFrame:
    """What each training and each detection pass of the ablation in ``out`` took, from the stage manifests (the
    facts their tasks reported): ``stage`` (train / detect), ``label`` (the model's modules), ``seed``, ``steps``,
    ``wall_s``, ``threads``, the CPU (``cpu_kind``, ``cpu_name``), the training ``precision`` and the stage
    ``folder`` (relative to ``out``). Stages finished before their facts were recorded give empty cells."""
    rows = []
    for model_dir, (spec, _) in models:
        f = read_manifest(model_dir).get("facts") or {}
        rows.append({"stage": "train", "label": spec.modules.model_label, "seed": spec.seed, "steps": f.get("step"),
                     "wall_s": f.get("wall_s"), "threads": f.get("threads"), "cpu_kind": f.get("cpu_kind"),
                     "cpu_name": f.get("cpu_name"), "precision": f.get("train_precision"),
                     "folder": os.path.relpath(model_dir, out)})
    seen = set()
    for spec, _, model_dir, _, det_dir, *_ in plan:
        if model_dir in seen:  # one network pass per model, whatever number of detection sets it decoded
            continue
        seen.add(model_dir)
        f = read_manifest(det_dir).get("facts") or {}
        rows.append({"stage": "detect", "label": spec.modules.model_label, "seed": spec.seed, "steps": None,
                     "wall_s": f.get("wall_s"), "threads": f.get("threads"), "cpu_kind": f.get("cpu_kind"),
                     "cpu_name": f.get("cpu_name"), "precision": None, "folder": os.path.relpath(det_dir, out)})
    return pd.DataFrame(rows, columns=list(COST_COLUMNS))

"""One factor at a time (:func:`run_sweep`): synthesize held-out sequences that differ only in one factor, detect
with one model, track with each tracker preset, evaluate, and tabulate per level.

Every (level, seed) goes through three cached stages, each a folder with a ``stage.json`` holding the fingerprint
of what determines it (so an interrupted sweep resumes, and adding seeds or levels computes only the new ones)::

    OUT/data/<level>/seed<s>/                  the synthetic split (the generator's own cache: same settings, reused)
    OUT/detections/<level>/seed<s>/            <seq>.dets.npz: the model's paired detections, before tracking
    OUT/runs/<level>/seed<s>/<tracker>/        results/<seq>.txt, metrics.json

``stride`` levels synthesize k times longer sequences under ``OUT/data/<level>/seed<s>-full/`` and keep every k-th
frame (:func:`strided_split`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from mttjdt.errors import InputError
from mttjdt.fileio import atomic_write_text
from mttjdt.studies.ablate.manifests import fingerprint_of, is_done, jsonable, read_manifest, slug, write_manifest
from mttjdt.studies.ablate.splits import split_fingerprint
from mttjdt.studies.sweep.factors import Factor, Level, factor, parse_levels

if TYPE_CHECKING:
    from mttjdt.studies.executor import Executor

__all__ = ["SweepConfig", "SweepResult", "run_sweep", "level_split", "level_characteristics", "strided_split", "level_split_config", "TRACKER_PRESETS",
           "SWEEP_METRICS", "HELD_OUT_SEED"]

#: The trackers a level can be tracked with -> whether each reads the paired boxes' chain cue. ``mttjdt`` and
#: ``bytetrack`` are the presets; ``mttjdt-nochain`` is the ``mttjdt`` preset with the chain cue off
#: (``chain_mode="none"``, no paired boxes), so that a sweep measures the chain cue's gain per factor on the same
#: detections.
TRACKER_PRESETS: dict[str, bool] = {"mttjdt": True, "bytetrack": False, "mttjdt-nochain": False}
def tracker_config(name: str):
    """The TrackerConfig of a sweep tracker (:data:`TRACKER_PRESETS`)."""
    import dataclasses

    from mttjdt.tracking.config import preset

    if name == "mttjdt-nochain":  # the chain cue off and nothing in its place (no camera motion from the boxes)
        return dataclasses.replace(preset("mttjdt"), chain_mode="none", detection_motion=False)
    return preset(name)


#: Metrics of the long table (rates as fractions, as the evaluator reports them).
SWEEP_METRICS: tuple[str, ...] = ("MOTA", "IDF1", "HOTA", "DetA", "AssA", "Rcll", "Prcn", "IDSW", "FP", "FN")
#: First scene seed of a sweep: no training split of the packaged models uses seeds 5000 and up.
HELD_OUT_SEED = 5000
#: Frame rate of the synthetic benchmark (the tracker's buffer scales with frame_rate / 30).
BASE_FRAME_RATE = 30


@dataclass(frozen=True)
class SweepConfig:
    """Everything that defines a sweep besides its output folder."""

    #: The factor varied (:data:`mttjdt.studies.sweep.factors.FACTORS`).
    factor: str
    #: Its levels as text (None = the factor's defaults), in plot order.
    levels: tuple[str, ...] | None = None
    #: Scene seeds per level: seeds ``seed, seed + 1, ...``; tables give mean and spread over them.
    seeds: int = 2
    #: First scene seed (held out from every training split of the packaged models).
    seed: int = HELD_OUT_SEED
    #: Sequences per (level, seed) and frames per sequence (at stride 1).
    sequences: int = 2
    frames: int = 90
    width: int = 960
    height: int = 540
    #: ``name=value`` SynthConfig overrides applied to every level before the level's own (e.g. ``tree_density=0``).
    base_overrides: tuple[str, ...] = ()
    #: Hold every other factor at its base level (:func:`~mttjdt.studies.sweep.factors.controls`) so that a level
    #: changes its own factor only; False = the benchmark's own per-sequence draws of the others (the sweeps shipped
    #: before the confound table).
    controlled: bool = True
    #: Split name of the synthetic sequences: part of their random streams, so it is the same for every level.
    split_name: str = "sweep"
    #: Detector: a checkpoint or a packaged model's name (None = the default packaged model).
    weights: str | None = None
    #: Precision of the network ("auto" = mttjdt.precision's choice for this machine).
    precision: Literal["auto", "fp32", "bf16"] = "auto"
    #: Trackers (keys of :data:`TRACKER_PRESETS`).
    trackers: tuple[str, ...] = ("mttjdt", "bytetrack", "mttjdt-nochain")
    protocol: Literal["visdrone", "mot"] = "visdrone"
    classes: Literal["all", "challenge"] = "all"
    #: torch threads (0 = torch's default); synthesis processes.
    threads: int = 0
    workers: int = 1
    #: Write the plot (``plots/<factor>.png``).
    plots: bool = True

    def __post_init__(self):
        factor(self.factor)  # known factor, else InputError
        if self.levels is not None:
            object.__setattr__(self, "levels", tuple(self.levels))
        for name in ("seeds", "sequences", "frames", "width", "height", "workers"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"sweep: {name} must be >= 1, got {getattr(self, name)}")
        if self.threads < 0:
            raise ValueError("sweep: threads must be >= 0")
        unknown = [t for t in self.trackers if t not in TRACKER_PRESETS]
        if unknown or not self.trackers:
            raise ValueError(f"sweep: trackers must be some of {sorted(TRACKER_PRESETS)}, got {list(self.trackers)}")
        if self.protocol not in ("visdrone", "mot") or self.classes not in ("all", "challenge"):
            raise ValueError("sweep: protocol must be visdrone|mot and classes all|challenge")

    @property
    def level_specs(self) -> tuple[Level, ...]:
        return parse_levels(factor(self.factor), self.levels)

    @property
    def seed_list(self) -> tuple[int, ...]:
        return tuple(self.seed + r for r in range(self.seeds))


@dataclass
class SweepResult:
    """What :func:`run_sweep` wrote: the long table (one row per level x seed x tracker), its summary (mean and
    spread per level x tracker) and the files."""

    runs: Any  # pandas.DataFrame
    summary: Any  # pandas.DataFrame
    files: list[Path]
    counts: dict[str, int]


def level_split_config(cfg: SweepConfig, level: Level):
    """The SynthConfig of one level (before the stride): base settings, the other factors' base levels (when
    ``cfg.controlled``), ``base_overrides``, the level's own fields."""
    from mttjdt.config import apply_overrides
    from mttjdt.data.synth_config import SynthConfig
    from mttjdt.studies.sweep.factors import controls

    base = SynthConfig(num_sequences=cfg.sequences, num_frames=cfg.frames * level.stride, width=cfg.width,
                       height=cfg.height, split_name=cfg.split_name)
    if cfg.controlled:
        base = dataclasses.replace(base, **controls(cfg.factor))
    base = apply_overrides(base, list(cfg.base_overrides))
    try:
        return dataclasses.replace(base, **level.overrides)
    except (TypeError, ValueError) as exc:
        raise InputError(f"sweep {cfg.factor} level {level.label!r}: {exc}") from None


def strided_split(src: str | Path, dst: str | Path, stride: int) -> Path:
    """A split with every ``stride``-th frame of every sequence of ``src`` (frames 1, 1 + k, 1 + 2k, ...), renumbered
    1, 2, 3, ...: images linked (copied where links are impossible), annotation rows of other frames dropped and the
    rest renumbered, camera-motion files composed over the skipped frames. Rebuilt from scratch each time (cheap)."""
    from mttjdt.data.camera_motion import read_gmc_file, write_gmc_file
    from mttjdt.data.visdrone import list_images, read_annotation_rows, write_annotations

    src, dst = Path(src), Path(dst)
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    if dst.exists():
        shutil.rmtree(dst)
    for seq_dir in sorted((src / "sequences").iterdir()):
        if not seq_dir.is_dir():
            continue
        out = dst / "sequences" / seq_dir.name
        out.mkdir(parents=True)
        images = list_images(seq_dir)
        kept = images[::stride]
        for j, img in enumerate(kept, start=1):
            target = out / f"{j:07d}{img.suffix}"
            try:
                os.symlink(img.resolve(), target)
            except OSError:
                shutil.copy2(img, target)
        ann = src / "annotations" / f"{seq_dir.name}.txt"
        if ann.is_file():
            rows = read_annotation_rows(ann, allow_empty=True)  # (N, 10): frame, id, x, y, w, h, score, cat, trunc, occ
            frames = rows[:, 0].astype(int)
            keep = (frames - 1) % stride == 0
            rows = rows[keep].copy()
            rows[:, 0] = (frames[keep] - 1) // stride + 1
            (dst / "annotations").mkdir(exist_ok=True)
            write_annotations(dst / "annotations" / ann.name, rows)
        gmc = src / "camera_motion" / f"GMC-{seq_dir.name}.txt"
        if gmc.is_file():
            motion = read_gmc_file(gmc)  # (n, 2, 3): frame t-1 -> frame t (index 0: the first frame)
            (dst / "camera_motion").mkdir(exist_ok=True)
            write_gmc_file(dst / "camera_motion" / gmc.name, compose_strided(motion, stride, len(kept)))
    return dst


def compose_strided(motion: np.ndarray, stride: int, num_kept: int) -> np.ndarray:
    """Per-frame motions ``(n, 2, 3)`` of a sequence -> those of its every-``stride``-th frames ``(num_kept, 2, 3)``:
    entry j maps kept frame j-1 to kept frame j, the product of the ``stride`` motions in between; entry 0 is the
    first frame's own."""
    m = np.asarray(motion, dtype=np.float64)
    out = np.zeros((num_kept, 2, 3))
    out[0] = m[0]
    for j in range(1, num_kept):
        acc = np.eye(3)
        for t in range((j - 1) * stride + 1, j * stride + 1):
            acc = np.vstack([m[t], [0, 0, 1]]) @ acc  # (3, 3)
        out[j] = acc[:2]
    return out


class _Detector:
    """The model, loaded once, with the post-processing it was packaged with (per-class thresholds), as ``mttjdt
    track`` runs it."""

    def __init__(self, cfg: SweepConfig):
        from mttjdt.infer.stream import OnlineTracker, TorchBackend
        from mttjdt.model import load_checkpoint, postprocess_config_for
        from mttjdt.model.zoo import default_model_name, resolve_weights, sha256_file
        from mttjdt.precision import choose_torch
        from mttjdt.tracking.config import preset

        self.path = resolve_weights(cfg.weights if cfg.weights is not None else default_model_name())
        model, model_cfg, extra = load_checkpoint(self.path)
        self.choice = choose_torch(cfg.precision, model, model_cfg)
        backend = TorchBackend(model, model_cfg, precision=self.choice.precision, threads=cfg.threads or None,
                               tuned_postprocess=extra.get("postprocess"))
        self.post_cfg = postprocess_config_for(model_cfg, tuned=backend.tuned_postprocess)
        # OnlineTracker.detect pairs each frame with the cached previous one; its own tracker is not used here
        self.online = OnlineTracker(backend, self.post_cfg, preset("mttjdt"))
        self.identity = {"weights_sha256": sha256_file(self.path), "model_cfg": model_cfg,
                         "post_cfg": self.post_cfg, "precision": self.choice.precision}

    def detect_split(self, split_dir: Path, out_dir: Path, progress: bool) -> None:
        from tqdm.auto import tqdm

        from mttjdt.data.visdrone import open_split
        from mttjdt.infer.stream import save_detection_cache

        for seq in open_split(split_dir, require_annotations=False).sequences:
            path = out_dir / f"{seq.name}.dets.npz"
            if path.is_file():
                continue
            self.online.reset()
            frames, dets = [], []
            for t in tqdm(range(1, seq.num_frames + 1), desc=seq.name, disable=not progress, leave=False):
                d, _ = self.online.detect(seq.image(t))
                frames.append(t)
                dets.append(d)
            save_detection_cache(path, frames, dets)


def _level_characteristics(split_dir: Path) -> dict[str, float]:
    """Mean over the split's sequences of what the paper's Section V-A measures (size, center_move, density,
    brightness, occlusion), plus the share of objects at least partly occluded and the median camera shift."""
    from mttjdt.data.camera_motion import motion_statistics, read_gmc_file
    from mttjdt.data.characteristics import characterize_split
    from mttjdt.data.visdrone import read_annotation_rows

    table = characterize_split(split_dir, frame_step=10, progress=False)
    out = {f"chr_{k}": float(table[k].mean()) for k in ("size", "center_move", "density", "brightness", "occlusion")}
    occluded, objects, shifts = 0, 0, []
    for ann in sorted((split_dir / "annotations").glob("*.txt")):
        rows = read_annotation_rows(ann, allow_empty=True)
        rows = rows[(rows[:, 7] >= 1) & (rows[:, 7] <= 10)]  # objects only
        objects += len(rows)
        occluded += int((rows[:, 9] >= 1).sum())
    for gmc in sorted((split_dir / "camera_motion").glob("GMC-*.txt")):
        shifts.append(motion_statistics(read_gmc_file(gmc))["translation"])
    out["chr_occluded_share"] = occluded / objects if objects else float("nan")
    out["chr_camera_shift_px"] = float(np.median(np.concatenate(shifts))) if shifts else float("nan")
    return out


def _generated_dir(out: Path, lv: Level, seed: int) -> Path:
    """Where the generator writes the split of (level, seed): the split itself, or for a stride level the k times
    longer split its frames are taken from."""
    base = out / "data" / slug(lv.label)
    return base / (f"seed{seed}-full" if lv.stride > 1 else f"seed{seed}")


def level_split(out: Path, lv: Level, seed: int, synth_cfg, workers: int = 1) -> Path:
    """Synthesize (or reuse) the split of level ``lv`` and scene seed ``seed`` under ``out/data/<level>/seed<s>/``;
    a stride level synthesizes the k times longer split beside it (``seed<s>-full``) and keeps every k-th frame."""
    from mttjdt.data.synth import generate_split

    data_dir = out / "data" / slug(lv.label) / f"seed{seed}"
    if lv.stride > 1:
        full = _generated_dir(out, lv, seed)
        man = generate_split(full, synth_cfg, seed=seed, progress=False, workers=workers)
        marker = data_dir / ".strided_from"
        want = f"{man.get('hash')}:{lv.stride}"
        if not (marker.is_file() and marker.read_text() == want):
            strided_split(full, data_dir, lv.stride)
            atomic_write_text(marker, want)
    else:
        generate_split(data_dir, synth_cfg, seed=seed, progress=False, workers=workers)
    return data_dir


def level_characteristics(cfg: SweepConfig, out_dir: str | Path, progress: bool = True):
    """The measured characteristics of every (level, seed) of ``cfg`` without a model: the splits are synthesized
    (or reused) where :func:`run_sweep` puts them, so a sweep run after this reuses them. A DataFrame in the long
    table's layout (``factor``, ``level``, ``seed``, ``tracker`` = ``"-"``, the ``chr_*`` columns), ready for
    :func:`~mttjdt.studies.sweep.stats.confounds`: check a design before spending hours of detection on it."""
    import pandas as pd
    from tqdm.auto import tqdm

    out = Path(out_dir)
    levels = cfg.level_specs
    synth_cfgs = {lv.label: level_split_config(cfg, lv) for lv in levels}
    rows = []
    for lv, seed in tqdm([(lv, s) for lv in levels for s in cfg.seed_list], desc=f"characteristics {cfg.factor}",
                         disable=not progress):
        data_dir = level_split(out, lv, seed, synth_cfgs[lv.label], cfg.workers)
        rows.append({"factor": cfg.factor, "level": lv.label, "seed": seed, "tracker": "-", "level_x": lv.x,
                     **_level_characteristics(data_dir)})
    return pd.DataFrame(rows)


def run_sweep(cfg: SweepConfig, out_dir: str | Path, progress: bool = True, progress_line=None,
              executor: "Executor | None" = None) -> SweepResult:
    """Run (or resume) the sweep ``cfg`` into ``out_dir``; write ``sweep.csv`` (long form: ``factor``, ``level``,
    ``seed``, ``tracker``, ``level_x`` (the level as a number), the metrics of :data:`SWEEP_METRICS`, the level's
    measured characteristics), ``summary.csv`` (mean, std, min, max over seeds per level and tracker), ``sweep.md`` and
    ``plots/<factor>.png``. ``progress_line``: called with the engine line (``engine: torch bf16 (...)``) once the
    model is loaded (the command line prints it first). ``executor``: where the synthesis, detection and scoring
    tasks run (:mod:`mttjdt.studies.executor`; default: one after another in this process); only this process
    writes ``out_dir``, and the same seeds give the same files either way."""
    import pandas as pd

    from mttjdt.data.synth import split_is_current
    from mttjdt.studies.executor import LocalExecutor, Task
    from mttjdt.studies.sweep.report import format_sweep_md, summarize_sweep, write_sweep_plot

    out = Path(out_dir)
    f: Factor = factor(cfg.factor)
    levels = cfg.level_specs
    synth_cfgs = {lv.label: level_split_config(cfg, lv) for lv in levels}  # every level checked before any work
    out.mkdir(parents=True, exist_ok=True)
    detector = _Detector(cfg)
    if progress_line is not None:
        progress_line(detector.choice.line())
    counts = {"synthesized": 0, "detected": 0, "reused_detections": 0, "tracked": 0, "reused_runs": 0}
    executor = executor if executor is not None else LocalExecutor()
    task_progress = progress and executor.name == "local"  # a remote worker's bars would go nowhere
    cpus = float(max(1, cfg.threads))
    jobs = [(lv, s) for lv in levels for s in cfg.seed_list]
    tag = {(lv.label, seed): f"{slug(lv.label)}-seed{seed}" for lv, seed in jobs}

    # 1. synthesis (the generator's own cache: a split made with the same settings is reused)
    todo = []
    for lv, seed in jobs:
        gen_dir = _generated_dir(out, lv, seed)
        if not split_is_current(gen_dir, synth_cfgs[lv.label], seed):
            staging = gen_dir.parent / f".{gen_dir.name}.incoming"
            if staging.exists():
                shutil.rmtree(staging)
            todo.append(Task(f"synth-{tag[(lv.label, seed)]}", _synth_task, (staging,),
                             (synth_cfgs[lv.label], seed, cfg.workers), num_cpus=float(cfg.workers)))
    for task, _ in executor.run(todo, desc=f"sweep {cfg.factor}: synthesize", progress=progress):
        staging = task.outputs[0]  # the whole split lands at once: a half-copied split is never taken as current
        gen_dir = staging.parent / staging.name[1:-len(".incoming")]
        if gen_dir.exists():
            shutil.rmtree(gen_dir)
        os.replace(staging / "split", gen_dir)
        shutil.rmtree(staging)
        counts["synthesized"] += 1
    data_dirs = {(lv.label, seed): level_split(out, lv, seed, synth_cfgs[lv.label], cfg.workers)
                 for lv, seed in jobs}  # every split is current now: this only strides where a level asks

    # 2. detection, one pass of the model per (level, seed)
    det_fps: dict[tuple[str, int], str] = {}
    todo = []
    precise = dataclasses.replace(cfg, precision=detector.choice.precision)  # what every worker runs
    for lv, seed in jobs:
        data_dir = data_dirs[(lv.label, seed)]
        det_dir = out / "detections" / slug(lv.label) / f"seed{seed}"
        det_fp = det_fps[(lv.label, seed)] = fingerprint_of("sweep-det", detector.identity,
                                                            split_fingerprint(data_dir))
        if is_done(det_dir, det_fp) and any(det_dir.glob("*.dets.npz")):
            counts["reused_detections"] += 1
            continue
        if read_manifest(det_dir).get("fingerprint") != det_fp:
            for stale in det_dir.glob("*.dets.npz"):
                stale.unlink()
        write_manifest(det_dir, {"fingerprint": det_fp, "status": "detecting", "data": str(data_dir),
                                 "weights": str(detector.path)})
        todo.append(Task(f"detect-{tag[(lv.label, seed)]}", _detect_task, (det_dir,),
                         (precise, data_dir, task_progress), num_cpus=cpus))
    for task, chars in executor.run(todo, desc=f"sweep {cfg.factor}: detect", progress=progress):
        det_dir = task.outputs[0]
        m = read_manifest(det_dir)
        # the split's measured characteristics (they read images) are kept with the stage, not re-measured
        m.update(status="done", characteristics=chars)
        write_manifest(det_dir, m)
        counts["detected"] += 1

    # 3. tracking and scoring, one task per (level, seed, tracker)
    metrics_of: dict[Path, dict[str, Any]] = {}
    pending_manifest: dict[Path, dict[str, Any]] = {}
    todo = []
    for lv, seed in jobs:
        data_dir = data_dirs[(lv.label, seed)]
        det_dir = out / "detections" / slug(lv.label) / f"seed{seed}"
        frame_rate = max(1, round(BASE_FRAME_RATE / lv.stride))
        for tracker in cfg.trackers:
            run_dir = out / "runs" / slug(lv.label) / f"seed{seed}" / tracker
            tcfg, use_chain = tracker_config(tracker), TRACKER_PRESETS[tracker]
            run_fp = fingerprint_of("sweep-run", det_fps[(lv.label, seed)], tcfg, use_chain, frame_rate,
                                    cfg.protocol, cfg.classes)
            if is_done(run_dir, run_fp) and (run_dir / "metrics.json").is_file():
                metrics_of[run_dir] = json.loads((run_dir / "metrics.json").read_text())
                counts["reused_runs"] += 1
                continue
            todo.append(Task(f"score-{tag[(lv.label, seed)]}-{tracker}", _score_task, (run_dir,),
                             (det_dir, data_dir, tcfg, use_chain, frame_rate, cfg),
                             num_cpus=1.0))
            pending_manifest[run_dir] = {"fingerprint": run_fp, "status": "done", "tracker": tracker,
                                         "frame_rate": frame_rate, "use_chain": use_chain,
                                         "chain_mode": tcfg.chain_mode}
    for task, metrics in executor.run(todo, desc=f"sweep {cfg.factor}: track and score", progress=progress):
        run_dir = task.outputs[0]
        metrics_of[run_dir] = metrics
        write_manifest(run_dir, pending_manifest.pop(run_dir))
        counts["tracked"] += 1

    rows: list[dict[str, Any]] = []
    for lv, seed in jobs:  # the plan's order, whatever order the tasks finished in
        det_dir = out / "detections" / slug(lv.label) / f"seed{seed}"
        chars = read_manifest(det_dir).get("characteristics") or _level_characteristics(data_dirs[(lv.label, seed)])
        chars = {k: float("nan") if v is None else float(v) for k, v in chars.items()}
        for tracker in cfg.trackers:
            metrics = metrics_of[out / "runs" / slug(lv.label) / f"seed{seed}" / tracker]
            row = {"factor": cfg.factor, "level": lv.label, "seed": seed, "tracker": tracker, "level_x": lv.x}
            row.update({m: _metric(metrics, m) for m in SWEEP_METRICS})
            row.update(chars)
            rows.append(row)

    runs = pd.DataFrame(rows)
    summary = summarize_sweep(runs)
    files = [out / "sweep.csv", out / "summary.csv", out / "sweep.md", out / "sweep.json"]
    from mttjdt.fileio import atomic_write

    with atomic_write(files[0]) as fh:
        runs.to_csv(fh, index=False, float_format="%.6g")
    with atomic_write(files[1]) as fh:
        summary.to_csv(fh, index=False, float_format="%.6g")
    atomic_write_text(files[2], format_sweep_md(summary, cfg, f, detector.path.name, detector.choice.line()))
    atomic_write_text(files[3], json.dumps(jsonable({"config": cfg, "weights": str(detector.path),
                                                      "engine": detector.choice.line(), "counts": counts}), indent=2))
    if cfg.plots:
        plot = out / "plots" / f"{cfg.factor}.png"
        write_sweep_plot(summary, f, plot)
        files.append(plot)
    return SweepResult(runs=runs, summary=summary, files=files, counts=counts)


def _evaluate(data_dir: Path, res_dir: Path, cfg: SweepConfig) -> dict[str, Any]:
    from mttjdt.eval import evaluate

    res = evaluate(data_dir, res_dir, protocol=cfg.protocol, classes=cfg.classes)
    return dict(res.overall)


def _metric(metrics: dict[str, Any], name: str) -> float:
    v = metrics.get(name)
    return float(v) if v is not None else float("nan")


# The task functions (module level, so that Ray can send them to its workers). Each gets its output folders first.
def _synth_task(out_dirs, synth_cfg, seed: int, workers: int) -> None:
    from mttjdt.data.synth import generate_split

    generate_split(out_dirs[0] / "split", synth_cfg, seed=seed, progress=False, workers=workers)


def _detect_task(out_dirs, cfg: SweepConfig, data_dir: Path, progress: bool) -> dict[str, float]:
    """Detect every sequence of ``data_dir`` into ``out_dirs[0]``; return the split's measured characteristics."""
    _Detector(cfg).detect_split(data_dir, out_dirs[0], progress)
    return _level_characteristics(data_dir)


def _score_task(out_dirs, det_dir: Path, data_dir: Path, tcfg, use_chain: bool, frame_rate: int,
                cfg: SweepConfig) -> dict[str, Any]:
    from mttjdt.studies.ablate.stages import retrack_dir

    (run_dir,) = out_dirs
    res_dir = run_dir / "results"
    res_dir.mkdir(parents=True, exist_ok=True)
    for stale in res_dir.glob("*.txt"):
        stale.unlink()
    retrack_dir(det_dir, res_dir, tcfg, use_chain, frame_rate=frame_rate)
    metrics = _evaluate(data_dir, res_dir, cfg)
    atomic_write_text(run_dir / "metrics.json", json.dumps(jsonable(metrics), indent=2))
    return metrics

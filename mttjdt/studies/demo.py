"""The main job: synthesize the benchmark, fine-tune the packaged model (or train from scratch), choose per-class
thresholds on a validation split, track the held-out split, evaluate, record.

Stages (each resumable and skipped when its output is already there, so an interrupted ``mttjdt demo``
continues where it stopped):

1. the benchmark preset's ``train``/``val`` splits and a small ``tune`` split (other sequences, same settings)
   that chooses the per-class detection thresholds (never the reported ``val`` split);
2. unless ``from_scratch``: the packaged model as shipped tracks ``val`` (``results_packaged/``);
3. training: fine-tuning the packaged model (``--init-weights``, a fresh schedule) or the CPU config from zero,
   for ``train_seconds``;
4. per-class thresholds for the trained model, chosen on ``tune`` and stored in its checkpoint; then, when
   fine-tuning (``keep_better_on_tune``), both models track ``tune`` and the one with the higher MOTA there is
   the one reported;
5. tracking ``val`` with that model (``results/``; the packaged model's own results when it was kept), the
   official evaluation, ``metrics.md`` with the packaged and the reported model side by side and the change in
   MOTA / IDF1 with its sign, and a Rerun recording of the first held-out sequence.

Tracking and training run in the precision this machine runs best (``precision="auto"``,
:mod:`mttjdt.precision`): bf16 autocast where bf16 is native (AMX: 3.5x faster than fp32, MOTA within 0.5
points of it), fp32 where it is emulated (AVX2 only: bf16 would be 6-8x slower). The choice is the run's first
line and is recorded in ``metrics.json`` and ``metrics.md`` with the tracking speed.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from mttjdt.fileio import atomic_write_text

__all__ = ["DemoConfig", "run_demo"]


@dataclass(frozen=True)
class DemoConfig:
    """Settings of ``mttjdt demo``."""

    #: Synthetic benchmark preset (``mttjdt.data.synth.make_benchmark``): "demo" (default), "ci" or "tiny".
    benchmark: str = "demo"
    #: Processes that render the benchmark (byte-identical output for any number).
    synth_workers: int = 2
    #: Seed of the benchmark and of training.
    seed: int = 0
    #: Seed of training alone (None = ``seed``): another draw of the fine-tune on the same benchmark, so that runs
    #: pair with the packaged model's score on the same held-out split (``scripts/finetune_recipe.py``).
    train_seed: int | None = None
    #: Training time budget in seconds, at most (see ``total_seconds``).
    train_seconds: float = 600.0
    #: Wall-clock target of the whole demo (0 = none: train for ``train_seconds``). When fine-tuning, the training
    #: budget is what this leaves after the stages before it, less the measured cost of the stages after it (the
    #: tracking speed of stage 2 times the frames still to track), between ``min_train_seconds`` and
    #: ``train_seconds``. On an AMX machine the full 600 s fit; on an AVX2-only one, where fp32 tracking is ~4x
    #: slower, training gets less, so the demo still ends in ~15 minutes (what a fine-tune of that length does to
    #: the packaged model: docs/finetune/).
    total_seconds: float = 840.0
    min_train_seconds: float = 60.0
    #: Train the CPU config from zero instead of fine-tuning the packaged model.
    from_scratch: bool = False
    #: The packaged model to start from (``mttjdt models``); "" = the default one.
    pretrained: str = ""
    #: Peak learning rate of fine-tuning (the CPU config's 1e-3 is for training from zero; a fresh cosine
    #: schedule from a lower peak keeps what the packaged model learned). Ignored with ``from_scratch``.
    finetune_lr: float = 5e-4
    #: What the fine-tune leaves fixed (``TrainConfig.freeze``): "backbone" (default: only the FPN and head
    #: learn), "batchnorm" (the backbone's BatchNorm layers keep the packaged model's statistics and affine
    #: parameters) or "none" (everything learns, which lost MOTA on the demo's held-out split at every learning
    #: rate measured; the rows: docs/finetune/). Ignored with ``from_scratch`` (which trains everything).
    finetune_freeze: Literal["none", "batchnorm", "backbone"] = "backbone"
    #: Share of the fine-tuned weights in the model the demo tracks with: 1 = the fine-tuned weights as trained;
    #: below 1 every weight is ``mix * fine-tuned + (1 - mix) * packaged`` (``mttjdt.train.interpolate``, WiSE-FT);
    #: 0 would be the packaged model. Lowering it keeps more of the packaged model. Default 0.5, the midpoint
    #: (measured against 1 on the same fine-tuned weights: docs/finetune/). Ignored with ``from_scratch``.
    finetune_mix: float = 0.5
    #: Weight EMA decay of the demo's training (``TrainConfig.ema_decay``); model.pt holds the average.
    ema_decay: float = 0.998
    #: Per-class score thresholds of the fine-tuned model: "packaged" (default) keeps those of the packaged model
    #: it starts from (chosen on that model's own validation split); "tune" chooses them again on the ``tune``
    #: split. Measured on the demo (AVX2 kind, demo val): thresholds chosen again on the 4 x 30-frame tune split
    #: cost the packaged model itself 3.0 MOTA points (41.5% -> 38.5%), and a fine-tune at lr 3e-5 scored 37.5%
    #: with them against 40.5% with the packaged ones (docs/finetune/). From scratch there are none to keep: "tune".
    fine_tune_thresholds: Literal["packaged", "tune"] = "packaged"
    #: Sequences and frames of the ``tune`` split that chooses between the fine-tuned and the packaged model (and
    #: the per-class thresholds, from scratch or with ``fine_tune_thresholds="tune"``; at most the val split's
    #: frames per sequence). 0 sequences = no per-class thresholds.
    tune_sequences: int = 4
    tune_frames: int = 30
    #: Precision of tracking and training: "auto" (bf16 where native, else fp32; see mttjdt.precision),
    #: "fp32" or "bf16" (an explicit choice always wins, e.g. bf16 on a CPU that emulates it: 6-8x slower).
    precision: Literal["auto", "fp32", "bf16"] = "auto"
    #: Tracker preset used on the held-out split.
    tracker_preset: Literal["mttjdt", "bytetrack"] = "mttjdt"
    #: Evaluation protocol and class set (the paper reports all 10 classes under the official rules).
    protocol: Literal["visdrone", "mot"] = "visdrone"
    classes: Literal["all", "challenge"] = "all"
    #: Write a Rerun recording of the first held-out sequence.
    record: bool = True
    #: After fine-tuning, track the ``tune`` split with the fine-tuned and with the packaged model and report the
    #: one with the higher MOTA there (never chosen on the reported split): a fine-tune that lowers the tune
    #: score is not shipped as the demo's result. False = always report the fine-tuned model.
    keep_better_on_tune: bool = True
    #: MOTA (a fraction) by which the fine-tuned model must beat the packaged one on the ``tune`` split to be
    #: reported: the packaged model is the incumbent, and a 120-frame tune split cannot tell apart differences of
    #: a few tenths of a point (the demo on the AVX2 kind, fifteenth session: fine-tuned 66.9% vs packaged 66.8% on
    #: tune, then -3.1 MOTA on the held-out split). Raising it keeps the packaged model more often.
    min_tune_gain: float = 0.01

    def __post_init__(self):
        if self.train_seconds <= 0 or self.min_train_seconds <= 0 or self.total_seconds < 0:
            raise ValueError("train_seconds and min_train_seconds must be > 0 and total_seconds >= 0")
        if self.finetune_lr <= 0 or not 0 <= self.ema_decay < 1:
            raise ValueError("finetune_lr must be > 0 and ema_decay in [0, 1)")
        if not 0 <= self.min_tune_gain < 1:
            raise ValueError("min_tune_gain must be in [0, 1) (a MOTA fraction)")
        if self.tune_sequences < 0 or self.tune_frames < 2:
            raise ValueError("tune_sequences must be >= 0 and tune_frames >= 2")
        if self.fine_tune_thresholds not in ("packaged", "tune"):
            raise ValueError(f"fine_tune_thresholds must be 'packaged' or 'tune', got {self.fine_tune_thresholds!r}")
        if self.precision not in ("auto", "fp32", "bf16"):
            raise ValueError(f"precision must be 'auto', 'fp32' or 'bf16', got {self.precision!r}")
        if not 0 < self.finetune_mix <= 1:
            raise ValueError(f"finetune_mix must lie in (0, 1], got {self.finetune_mix}")
        from mttjdt.train.config import FREEZE_MODES

        if self.finetune_freeze not in FREEZE_MODES:
            raise ValueError(f"finetune_freeze must be one of {FREEZE_MODES}, got {self.finetune_freeze!r}")


def run_demo(out_dir: str | Path, cfg: DemoConfig = DemoConfig(), progress: bool = True,
             log=print) -> dict[str, Any]:
    """Run the whole pipeline into ``out_dir``; return a summary (paths and the OVERALL metrics)."""
    from mttjdt.config import apply_overrides
    from mttjdt.data.synth import generate_split, make_benchmark, preset_configs
    from mttjdt.data.visdrone import open_split
    from mttjdt.train.config import named_config
    from mttjdt.train.loop import train
    from mttjdt.model import load_checkpoint
    from mttjdt.model.zoo import default_model_name, model_card, resolve_weights

    out = Path(out_dir)
    start = time.perf_counter()
    choice = _engine_choice(cfg)
    log(choice.line())
    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}
    n_stages = 5

    t0 = time.perf_counter()
    data_root = out / "data"
    log(f"[1/{n_stages}] synthetic benchmark '{cfg.benchmark}' -> {data_root}")
    make_benchmark(data_root, cfg.benchmark, seed=cfg.seed, progress=progress, workers=cfg.synth_workers)
    train_split, val_split, tune_split = data_root / "train", data_root / "val", None
    if cfg.tune_sequences:
        _, val_cfg = preset_configs(cfg.benchmark)
        tune_cfg = dataclasses.replace(val_cfg, split_name="tune", num_sequences=cfg.tune_sequences,
                                       num_frames=min(cfg.tune_frames, val_cfg.num_frames))
        tune_split = data_root / "tune"
        generate_split(tune_split, tune_cfg, seed=cfg.seed, progress=progress, workers=cfg.synth_workers)
    timings["synthesize_s"] = time.perf_counter() - t0
    split = open_split(val_split)

    packaged = None
    if not cfg.from_scratch:
        name = cfg.pretrained or default_model_name()
        card = model_card(name)
        packaged = {"name": name, "path": resolve_weights(name), "card": card}
        t0 = time.perf_counter()
        log(f"[2/{n_stages}] the packaged model '{name}' as shipped tracks the held-out split -> "
            f"{out / 'results_packaged'}")
        _track(packaged["path"], split, out / "results_packaged", choice, cfg, progress)
        packaged["result"] = _evaluate(val_split, out / "results_packaged", cfg)
        timings["track_packaged_s"] = time.perf_counter() - t0
    else:
        log(f"[2/{n_stages}] --from-scratch: no packaged model")

    t0 = time.perf_counter()
    run_dir = out / "train"
    model_path = run_dir / "model.pt"
    if model_path.is_file():
        log(f"[3/{n_stages}] training: reusing {model_path}")
    else:
        budget = cfg.train_seconds
        keep_thresholds = packaged is not None and cfg.fine_tune_thresholds == "packaged"
        # the thresholds' pass (unless kept), then both models for the choice
        tune_passes = (0 if keep_thresholds else 1) + (2 if cfg.keep_better_on_tune else 0)
        if packaged is not None and cfg.total_seconds:
            budget = fine_tune_budget(cfg, time.perf_counter() - start, timings.get("track_packaged_s", 0.0),
                                      _frames(split), tune_passes * _frames(open_split(tune_split)) if tune_split
                                      else 0)
        train_seed = cfg.seed if cfg.train_seed is None else cfg.train_seed
        base = {"time_budget_s": budget, "seed": train_seed, "ema_decay": cfg.ema_decay,
                "precision": cfg.precision}  # training makes the same choice (and says so)
        if packaged is None:
            log(f"[3/{n_stages}] training the CPU config from scratch for {cfg.train_seconds:.0f} s -> {run_dir}")
            train_cfg = apply_overrides(named_config("cpu"), base)
            train(train_split, run_dir, train_cfg, resume=True, progress_bar=progress)
        else:
            log(f"[3/{n_stages}] fine-tuning '{packaged['name']}' for {budget:.0f} s -> {run_dir}")
            from mttjdt.config import from_dict
            from mttjdt.model.config import ModelConfig

            model_cfg = from_dict(ModelConfig, packaged["card"]["model_config"], where="model card: model_config.")
            overrides = {**base, "lr": cfg.finetune_lr, "freeze": cfg.finetune_freeze}
            train_cfg = dataclasses.replace(apply_overrides(named_config("cpu"), overrides), model=model_cfg)
            train(train_split, run_dir, train_cfg, resume=True, progress_bar=progress,
                  init_weights=packaged["path"])
    if packaged is not None and cfg.finetune_mix < 1 and "interpolated" not in load_checkpoint(model_path)[2]:
        from mttjdt.train.interpolate import interpolate_checkpoint

        log(f"      weights: {cfg.finetune_mix:g} x fine-tuned + {1 - cfg.finetune_mix:g} x packaged (WiSE-FT)")
        interpolate_checkpoint(model_path, packaged["path"], cfg.finetune_mix)
    timings["train_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    _, _, extra = load_checkpoint(model_path)
    if "postprocess" in extra:
        log(f"[4/{n_stages}] per-class thresholds: reusing those in {model_path}")
    elif packaged is not None and cfg.fine_tune_thresholds == "packaged":
        log(f"[4/{n_stages}] per-class thresholds: the packaged model's (chosen on its own validation split)")
        _keep_thresholds(model_path, packaged["path"])
    elif tune_split is not None:
        log(f"[4/{n_stages}] choosing per-class thresholds on {tune_split} (not the reported split)")
        _tune_thresholds(model_path, tune_split, out / "tune_detections", choice, cfg, progress)
    else:
        log(f"[4/{n_stages}] no tune split: no per-class thresholds")
    selection = None
    if packaged is not None and tune_split is not None and cfg.keep_better_on_tune:
        selection = _select_on_tune(model_path, packaged, open_split(tune_split), out, choice, cfg, progress)
        log(f"      tune split MOTA: fine-tuned {100 * selection['fine_tuned']['MOTA']:.1f}%, packaged "
            f"{100 * selection['packaged']['MOTA']:.1f}% -> reporting the {selection['kept']} model")
    timings["thresholds_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    res_dir = out / "results"
    log(f"[5/{n_stages}] tracking the held-out split -> {res_dir}; evaluating ({cfg.protocol} protocol, "
        f"{cfg.classes} classes)")
    kept_packaged = selection is not None and selection["kept"] == "packaged"
    if kept_packaged:  # the same model, thresholds and tracker as stage 2: its results, not a second pass
        _copy_results(out / "results_packaged", res_dir)
    else:
        _track(model_path, split, res_dir, choice, cfg, progress)
    result = _evaluate(val_split, res_dir, cfg)
    speed = tracking_speed(res_dir)
    result.write_json(out / "metrics.json", extra={"engine": choice.to_dict(), "tracking_speed": speed})
    result.write_csv(out / "metrics.csv")
    trained_label = "trained from scratch" if packaged is None else f"fine-tuned from {packaged['name']}"
    if kept_packaged:
        trained_label = f"packaged model `{packaged['name']}` kept (fine-tuning lowered MOTA on the tune split)"
    change = None if packaged is None else {k: float(result.overall[k]) - float(packaged["result"].overall[k])
                                            for k in ("MOTA", "IDF1", "HOTA") if k in result.overall}
    md = (_metrics_markdown(result, trained_label, packaged) + _change_markdown(change, selection)
          + _engine_markdown(choice, speed))
    atomic_write_text(out / "metrics.md", md)
    timings["track_evaluate_s"] = time.perf_counter() - t0

    rrd = None
    if cfg.record:
        t0 = time.perf_counter()
        rrd = out / "demo.rrd"
        seq = split.sequences[0]
        log(f"      recording {seq.name} -> {rrd}")
        _record(rrd, seq, res_dir, cfg)
        timings["record_s"] = time.perf_counter() - t0

    summary = {
        "overall": result.overall,
        "packaged": None if packaged is None else {"name": packaged["name"], "overall": packaged["result"].overall},
        "metrics_md": str(out / "metrics.md"),
        "metrics_json": str(out / "metrics.json"),
        "results": str(res_dir),
        "checkpoint": str(packaged["path"] if kept_packaged else model_path),
        "fine_tuned_checkpoint": None if packaged is None else str(model_path),
        # reported minus packaged on the held-out split (fractions; 0 when the packaged model was kept)
        "change": change,
        "selection": selection,
        "recording": None if rrd is None else str(rrd),
        "timings_s": timings,
        "engine": choice.to_dict(),
        "tracking_speed": speed,
    }
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))
    return summary


def _frames(split) -> int:
    return sum(s.num_frames for s in split.sequences)


def fine_tune_budget(cfg: DemoConfig, elapsed_s: float, track_s: float, val_frames: int, tune_frames: int) -> float:
    """Seconds of fine-tuning that keep the demo within ``cfg.total_seconds``: what is left after ``elapsed_s``,
    less the stages still to come (tracking the tune and val frames again at the speed stage 2 measured,
    ``track_s`` for ``val_frames``, plus a tenth for evaluation and recording), clipped to
    [``min_train_seconds``, ``train_seconds``]."""
    per_frame = track_s / max(val_frames, 1)
    after = 1.1 * per_frame * (val_frames + tune_frames)
    left = cfg.total_seconds - elapsed_s - after
    return float(min(cfg.train_seconds, max(cfg.min_train_seconds, left)))


def _engine_choice(cfg: DemoConfig):
    """The demo's one engine choice (tracking and training), made once from the machine; where the CPU's flags
    cannot tell, the probe times the model the demo starts from."""
    from mttjdt.precision import choose_torch, detect_capabilities

    caps = detect_capabilities()
    model = model_cfg = None
    if cfg.precision == "auto" and not cfg.from_scratch and caps.avx512_bf16 and not caps.amx_bf16:
        # only there does the choice need the probe, so only there is the model read for it
        from mttjdt.model import load_checkpoint
        from mttjdt.model.zoo import default_model_name

        model, model_cfg, _ = load_checkpoint(cfg.pretrained or default_model_name())
    return choose_torch(cfg.precision, model, model_cfg, caps=caps)


def _online(weights: Path, choice, cfg: DemoConfig):
    from mttjdt.infer.stream import OnlineTracker, TorchBackend, config_fingerprint
    from mttjdt.model import load_checkpoint, postprocess_config_for
    from mttjdt.tracking import preset

    model, model_cfg, extra = load_checkpoint(weights)
    backend = TorchBackend(model, model_cfg, precision=choice.precision, tuned_postprocess=extra.get("postprocess"))
    post_cfg = postprocess_config_for(model_cfg, tuned=backend.tuned_postprocess)
    tracker_cfg = preset(cfg.tracker_preset)
    fp = config_fingerprint(model_cfg, post_cfg, tracker_cfg,
                            extra={"model_mtime": Path(weights).stat().st_mtime, "precision": choice.precision})
    return OnlineTracker(backend, post_cfg, tracker_cfg), fp


def _track(weights: Path, split, res_dir: Path, choice, cfg: DemoConfig, progress: bool) -> None:
    from mttjdt.infer.stream import track_sources
    from mttjdt.infer.sources import from_sequence

    online, fp = _online(weights, choice, cfg)
    track_sources([from_sequence(s) for s in split.sequences], online, res_dir, fp, progress=progress)


def tracking_speed(res_dir: Path) -> dict[str, float]:
    """Median per-frame milliseconds by stage over the sequences in ``res_dir/manifest.json`` (written by
    ``track_sources``), their sum ``total_ms`` and ``fps`` (frames a second of the preprocessing, network, decoding
    and tracker; reading frames excluded), and with the read ``e2e_fps`` (the wait for each frame, which a reader
    thread overlaps with the network, added). Empty when nothing was tracked."""
    try:
        done = json.loads((Path(res_dir) / "manifest.json").read_text()).get("done", {})
    except (OSError, ValueError):
        return {}
    per_seq = [v["median_ms"] for v in done.values() if v.get("median_ms")]
    if not per_seq:
        return {}
    import numpy as np

    stages = sorted(set().union(*per_seq))
    out = {f"{k}_ms": float(np.median([m[k] for m in per_seq if k in m])) for k in stages}
    out["total_ms"] = float(sum(v for k, v in out.items() if k != "read_ms"))
    out["fps"] = 1000.0 / out["total_ms"] if out["total_ms"] > 0 else 0.0
    if "read_ms" in out:
        e2e = out["total_ms"] + out["read_ms"]
        out["e2e_fps"] = 1000.0 / e2e if e2e > 0 else 0.0
    return out


def _engine_markdown(choice, speed: dict[str, float]) -> str:
    lines = ["\n## Engine and tracking speed\n", f"- {choice.line()}"]
    if speed:
        parts = ", ".join(f"{k[:-3]} {v:.1f} ms" for k, v in speed.items()
                          if k.endswith("_ms") and k not in ("total_ms", "read_ms"))
        lines.append(f"- median per frame: {parts}; total {speed['total_ms']:.1f} ms = **{speed['fps']:.1f} "
                     "frames/s** (frame reading excluded)")
        if "e2e_fps" in speed:
            lines.append(f"- with the wait for each frame's read ({speed['read_ms']:.1f} ms; a reader thread "
                         f"overlaps the rest with the network): {speed['e2e_fps']:.1f} frames/s end to end")
    return "\n".join(lines) + "\n"


def _evaluate(val_split: Path, res_dir: Path, cfg: DemoConfig):
    from mttjdt.eval import evaluate

    return evaluate(val_split, res_dir, protocol=cfg.protocol, classes=cfg.classes)


def _select_on_tune(model_path: Path, packaged: dict, tune, out: Path, choice, cfg: DemoConfig,
                    progress: bool) -> dict[str, Any]:
    """Track the tune split with the fine-tuned model (its tuned thresholds) and the packaged one (its card's);
    ``kept``: ``"fine-tuned"`` only when its MOTA there beats the packaged model's by at least
    ``cfg.min_tune_gain``, else ``"packaged"`` (the incumbent)."""
    scores = {}
    for key, weights, res in (("fine_tuned", model_path, out / "tune_results"),
                              ("packaged", packaged["path"], out / "tune_results_packaged")):
        _track(weights, tune, res, choice, cfg, progress)
        o = _evaluate(tune.root, res, cfg).overall
        scores[key] = {k: float(o[k]) for k in ("MOTA", "IDF1", "HOTA") if k in o}
    gain = scores["fine_tuned"]["MOTA"] - scores["packaged"]["MOTA"]
    kept = "fine-tuned" if gain >= cfg.min_tune_gain else "packaged"
    return {**scores, "kept": kept, "split": str(tune.root), "min_gain": cfg.min_tune_gain}


def _copy_results(src: Path, dst: Path) -> None:
    """The result files (and the speed manifest) of one tracking run as another's, each written atomically."""
    from mttjdt.fileio import atomic_write_bytes

    for p in sorted(Path(src).iterdir()):
        if p.is_file() and (p.suffix == ".txt" or p.name == "manifest.json"):
            target, data = Path(dst) / p.name, p.read_bytes()
            if not (target.is_file() and target.read_bytes() == data):  # a rerun leaves a current copy alone
                atomic_write_bytes(target, data)


def _change_markdown(change: dict[str, float] | None, selection: dict[str, Any] | None) -> str:
    """The held-out change (reported minus packaged) with its sign, and the tune-split choice behind it."""
    if change is None:
        return ""
    txt = ", ".join(f"{k} {100 * v:+.1f}" for k, v in change.items())
    out = f"\n**Change against the packaged model on the held-out split** (points): {txt}.\n"
    if selection is not None:
        out += (f"Chosen on the tune split (`{selection['split']}`, never the reported one): MOTA fine-tuned "
                f"{100 * selection['fine_tuned']['MOTA']:.1f}% vs packaged {100 * selection['packaged']['MOTA']:.1f}%"
                f" (the fine-tuned one must gain {100 * selection['min_gain']:.1f} points) -> the "
                f"{selection['kept']} model is reported.\n")
    return out


def _keep_thresholds(model_path: Path, packaged_path: Path) -> None:
    """Give the fine-tuned checkpoint the packaged model's per-class thresholds (``extra["postprocess"]``, rewritten
    atomically); a packaged model without them leaves the fine-tuned one without them too."""
    from mttjdt.model import load_checkpoint, save_checkpoint

    _, _, packaged_extra = load_checkpoint(packaged_path)
    if "postprocess" not in packaged_extra:
        return
    model, model_cfg, extra = load_checkpoint(model_path)
    save_checkpoint(model_path, model, model_cfg, {**extra, "postprocess": packaged_extra["postprocess"],
                                                   "thresholds_from": str(packaged_path)})


def _tune_thresholds(model_path: Path, tune_split: Path, det_dir: Path, choice, cfg: DemoConfig,
                     progress: bool) -> None:
    """Choose the per-class thresholds on the tune split and store them in the checkpoint
    (``extra["postprocess"]``, rewritten atomically)."""
    from mttjdt.train.thresholds import thresholds_for_checkpoint
    from mttjdt.model import load_checkpoint, save_checkpoint

    thresholds, _ = thresholds_for_checkpoint(model_path, tune_split, det_dir, precision=choice.precision,
                                              tracker_preset=cfg.tracker_preset, progress=progress)
    model, model_cfg, extra = load_checkpoint(model_path)
    save_checkpoint(model_path, model, model_cfg, {**extra, "postprocess": {"class_score_thresholds": list(thresholds)},
                                                   "thresholds_from": str(tune_split)})


#: Metrics that are rates (fractions in the table; printed in percent like the paper's tables).
RATE_METRICS = frozenset({"IDF1", "IDP", "IDR", "Rcll", "Prcn", "MOTA", "MOTP", "HOTA", "DetA", "AssA", "LocA"})


def _metrics_markdown(result, trained_label: str, packaged: dict | None) -> str:
    """metrics.md: OVERALL of the packaged model (as shipped) and of the trained one side by side, then the
    trained model's per-sequence table."""
    import pandas as pd

    rows = {}
    if packaged is not None:
        rows[f"packaged model `{packaged['name']}` as shipped"] = packaged["result"].overall
    rows[f"{trained_label} (`train/model.pt`)"] = result.overall
    head = pd.DataFrame.from_dict(rows, orient="index")[list(result.table().columns)]
    return ("## OVERALL (held-out split, {} protocol, {} classes)\n\n".format(result.protocol, result.classes)
            + _markdown(head, first="model") + "\n## Per sequence: " + trained_label + "\n\n"
            + _markdown(result.table()))


def _markdown(table, first: str = "sequence") -> str:
    """A metrics table as GitHub-flavoured markdown: rates in percent, counts as integers."""
    import math

    cols = [str(c) for c in table.columns]
    lines = ["| " + " | ".join([first, *cols]) + " |", "|" + "---|" * (len(cols) + 1)]
    for idx, row in table.iterrows():
        cells = []
        for col, v in zip(cols, row.tolist()):
            if v is None or (isinstance(v, float) and math.isnan(v)):
                cells.append("-")
            elif col in RATE_METRICS:
                cells.append(f"{100 * float(v):.1f}%")
            else:
                cells.append(f"{int(round(float(v))):,}")
        lines.append("| " + " | ".join([str(idx), *cells]) + " |")
    return "\n".join(lines) + "\n"


def _record(rrd: Path, seq, res_dir: Path, cfg: DemoConfig) -> None:
    import pandas as pd

    import viewer
    from mttjdt.data.visdrone import read_result_rows
    from mttjdt.eval import event_log

    rows = read_result_rows(res_dir / f"{seq.name}.txt")
    events_path = res_dir / f"{seq.name}.events.csv"
    events = pd.read_csv(events_path) if events_path.is_file() else None
    errors = event_log(seq.annotations().rows, rows, seq.width, seq.height, protocol=cfg.protocol,
                       classes=cfg.classes)
    viewer.record_sequence(rrd, seq, rows, events_df=events, eval_events_df=errors)

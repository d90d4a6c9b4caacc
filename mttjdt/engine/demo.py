"""The main job: synthesize the benchmark, train the CPU config, track the held-out split, evaluate, record.

Every stage is resumable and skipped when its output is already there (the benchmark manifest, the training run's
``model.pt``, the tracking manifest), so an interrupted ``mttjdt demo`` continues where it stopped.
"""

from __future__ import annotations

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
    #: Training time budget in seconds for the CPU config (the whole demo stays under ~15 minutes on 2 cores).
    train_seconds: float = 600.0
    #: Tracker preset used on the held-out split.
    tracker_preset: Literal["mttjdt", "bytetrack"] = "mttjdt"
    #: Evaluation protocol and class set (the paper reports all 10 classes under the official rules).
    protocol: Literal["visdrone", "mot"] = "visdrone"
    classes: Literal["all", "challenge"] = "all"
    #: Write a Rerun recording of the first held-out sequence.
    record: bool = True

    def __post_init__(self):
        if self.train_seconds <= 0:
            raise ValueError("train_seconds must be > 0")


def run_demo(out_dir: str | Path, cfg: DemoConfig = DemoConfig(), progress: bool = True,
             log=print) -> dict[str, Any]:
    """Run the whole pipeline into ``out_dir``; return a summary (paths and the OVERALL metrics)."""
    from mttjdt.config import apply_overrides
    from mttjdt.data.synth import make_benchmark
    from mttjdt.data.visdrone import open_split
    from mttjdt.engine.infer import OnlineTracker, TorchBackend, config_fingerprint, track_sources
    from mttjdt.engine.sources import from_sequence
    from mttjdt.engine.train import named_config, train
    from mttjdt.eval import evaluate
    from mttjdt.model import load_checkpoint, postprocess_config_for
    from mttjdt.tracking import preset

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}

    t0 = time.perf_counter()
    data_root = out / "data"
    log(f"[1/5] synthetic benchmark '{cfg.benchmark}' -> {data_root}")
    make_benchmark(data_root, cfg.benchmark, seed=cfg.seed, progress=progress, workers=cfg.synth_workers)
    train_split, val_split = data_root / "train", data_root / "val"
    timings["synthesize_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    run_dir = out / "train"
    model_path = run_dir / "model.pt"
    if model_path.is_file():
        log(f"[2/5] training: reusing {model_path}")
    else:
        log(f"[2/5] training the CPU config for {cfg.train_seconds:.0f} s -> {run_dir}")
        train_cfg = apply_overrides(named_config("cpu"), {"time_budget_s": cfg.train_seconds, "seed": cfg.seed})
        train(train_split, run_dir, train_cfg, resume=True, progress_bar=progress)
    timings["train_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    res_dir = out / "results"
    log(f"[3/5] tracking the held-out split -> {res_dir}")
    model, model_cfg, _ = load_checkpoint(model_path)
    backend = TorchBackend(model, model_cfg)
    post_cfg = postprocess_config_for(model_cfg)
    tracker_cfg = preset(cfg.tracker_preset)
    split = open_split(val_split)
    online = OnlineTracker(backend, post_cfg, tracker_cfg)
    fp = config_fingerprint(model_cfg, post_cfg, tracker_cfg, extra={"model_mtime": model_path.stat().st_mtime})
    track_sources([from_sequence(s) for s in split.sequences], online, res_dir, fp, progress=progress)
    timings["track_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    log(f"[4/5] evaluating ({cfg.protocol} protocol, {cfg.classes} classes)")
    result = evaluate(val_split, res_dir, protocol=cfg.protocol, classes=cfg.classes)
    result.write_json(out / "metrics.json")
    result.write_csv(out / "metrics.csv")
    table = result.table()
    atomic_write_text(out / "metrics.md", _markdown(table))
    timings["evaluate_s"] = time.perf_counter() - t0

    rrd = None
    if cfg.record:
        t0 = time.perf_counter()
        rrd = out / "demo.rrd"
        seq = split.sequences[0]
        log(f"[5/5] recording {seq.name} -> {rrd}")
        _record(rrd, seq, res_dir, cfg)
        timings["record_s"] = time.perf_counter() - t0

    summary = {
        "overall": result.overall,
        "metrics_md": str(out / "metrics.md"),
        "metrics_json": str(out / "metrics.json"),
        "results": str(res_dir),
        "checkpoint": str(model_path),
        "recording": None if rrd is None else str(rrd),
        "timings_s": timings,
    }
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))
    return summary


#: Metrics that are rates (fractions in the table; printed in percent like the paper's tables).
RATE_METRICS = frozenset({"IDF1", "IDP", "IDR", "Rcll", "Prcn", "MOTA", "MOTP", "HOTA", "DetA", "AssA", "LocA"})


def _markdown(table) -> str:
    """The metrics table as GitHub-flavoured markdown: rates in percent, counts as integers."""
    import math

    cols = [str(c) for c in table.columns]
    lines = ["| " + " | ".join(["sequence", *cols]) + " |", "|" + "---|" * (len(cols) + 1)]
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

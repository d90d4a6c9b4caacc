"""The GPU run end to end within a wall-clock budget: ``scripts/gpu_run.sh OUT_DIR MINUTES``.

Made for a GPU machine lent for a few minutes, with only torch, numpy, scipy, pandas, opencv and tqdm installed
(no venv, no network): the repository is put on ``PYTHONPATH`` and run with ``python3``. Phases, each bounded by
its share of the budget (:class:`GpuRunConfig`) and each recorded in ``OUT_DIR/gpu_run.json`` as soon as it ends:

1. environment - torch, CUDA, GPU, cores, shared memory;
2. synthesis - a training split in chunks (seeds ``train_seed``, ``train_seed + 1``, ...; split name
   ``pretrain``, seeds no evaluation split uses), each chunk sized from the speed of the ones before so that the
   phase ends on time, merged into one split by symbolic links; and a held-out split (seed ``heldout_seed``);
3. training - :func:`mttjdt.train.loop.train` in a child process on CUDA: bf16 autocast, channels_last,
   DataLoader workers (the cores minus ``reserved_cores``), EMA, from the default packaged model when one is
   installed (its model config; lr x ``finetune_lr_factor``) else from scratch with the ``cpu`` config's model.
   A short first stage (``calib_steps``) measures the step time so that a checkpoint lands every
   ``checkpoint_interval_s``; the run then resumes exactly. The parent exports the EMA weights of every new
   checkpoint to ``OUT_DIR/model.pt``, so a kill leaves the latest model. A failed or stalled attempt is
   retried with safer settings (no workers, no channels_last; then no bf16), resuming its checkpoint;
4. evaluation - held-out AP50 per class and mAP50 (:func:`mttjdt.train.loop.evaluate_detections`), then
   streaming tracking and MOTA / IDF1 / HOTA under the official VisDrone protocol (:func:`mttjdt.eval.evaluate`);
5. speed - :mod:`mttjdt.gpu.speed` at 1088 x 608: the network half per frame (fp32, fp32 without TF32,
   bf16, channels_last, one CUDA graph per frame), end to end with decode + soft-NMS + tracker, the paper-sized
   network, and the paper's 77 fps on a T4 (TensorRT) beside them; ``torch.compile`` in its own process, started
   before the evaluation so that it compiles meanwhile (when ``speed.compile_min_s`` is left) and timed last.

Outputs in ``OUT_DIR`` (at most 8 files, each under 16 MiB): ``gpu_run.json`` (every number, settings, phase
times, the command), ``model.pt`` (EMA weights, fp32; left out if it would exceed ``max_out_file_bytes``),
``gpu_run_fp16.pt`` + ``gpu_run_fp16.json`` (the same as a packaged fp16 model with its card,
:func:`mttjdt.train.package.package_model`), ``train_log.jsonl`` (loss terms, lr, step time), and
``gpu_run.log`` (console output, written by the shell script). Data, checkpoints and tracking results go to a
work folder (``--work-dir``; by default a temporary folder, removed at the end unless ``--keep-work``).

``--cpu-smoke`` shrinks every size (:func:`smoke_config`) so that the whole script runs in well under a minute on
a CPU: the test of this module runs it.

This module is the entry point: ``main``, the phase sequence and the budget (:func:`run`). The settings are in
:mod:`mttjdt.gpu.settings`, the budget and record in :mod:`~mttjdt.gpu.record`, the machine (report,
import check, child processes) in :mod:`~mttjdt.gpu.env`, and the phases in :mod:`~mttjdt.gpu.synth`,
:mod:`~mttjdt.gpu.train`, :mod:`~mttjdt.gpu.eval` and :mod:`~mttjdt.gpu.speed_phase`; every
name these had here before is re-exported.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

# The concepts of the run live in sibling modules; every name this module had is re-exported from here.
from mttjdt.gpu.env import (  # noqa: F401
    _ROOT, _child_env, _stop, check_imports, ensure_image_size_reader, environment_report, header_image_size,
)
from mttjdt.gpu.eval import _DeviceModel, evaluate_phase  # noqa: F401
from mttjdt.gpu.record import Budget, RunRecord, _clean, _log, _phase  # noqa: F401
from mttjdt.gpu.settings import BLOCKED_MODULES, REQUIRED_MODULES, GpuRunConfig, smoke_config  # noqa: F401
from mttjdt.gpu.speed import SpeedConfig  # noqa: F401
from mttjdt.gpu.speed_phase import (  # noqa: F401
    _COMPILE_FRAMES, finish_compile_jobs, speed_frames, speed_phase, start_compile_jobs,
)
from mttjdt.gpu.synth import _merge_splits, synthesize  # noqa: F401
from mttjdt.gpu.train import (  # noqa: F401
    _PAIR_OVERHEAD, _PREFETCH, _SHM_SHARE, TRAIN_ATTEMPTS, _median_step_s, _publish_model, _raise_open_file_limit,
    _read_json, export_checkpoint_model, pick_workers, starting_point, train_config_for, train_phase,
    train_worker_main,
)

__all__ = ["GpuRunConfig", "smoke_config", "Budget", "RunRecord", "run", "main", "check_imports",
           "train_config_for", "starting_point", "pick_workers", "export_checkpoint_model", "BLOCKED_MODULES",
           "REQUIRED_MODULES"]


# --------------------------------------------------------------------------------------------------------- run


def _summary(rec: RunRecord) -> dict[str, Any]:
    d = rec.data
    ev = d.get("evaluation", {})
    sp = d.get("speed", {})
    tr = d.get("training", {}).get("result", {})
    nets = {k: v["fps"] for k, v in sp.get("variants", {}).items()
            if "fps" in v and not k.startswith(("paper/", "packaged/"))}
    nets.update({f"compile/{k}": v["fps"] for k, v in sp.get("compile", {}).items()
                 if isinstance(v, dict) and "fps" in v})
    e2e = {k: v["fps"] for k, v in sp.get("end_to_end", {}).items() if "fps" in v}
    paper = {k: v["fps"] for k, v in sp.get("variants", {}).items() if "fps" in v and k.startswith("paper/")}
    best = max(nets, key=nets.get) if nets else None
    return {
        "gpu": d.get("environment", {}).get("gpu"),
        "train_steps": tr.get("steps"), "train_steps_per_s": tr.get("steps_per_s"),
        "train_pairs_per_s": tr.get("pairs_per_s"),
        "mAP50": ev.get("detection", {}).get("mAP50"),
        "MOTA": ev.get("tracking", {}).get("overall", {}).get("MOTA"),
        "IDF1": ev.get("tracking", {}).get("overall", {}).get("IDF1"),
        "HOTA": ev.get("tracking", {}).get("overall", {}).get("HOTA"),
        "network_fps": nets, "best_network": best, "best_network_fps": nets.get(best) if best else None,
        "end_to_end_fps": e2e, "paper_sized_network_fps": paper,
        "packaged_models_network_fps": {k: v["fps"] for k, v in sp.get("variants", {}).items()
                                        if "fps" in v and k.startswith("packaged/")},
        "packaged_models_end_to_end_fps": {k: v.get("end_to_end", {}).get("fps")
                                           for k, v in sp.get("packaged_models", {}).items()},
        "paper_fps_T4_TensorRT": sp.get("paper_anchor", {}).get("fps"),
    }


def run(out_dir: str | Path, minutes: float, cfg: GpuRunConfig | None = None, work_dir: str | Path | None = None,
        keep_work: bool = False, smoke: bool = False, t0: float | None = None, argv: list[str] | None = None) -> dict:
    """The whole GPU run into ``out_dir`` within ``minutes`` of wall clock from ``t0``; returns the record."""
    cfg = cfg or (smoke_config() if smoke else GpuRunConfig())
    budget = Budget(minutes * 60.0, t0)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    work = Path(work_dir) if work_dir else Path(tempfile.mkdtemp(prefix="mttjdt-gpu-run-"))
    work.mkdir(parents=True, exist_ok=True)
    from mttjdt.config import to_dict

    rec = RunRecord(out / "gpu_run.json", {
        "status": "running", "command": " ".join(argv or sys.argv), "minutes": minutes, "budget_s": budget.total_s,
        "smoke": smoke, "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(budget.t0)), "t0": budget.t0,
        "work_dir": str(work), "settings": to_dict(cfg),
    })
    shares = [cfg.synth_share, cfg.train_share, cfg.eval_share, cfg.speed_share]
    ends = [budget.deadline(sum(shares[: i + 1])) for i in range(len(shares))]
    rec.data["phase_deadlines_s"] = {n: round(e - budget.t0, 1) for n, e in zip(("synthesis", "training",
                                                                                  "evaluation", "speed"), ends)}
    env: dict[str, Any] = {}
    with _phase(rec, "environment", budget, ends[0]):
        env = environment_report()
        env["image_size_reader"] = ensure_image_size_reader()
        if not env["cuda_available"]:  # CPU evaluation and timing in this process: threads that win here now
            import torch

            from mttjdt.train.loop import pick_num_threads

            torch.set_num_threads(pick_num_threads())
            env["cpu_threads"] = torch.get_num_threads()
        rec.update("environment", env)
        _log(f"environment: torch {env['torch']}, GPU {env.get('gpu')}, {env['cpu_count']} cores")
    train_dir = heldout = None
    with _phase(rec, "synthesis", budget, ends[0]) as ph:
        data: dict[str, Any] = rec.data.setdefault("data", {})
        train_dir, heldout = synthesize(cfg, work, ends[0], max(1, os.cpu_count() or 1), data)
        ph["train_sequences"] = data["train"]["sequences"]
    model_path = None
    with _phase(rec, "training", budget, ends[1]) as ph:
        if train_dir is None:
            ph["status"] = "skipped"
            ph["reason"] = "no training data"
        else:
            info = rec.data.setdefault("training", {})
            model_path = train_phase(cfg, rec, train_dir, work, out, ends[1], env, info)
            if model_path is None:
                ph["status"] = "failed"
                ph["error"] = "no checkpoint was written"
    compile_jobs: list[dict[str, Any]] = []
    with _phase(rec, "compile start", budget, ends[3]):
        compile_jobs = start_compile_jobs(cfg, model_path, heldout, work, ends[3], rec.data.setdefault("speed", {}))
    with _phase(rec, "evaluation", budget, ends[2]) as ph:
        if model_path is None or heldout is None:
            ph["status"] = "skipped"
            ph["reason"] = "no trained model" if model_path is None else "no held-out split"
        else:
            evaluate_phase(cfg, model_path, heldout, work, ends[2], rec.data.setdefault("evaluation", {}), rec)
            if (out / f"{cfg.package_name}.json").is_file():  # the card gets the held-out scores
                _publish_model(cfg, model_path, out, rec, card={"scores": _clean(rec.data["evaluation"])})
    try:
        with _phase(rec, "speed", budget, ends[3]):
            speed_phase(cfg, model_path, heldout, work, ends[3], rec.data.setdefault("speed", {}), rec, compile_jobs)
    finally:
        for job in compile_jobs:
            _stop(job["proc"], cfg.kill_grace_s)
    phases = rec.data["phases"]
    rec.data["summary"] = _summary(rec)
    rec.data["status"] = "complete" if all(p["status"] == "ok" for p in phases.values()) else "incomplete"
    rec.data["elapsed_s"] = round(budget.elapsed(), 1)
    rec.data.setdefault("files", {})["gpu_run.json"] = {"what": "this record"}
    if (out / "train_log.jsonl").is_file():
        rec.data["files"]["train_log.jsonl"] = {"what": "training log: loss terms, lr, step time every log_every steps"}
    rec.write()
    _log(f"done in {budget.elapsed():.0f} s of {budget.total_s:.0f}: {json.dumps(_clean(rec.data['summary']))}")
    if not keep_work and not work_dir:
        shutil.rmtree(work, ignore_errors=True)
    return rec.data


def main(argv: list[str] | None = None) -> int:
    """``python -m mttjdt.gpu.run OUT_DIR MINUTES [--cpu-smoke] [--work-dir DIR] [--keep-work]
    [--set k=v ...]`` (and the internal ``--train-worker SPEC`` / ``--compile-worker SPEC``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--train-worker"]:
        return train_worker_main(argv[1])
    if argv[:1] == ["--compile-worker"]:
        from mttjdt.gpu.speed import compile_worker_main

        return compile_worker_main(argv[1])
    p = argparse.ArgumentParser(prog="scripts/gpu_run.sh", description=__doc__.split("\n\n")[0])
    p.add_argument("out_dir", help="where gpu_run.json, model.pt, the fp16 package and the logs go")
    p.add_argument("minutes", type=float, help="wall-clock budget of the whole run, minutes")
    p.add_argument("--cpu-smoke", action="store_true", help="tiny sizes everywhere (the CPU test of the script)")
    p.add_argument("--work-dir", help="data, checkpoints and results (default: a temporary folder, removed)")
    p.add_argument("--keep-work", action="store_true", help="keep the temporary work folder")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a GpuRunConfig field (e.g. batch_size=48, speed.frames=300)")
    a = p.parse_args(argv)
    if a.minutes <= 0:
        p.error("MINUTES must be > 0")
    from mttjdt.config import apply_overrides

    cfg = apply_overrides(smoke_config() if a.cpu_smoke else GpuRunConfig(), a.set)
    t0 = os.environ.get("MTTJDT_GPU_RUN_T0")
    run(a.out_dir, a.minutes, cfg, work_dir=a.work_dir, keep_work=a.keep_work, smoke=a.cpu_smoke,
        t0=float(t0) if t0 else None, argv=["scripts/gpu_run.sh", *argv])
    return 0


if __name__ == "__main__":
    sys.exit(main())

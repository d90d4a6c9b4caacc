"""The training phase of the GPU run (:mod:`mttjdt.gpu.run`): the starting point, workers and
TrainConfig of the run, the training child process (``--train-worker``: calibration, then resume), the parent's
fallback ladder (:data:`TRAIN_ATTEMPTS`), and the export of every new checkpoint to ``OUT_DIR/model.pt`` and the
fp16 package."""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
import subprocess
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from mttjdt.gpu.env import _child_env, _stop, ensure_image_size_reader
from mttjdt.gpu.record import Budget, RunRecord, _clean, _log
from mttjdt.gpu.settings import GpuRunConfig

__all__ = ["starting_point", "pick_workers", "train_config_for", "export_checkpoint_model", "train_worker_main",
           "train_phase", "TRAIN_ATTEMPTS"]

#: Bytes of one training pair in a batch beyond its two uint8 crops (targets, boxes), as a fraction of the crops.
_PAIR_OVERHEAD = 0.3
#: Batches each DataLoader worker keeps in flight (torch's default ``prefetch_factor``).
_PREFETCH = 2
#: A worker's batches may use at most this share of the free shared memory (/dev/shm).
_SHM_SHARE = 0.5



def starting_point(use_packaged: bool = True, weights_dir: str | Path | None = None) -> dict[str, Any]:
    """Where training starts: the default packaged model (its file and model config) when one is installed and
    ``use_packaged``, else from scratch (``init_weights`` None, the ``cpu`` config's model)."""
    if use_packaged:
        from mttjdt.model.zoo import list_models

        cards = list_models(weights_dir)
        if cards:
            from mttjdt.config import from_dict
            from mttjdt.model.checkpoint_file import read_checkpoint
            from mttjdt.model.config import ModelConfig

            card = cards[0]
            model_cfg = from_dict(ModelConfig, read_checkpoint(card["path"])["model_config"], where="model_config.")
            return {"init_weights": card["path"], "packaged_model": card["name"], "model_config": model_cfg}
        reason = "no packaged model is installed"
    else:
        reason = "packaged models not used (use_packaged=False)"
    return {"init_weights": None, "packaged_model": None, "model_config": None, "reason": reason}


def pick_workers(cfg: GpuRunConfig, cpu_count: int, shm_free_bytes: int | None) -> int:
    """DataLoader workers: the cores minus ``reserved_cores`` (at most ``max_workers``), fewer when /dev/shm could
    not hold ``_PREFETCH`` batches per worker within ``_SHM_SHARE`` of its free space (0 = load in-process)."""
    n = max(0, min(cfg.max_workers, cpu_count - cfg.reserved_cores))
    if shm_free_bytes is not None:
        batch_bytes = cfg.batch_size * 2 * 3 * cfg.crop_size ** 2 * (1 + _PAIR_OVERHEAD)
        n = min(n, int(_SHM_SHARE * shm_free_bytes // (_PREFETCH * batch_bytes)))
    return max(n, 0)


def train_config_for(cfg: GpuRunConfig, on_gpu: bool, workers: int, budget_s: float, model_cfg=None,
                     finetune: bool = False):
    """The TrainConfig of the run: the ``cpu`` named config with the run's batch, crop, lr, warm-up, EMA, time
    budget, workers and (on a GPU) channels_last, then ``cfg.train_overrides``."""
    from mttjdt.config import apply_overrides
    from mttjdt.train.config import named_config

    base = named_config("cpu")
    lr = min(base.lr * math.sqrt(cfg.batch_size / base.batch_size), cfg.max_lr)
    if finetune:
        lr *= cfg.finetune_lr_factor
    augment = dataclasses.replace(base.pairs.augment, output_size=cfg.crop_size)
    tc = dataclasses.replace(
        base, model=model_cfg if model_cfg is not None else base.model,
        pairs=dataclasses.replace(base.pairs, augment=augment), batch_size=cfg.batch_size, lr=lr,
        warmup_steps=cfg.warmup_steps, ema_decay=cfg.ema_decay, time_budget_s=max(float(budget_s), 1.0),
        max_steps=0, epochs=0, checkpoint_every=cfg.calib_steps, log_every=cfg.log_every, num_workers=workers,
        num_threads=0, channels_last=bool(on_gpu and cfg.channels_last), precision="auto",
    )
    return apply_overrides(tc, list(cfg.train_overrides))


def export_checkpoint_model(last_pt: Path, out_path: Path) -> dict[str, Any]:
    """Write the model of a training checkpoint (its EMA weights when it has them) as a model checkpoint at
    ``out_path`` (atomic); also returns the checkpoint's step, time and loss history."""
    import torch

    from mttjdt.fileio import atomic_write_bytes
    from mttjdt.model.checkpoint_file import CHECKPOINT_FORMAT, CHECKPOINT_VERSION

    obj = torch.load(last_pt, map_location="cpu", weights_only=True)
    st = obj["extra"]["training_state"]
    ema = st.get("ema")
    sd = ema["weights"] if ema else obj["state_dict"]
    extra = {"train_config": st["train_config"], "step": st["step"], "elapsed_s": st["elapsed_s"],
             "ema": ema is not None, "init_weights": st.get("init_weights"),
             "source": "periodic training checkpoint (last.pt), exported by mttjdt.gpu.run"}
    buf = io.BytesIO()
    torch.save({"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "model_config": obj["model_config"],
                "state_dict": sd, "extra": extra}, buf)
    atomic_write_bytes(out_path, buf.getvalue())
    return {"step": int(st["step"]), "elapsed_s": float(st["elapsed_s"]), "ema": ema is not None,
            "history": list(st.get("history", []))}


def _median_step_s(history: list[dict[str, Any]], skip_until: int) -> float | None:
    vals = sorted(h["step_s"] for h in history if h.get("step", 0) >= skip_until and "step_s" in h)
    return vals[len(vals) // 2] if vals else None


def _raise_open_file_limit() -> None:
    """DataLoader workers hand tensors over as shared-memory file descriptors: lift the soft limit on open files
    to the hard one (a 1,024 soft limit is a known cause of "received 0 items of ancdata")."""
    try:
        import resource

        soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
        if hard == resource.RLIM_INFINITY or hard > soft:
            resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
    except (ImportError, ValueError, OSError):
        pass


def train_worker_main(spec_path: str) -> int:
    """Entry of a training attempt's process (``--train-worker SPEC``): calibrate (``calib_steps`` steps), choose
    ``checkpoint_every`` from the median step time, resume to the end; or resume a previous attempt's checkpoint
    with ``resume_overrides``. Progress and errors go to the spec's ``status`` JSON file."""
    from mttjdt.train.config import train_config_from_dict
    from mttjdt.train.loop import train
    from mttjdt.fileio import atomic_write_text

    spec = json.loads(Path(spec_path).read_text())
    status: dict[str, Any] = {"stage": "starting", "pid": os.getpid()}

    def report(**kw):
        status.update(kw)
        atomic_write_text(spec["status"], json.dumps(_clean(status), indent=2) + "\n")

    run_dir = Path(spec["run_dir"])
    try:
        import torch

        ensure_image_size_reader()
        _raise_open_file_limit()

        if spec.get("resume") and (run_dir / "last.pt").is_file():
            report(stage="training", resumed=True)
            summary = train(spec["data"], run_dir, resume=True, progress_bar=False,
                            overrides_on_resume=list(spec.get("resume_overrides", [])))
        else:
            cfg = train_config_from_dict(spec["train_config"], where="train_config.")
            report(stage="calibrating")
            t0 = time.time()
            s1 = train(spec["data"], run_dir, cfg, progress_bar=False, init_weights=spec.get("init_weights"),
                       stop_after_steps=spec["calib_steps"])
            summary = s1
            if s1["interrupted"]:
                hist = [json.loads(ln) for ln in (run_dir / "log.jsonl").read_text().splitlines() if ln.strip()]
                step_s = _median_step_s(hist, skip_until=min(spec["log_every"], spec["calib_steps"]))
                step_s = step_s or s1["elapsed_s"] / max(s1["step"], 1)
                every = max(int(spec["min_checkpoint_every"]), int(round(spec["checkpoint_interval_s"] / step_s)))
                report(stage="training", calib_seconds=round(time.time() - t0, 2), calib_step_s=step_s,
                       checkpoint_every=every)
                if spec.get("fail_after_calibration"):
                    raise RuntimeError("failure injected after calibration (GpuRunConfig.fail_attempt)")
                summary = train(spec["data"], run_dir, resume=True, progress_bar=False,
                                overrides_on_resume=[f"checkpoint_every={every}"])
        extra = {}
        if torch.cuda.is_available():
            extra["peak_gpu_mem_mib"] = round(torch.cuda.max_memory_allocated() / 2**20, 1)
        report(stage="done", summary=summary, **extra)
        return 0
    except BaseException as exc:  # noqa: BLE001 - the parent reads the error and tries the next attempt
        report(stage="failed", error=f"{type(exc).__name__}: {exc}"[:1000], traceback=traceback.format_exc()[-4000:])
        return 1



#: The attempts of the training phase: each later one changes these settings (resuming the checkpoint so far).
TRAIN_ATTEMPTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("primary", {}),
    ("no-workers", {"num_workers": 0, "channels_last": False}),
    ("no-workers-fp32", {"num_workers": 0, "channels_last": False, "precision": "fp32"}),
)


def train_phase(cfg: GpuRunConfig, rec: RunRecord, train_dir: Path, work: Path, out: Path, deadline: float,
                env: dict[str, Any], info: dict[str, Any]) -> Path | None:
    """Train in child processes until ``deadline``; keep ``out/model.pt`` (EMA) and ``out/train_log.jsonl`` up
    to date with the latest checkpoint. Returns the final model checkpoint (work folder) or None."""
    import torch

    from mttjdt.config import to_dict
    from mttjdt.fileio import atomic_write_text

    on_gpu = torch.cuda.is_available()
    workers = pick_workers(cfg, os.cpu_count() or 1, env.get("shm_free_bytes"))
    start = starting_point(cfg.use_packaged)
    info["start"] = {k: (to_dict(v) if k == "model_config" and v is not None else v) for k, v in start.items()}
    info["device"] = "cuda" if on_gpu else "cpu"
    work.mkdir(parents=True, exist_ok=True)
    run_dir = work / "train_run"
    final_model = work / "model_final.pt"
    info["attempts"] = []
    exported: dict[str, Any] = {"mtime": None}

    def export() -> None:
        last = run_dir / "last.pt"
        if not last.is_file():
            return
        mtime = last.stat().st_mtime_ns
        if mtime == exported["mtime"]:
            return
        try:
            res = export_checkpoint_model(last, final_model)
        except Exception as exc:  # noqa: BLE001 - a checkpoint being replaced; the next look retries
            _log(f"training: could not export {last}: {exc}")
            return
        exported["mtime"] = mtime
        hist = res.pop("history")
        atomic_write_text(out / "train_log.jsonl", "".join(json.dumps(_clean(h)) + "\n" for h in hist))
        _publish_model(cfg, final_model, out, rec)
        info["checkpoint"] = {**res, "at_s": round(time.time() - rec["t0"], 1),
                              "last_loss": hist[-1] if hist else None}
        rec.write()

    for i, (name, changes) in enumerate(TRAIN_ATTEMPTS):
        budget_s = Budget.left(deadline) - cfg.train_overhead_s
        if cfg.max_train_s > 0:
            budget_s = min(budget_s, cfg.max_train_s - info.get("checkpoint", {}).get("elapsed_s", 0.0))
        if budget_s < cfg.min_train_s:
            info["attempts"].append({"name": name, "skipped": f"{budget_s:.0f} s of training budget left"})
            break
        resume = (run_dir / "last.pt").is_file()
        tcfg = train_config_for(cfg, on_gpu, workers, budget_s, start["model_config"],
                                finetune=start["init_weights"] is not None)
        tcfg = dataclasses.replace(tcfg, **changes) if changes else tcfg
        resume_overrides = [f"{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in changes.items()]
        if resume:  # extend the time budget to what is left now (the schedule stretches)
            done_s = info.get("checkpoint", {}).get("elapsed_s", 0.0)
            resume_overrides.append(f"time_budget_s={done_s + budget_s:.1f}")
        status_path = work / f"train_status_{i}.json"
        spec = {"data": str(train_dir), "run_dir": str(run_dir), "train_config": to_dict(tcfg),
                "init_weights": start["init_weights"], "calib_steps": cfg.calib_steps, "log_every": cfg.log_every,
                "checkpoint_interval_s": cfg.checkpoint_interval_s, "min_checkpoint_every": cfg.min_checkpoint_every,
                "status": str(status_path), "resume": resume, "resume_overrides": resume_overrides,
                "fail_after_calibration": name == cfg.fail_attempt}
        spec_path = work / f"train_spec_{i}.json"
        spec_path.write_text(json.dumps(spec, indent=2))
        attempt = {"name": name, "changes": changes, "resume": resume, "budget_s": round(budget_s, 1),
                   "train_config": to_dict(tcfg) if not resume else None, "resume_overrides": resume_overrides}
        info["attempts"].append(attempt)
        rec.write()
        _log(f"training attempt {name}: {budget_s:.0f} s budget, workers {tcfg.num_workers}, batch "
             f"{tcfg.batch_size}, lr {tcfg.lr:.2e}, precision {tcfg.precision}, channels_last {tcfg.channels_last}, "
             f"{'resuming' if resume else 'fresh'}")
        t0 = time.time()
        proc = subprocess.Popen([sys.executable, "-m", "mttjdt.gpu.run", "--train-worker", str(spec_path)],
                                start_new_session=True, env=_child_env())
        reason = None
        try:
            while proc.poll() is None:
                time.sleep(cfg.poll_s)
                export()
                st = _read_json(status_path)
                if time.time() > deadline:
                    reason = "past the training deadline"
                elif st.get("stage") in (None, "starting", "calibrating") and not resume \
                        and time.time() - t0 > cfg.calib_timeout_s:
                    reason = f"no calibration after {cfg.calib_timeout_s:.0f} s"
                if reason:
                    _log(f"training attempt {name}: stopping ({reason})")
                    _stop(proc, cfg.kill_grace_s)
                    break
        finally:
            _stop(proc, cfg.kill_grace_s)
        export()
        st = _read_json(status_path)
        attempt.update(rc=proc.returncode, seconds=round(time.time() - t0, 1), stage=st.get("stage"),
                       stopped=reason, error=st.get("error"), traceback=st.get("traceback"),
                       calib_step_s=st.get("calib_step_s"), checkpoint_every=st.get("checkpoint_every"),
                       peak_gpu_mem_mib=st.get("peak_gpu_mem_mib"))
        summary = st.get("summary")
        if st.get("stage") == "done" and summary:
            attempt["summary"] = summary
            steps, secs = summary.get("step", 0), summary.get("elapsed_s", 0.0)
            info["result"] = {"steps": steps, "train_seconds": round(secs, 1),
                              "steps_per_s": round(steps / secs, 3) if secs else None,
                              "pairs_per_s": round(steps * tcfg.batch_size / secs, 1) if secs else None,
                              "batch_size": tcfg.batch_size, "last_loss": summary.get("last_loss"),
                              "attempt": name}
            if (run_dir / "model.pt").is_file():
                from mttjdt.fileio import atomic_write_bytes

                atomic_write_bytes(final_model, (run_dir / "model.pt").read_bytes())
                _publish_model(cfg, final_model, out, rec)
            rec.write()
            break
        if reason == "past the training deadline":
            break  # out of time: the last exported checkpoint is the model
        rec.write()
    if "result" not in info and "checkpoint" in info:
        ck = info["checkpoint"]
        info["result"] = {"steps": ck["step"], "train_seconds": round(ck["elapsed_s"], 1),
                          "steps_per_s": round(ck["step"] / ck["elapsed_s"], 3) if ck["elapsed_s"] else None,
                          "batch_size": cfg.batch_size, "from_checkpoint": True}
    rec.write()
    return final_model if final_model.is_file() else None


def _read_json(path: Path) -> dict[str, Any]:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}


def _publish_model(cfg: GpuRunConfig, model_path: Path, out: Path, rec: RunRecord,
                   card: dict[str, Any] | None = None) -> None:
    """Copy ``model_path`` to ``out/model.pt`` when it fits ``max_out_file_bytes``; write the fp16 package."""
    from mttjdt.train.package import package_model
    from mttjdt.fileio import atomic_write_bytes

    files = rec.data.setdefault("files", {})
    size = model_path.stat().st_size
    if size <= cfg.max_out_file_bytes:
        atomic_write_bytes(out / "model.pt", model_path.read_bytes())
        files["model.pt"] = {"bytes": size, "what": "EMA weights, fp32 model checkpoint (mttjdt track --weights)"}
    else:
        files["model.pt"] = {"left_out": f"{size} bytes is over the {cfg.max_out_file_bytes} byte limit"}
    base = {"training": {k: rec.data.get("training", {}).get(k) for k in ("start", "result", "device")},
            "data": rec.data.get("data"), "produced_by": "scripts/gpu_run.sh (mttjdt.gpu.run)"}
    try:
        package_model(model_path, cfg.package_name, _clean({**base, **(card or {})}), out_dir=out)
        files[f"{cfg.package_name}.pt"] = {"what": "the same weights as float16 (a packaged model; card beside it)"}
    except Exception as exc:  # noqa: BLE001 - model.pt is there; the package is a convenience
        files[f"{cfg.package_name}.pt"] = {"error": f"{type(exc).__name__}: {exc}"[:500]}

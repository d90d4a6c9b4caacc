"""The speed phase of the GPU run (:mod:`mttjdt.gpu.run`), built on :mod:`mttjdt.gpu.speed`: the
frames it times, the ``torch.compile`` processes (started before the evaluation, timed last), and the network
variants, the end-to-end pipeline and the paper-sized network."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from mttjdt.gpu.env import _child_env, _stop
from mttjdt.gpu.record import Budget, RunRecord, _log
from mttjdt.gpu.settings import GpuRunConfig

__all__ = ["speed_frames", "start_compile_jobs", "finish_compile_jobs", "speed_phase"]

_COMPILE_FRAMES = 16


def speed_frames(cfg: GpuRunConfig, heldout: Path | None) -> tuple[list, str]:
    """The frames the speed phase cycles through, at its size: the first held-out sequence resized (its objects
    give decoding and the tracker their real load), or synthetic frames without one; and what they are."""
    sc = cfg.speed
    hw = (sc.height, sc.width)
    n = sc.warmup + max(sc.frames, sc.e2e_frames)
    if heldout is not None:
        from mttjdt.bench.model import frames_from_data

        return (frames_from_data(heldout, min(n, cfg.heldout_frames), hw),
                f"held-out sequence 1 resized to {sc.width}x{sc.height}, cycled")
    from mttjdt.bench.model import synthetic_frames

    return synthetic_frames(min(n, cfg.heldout_frames), hw), "synthetic frames (no held-out split), cycled"


def start_compile_jobs(cfg: GpuRunConfig, model_path: Path | None, heldout: Path | None, work: Path,
                       deadline: float, info: dict[str, Any]) -> list[dict[str, Any]]:
    """Start one process per ``torch.compile`` mode (CUDA only, with ``compile_min_s`` left before the speed
    deadline): it compiles and warms up while the evaluation and the other speed measurements run, then waits
    for :func:`finish_compile_jobs` to let it time. Returns the running jobs."""
    import numpy as np
    import torch

    sc = cfg.speed
    comp = info.setdefault("compile", {})
    left = Budget.left(deadline)
    if not sc.compile_modes:
        comp["skipped"] = "no compile modes configured"
    elif not torch.cuda.is_available():
        comp["skipped"] = "torch.compile variants run on CUDA only"
    elif model_path is None:
        comp["skipped"] = "no model checkpoint to hand to a compile process"
    elif left < sc.compile_min_s:
        comp["skipped"] = f"{left:.0f} s left before the speed deadline; a compile variant needs {sc.compile_min_s:.0f}"
    if "skipped" in comp:
        return []
    frames, _ = speed_frames(cfg, heldout)
    np.save(work / "speed_frames.npy", np.stack(frames[:_COMPILE_FRAMES]))
    env = _child_env()
    env.setdefault("TORCHINDUCTOR_COMPILE_THREADS", str(max(1, int((os.cpu_count() or 1) * sc.compile_thread_share))))
    jobs = []
    for mode in sc.compile_modes:
        tag = "".join(c if c.isalnum() else "_" for c in mode)
        spec = {"weights": str(model_path), "frames_npy": str(work / "speed_frames.npy"), "mode": mode,
                "bf16": True, "channels_last": True, "warmup": sc.warmup, "timed": sc.frames,
                "ready_file": str(work / f"compile_{tag}.ready"), "go_file": str(work / "compile.go"),
                "max_wait_s": max(left, 1.0)}
        spec_path = work / f"compile_{tag}.json"
        spec_path.write_text(json.dumps(spec))
        out_path = work / f"compile_{tag}.out"
        with open(out_path, "w") as fh:
            proc = subprocess.Popen([sys.executable, "-m", "mttjdt.gpu.run", "--compile-worker", str(spec_path)],
                                    stdout=fh, stderr=subprocess.STDOUT, start_new_session=True, env=env)
        jobs.append({"mode": mode, "proc": proc, "out": out_path, "ready": Path(spec["ready_file"]), "t0": time.time()})
        comp[mode] = {"status": "compiling", "bf16": True, "channels_last": True,
                      "inductor_compile_threads": int(env["TORCHINDUCTOR_COMPILE_THREADS"])}
        _log(f"speed compile {mode}: compiling in process {proc.pid}")
    return jobs


def finish_compile_jobs(jobs: list[dict[str, Any]], work: Path, deadline: float, info: dict[str, Any],
                        grace_s: float) -> None:
    """Let the compile processes time (the GPU is free now), wait for them until ``deadline``, record results."""
    (work / "compile.go").touch()
    comp = info.setdefault("compile", {})
    for job in jobs:
        proc, mode = job["proc"], job["mode"]
        res: dict[str, Any]
        try:
            proc.wait(timeout=max(Budget.left(deadline) - 1.0, 1.0))
        except subprocess.TimeoutExpired:
            _stop(proc, grace_s)
            res = {"error": "stopped at the speed deadline", "compiled_by_then": job["ready"].is_file()}
        else:
            lines = [ln for ln in job["out"].read_text(errors="replace").splitlines() if ln.strip()]
            try:
                res = json.loads(lines[-1])
            except (IndexError, ValueError):
                res = {"error": f"compile process failed (exit {proc.returncode}): " + " | ".join(lines[-4:])[:800]}
        res.update(bf16=True, channels_last=True, process_seconds=round(time.time() - job["t0"], 1),
                   ready_before_speed_phase=job.get("ready_before_speed"))
        comp[mode] = {**comp.get(mode, {}), **res, "status": "failed" if "error" in res else "ok"}
        msg = (f"{res['ms']:.2f} ms/frame ({res['fps']:.0f} fps), compiled in {res.get('compile_s')} s"
               if "ms" in res else str(res.get("error")))
        _log(f"speed compile {mode}: {msg}")


def speed_phase(cfg: GpuRunConfig, model_path: Path | None, heldout: Path | None, work: Path, deadline: float,
                info: dict[str, Any], rec: RunRecord, compile_jobs: list[dict[str, Any]] | None = None) -> None:
    """Network variants and the end-to-end pipeline at ``cfg.speed``'s size, the paper-sized network, then the
    ``torch.compile`` jobs started by :func:`start_compile_jobs`. Every result (or error) goes to ``info`` as
    soon as it is measured."""
    import torch

    from mttjdt.gpu import speed as gs
    from mttjdt.train.config import named_config
    from mttjdt.model import build_model, load_checkpoint, postprocess_config_for, preprocess_frame
    from mttjdt.tracking import preset

    sc = cfg.speed
    hw = (sc.height, sc.width)
    on_gpu = torch.cuda.is_available()
    device = torch.device("cuda" if on_gpu else "cpu")
    torch.backends.cudnn.benchmark = True
    for job in compile_jobs or []:  # a compile still running competes for the cores while the others are timed
        job["ready_before_speed"] = job["ready"].is_file()
    info.update(size=[sc.width, sc.height], device=torch.cuda.get_device_name(0) if on_gpu else "cpu",
                paper_anchor=gs.PAPER_ANCHOR, pipeline="upload uint8 frame -> normalise -> backbone+FPN once -> "
                "head on cached (t-1, t) features -> raw outputs to host; e2e adds decode_paired + ChainingX")
    if model_path is not None:
        model, mcfg, _ = load_checkpoint(model_path)
        info["model"] = {"weights": str(model_path), "trained": True}
    else:
        torch.manual_seed(0)
        mcfg = named_config("cpu").model
        model = build_model(mcfg).eval()
        info["model"] = {"weights": None, "trained": False, "note": "no trained model: random init of the cpu "
                         "config's model (network speed does not depend on the weights)"}
    info["model"]["params"] = int(sum(p.numel() for p in model.parameters()))
    frames, info["frames"] = speed_frames(cfg, heldout)
    _, meta = preprocess_frame(frames[0], mcfg)
    post_cfg = postprocess_config_for(mcfg)
    tracker_cfg = preset(cfg.tracker_preset)
    variants: dict[str, Any] = info.setdefault("variants", {})
    ref: dict[str, Any] = {}

    def run_variant(key: str, v, mdl, reference: dict[str, Any] | None) -> None:
        if v.cuda_only and not on_gpu:
            variants[key] = {**gs.variant_dict(v), "skipped": "needs CUDA"}
            return
        if Budget.left(deadline) < 2:
            variants[key] = {**gs.variant_dict(v), "skipped": "no time left in the speed share"}
            return
        net = None
        try:
            t0 = time.time()
            net = gs.build_stream(mdl, device, hw, v)
            r = gs.time_network(net, frames, sc.warmup, sc.frames)
            if reference is not None and "fp32" in reference:
                r["max_score_diff_vs_fp32"] = round(gs.score_difference(net, reference["fp32"], frames), 6)
            elif reference is not None:
                reference["fp32"] = gs.pair_output(net, frames)
            r["seconds"] = round(time.time() - t0, 2)
            variants[key] = {**gs.variant_dict(v), **r}
            _log(f"speed {key}: {r['ms']:.2f} ms/frame ({r['fps']:.0f} fps)")
        except Exception as exc:  # noqa: BLE001 - a variant that does not work here is recorded, not fatal
            variants[key] = {**gs.variant_dict(v), "error": f"{type(exc).__name__}: {exc}"[:800],
                             "traceback": traceback.format_exc()[-1500:]}
            _log(f"speed {key}: failed ({type(exc).__name__}: {exc})")
        finally:
            del net
            gs.set_tf32(None)
            if on_gpu:
                torch.cuda.empty_cache()
            rec.write()

    by_name = {v.name: v for v in gs.VARIANTS}
    first = ("fp32", "bf16-channels_last", "bf16-channels_last-cudagraph")
    for name in first:
        run_variant(name, by_name[name], model, ref)

    # end to end: fp32 and the fastest network variant that worked
    ok = {k: r for k, r in variants.items() if "ms" in r}
    e2e = info.setdefault("end_to_end", {})
    for name in dict.fromkeys(["fp32", min(ok, key=lambda k: ok[k]["ms"])] if ok else []):
        if Budget.left(deadline) < 3:
            e2e[name] = {"skipped": "no time left in the speed share"}
            continue
        net = None
        try:
            net = gs.build_stream(model, device, hw, by_name[name])
            e2e[name] = gs.time_end_to_end(net, frames, meta, post_cfg, tracker_cfg, sc.warmup, sc.e2e_frames)
            _log(f"speed end-to-end {name}: {e2e[name]['ms']:.2f} ms/frame ({e2e[name]['fps']:.0f} fps), "
                 f"{e2e[name]['detections']:.0f} detections")
        except Exception as exc:  # noqa: BLE001
            e2e[name] = {"error": f"{type(exc).__name__}: {exc}"[:800], "traceback": traceback.format_exc()[-1500:]}
        finally:
            del net
            gs.set_tf32(None)
            rec.write()

    if sc.paper_model:
        torch.manual_seed(0)
        paper = build_model(named_config("paper").model).eval()
        info["paper_model"] = {"params": int(sum(p.numel() for p in paper.parameters())),
                               "note": "the paper-sized network (random weights), network half only"}
        for name in first:
            run_variant(f"paper/{name}", by_name[name], paper, None)
        del paper

    if sc.packaged_models:
        time_packaged_models(info, first, by_name, run_variant, device, hw, frames, tracker_cfg, deadline, rec, sc)

    for v in gs.VARIANTS:
        if v.name not in first:
            run_variant(v.name, v, model, ref)

    if compile_jobs:
        finish_compile_jobs(compile_jobs, work, deadline, info, cfg.kill_grace_s)
        rec.write()


def time_packaged_models(info, first, by_name, run_variant, device, hw, frames, tracker_cfg, deadline, rec, sc) -> None:
    """Every packaged model (``mttjdt models``): the ``first`` network variants under ``packaged/NAME/VARIANT``
    and the fastest that worked end to end (decode + soft-NMS + tracker) under ``packaged_models[NAME]``."""
    from mttjdt.gpu import speed as gs
    from mttjdt.model import load_checkpoint, postprocess_config_for, preprocess_frame
    from mttjdt.model.zoo import list_models

    variants = info.setdefault("variants", {})
    out = info.setdefault("packaged_models", {})
    for card in list_models():
        name = card["name"]
        if Budget.left(deadline) < 3:
            out[name] = {"skipped": "no time left in the speed share"}
            continue
        try:
            mdl, mcfg, extra = load_checkpoint(card["path"])
        except Exception as exc:  # noqa: BLE001 - one unreadable model is recorded, the others still run
            out[name] = {"error": f"{type(exc).__name__}: {exc}"[:800]}
            continue
        out[name] = {"params": int(sum(p.numel() for p in mdl.parameters())), "default": bool(card.get("default")),
                     "note": "network at the frame size itself (not the model's input_scale)"}
        for v in first:
            run_variant(f"packaged/{name}/{v}", by_name[v], mdl, None)
        ok = {v: variants[f"packaged/{name}/{v}"] for v in first if "ms" in variants.get(f"packaged/{name}/{v}", {})}
        if not ok or Budget.left(deadline) < 3:
            continue
        best = min(ok, key=lambda v: ok[v]["ms"])
        net = None
        try:
            net = gs.build_stream(mdl, device, hw, by_name[best])
            _, meta = preprocess_frame(frames[0], mcfg, scale=1.0)
            post = postprocess_config_for(mcfg, tuned=extra.get("postprocess"))
            out[name]["end_to_end"] = {"variant": best, **gs.time_end_to_end(net, frames, meta, post, tracker_cfg,
                                                                             sc.warmup, sc.e2e_frames)}
            _log(f"speed packaged {name} end-to-end {best}: {out[name]['end_to_end']['ms']:.2f} ms/frame")
        except Exception as exc:  # noqa: BLE001
            out[name]["end_to_end"] = {"error": f"{type(exc).__name__}: {exc}"[:800]}
        finally:
            del net
            rec.write()

"""The model speed benchmark behind ``mttjdt bench model``: every stage of the streaming pipeline, per engine.

For each resolution and engine two pipelines are timed:

- ``cache``: the real streaming path (:class:`~mttjdt.infer.stream.OnlineTracker`): one backbone run per frame,
  the previous frame's features reused (Memory Sharing);
- ``recompute``: the same frames with both frames of every pair through the backbone (no feature cache), to show
  what the memory sharing saves.

Stages (milliseconds per frame): ``read`` (a JPEG file read and decoded to RGB, as ``mttjdt track`` reads images;
reported apart: ``track`` reads the next frame in a thread while the network runs), ``preprocess`` (normalise,
resize, pad), ``backbone`` (backbone + FPN; twice in ``recompute``), ``head``, ``decode`` (numpy decoding +
soft-NMS, with the settings tuned with the weights, e.g. per-class thresholds, as ``mttjdt track`` decodes),
``tracker`` (ChainingX), and ``e2e`` the sum from preprocess to tracker; ``fps`` = 1000 / e2e. ``GFLOP/frame`` counts the convolutions (2 FLOPs per multiply-add, ``torch.utils.flop_counter``) of one
frame's network work (at the network input: the frame resized by the model's ``input_scale``, padded);
``GFLOP/s`` = that / (backbone + head time), the achieved network throughput.

Each (resolution, engine, pipeline) runs in its own Python process (a fresh interpreter: no warm caches or thread
pools shared between configurations), ``repeats`` times, interleaved round-robin so that drifting machine load
hits every configuration alike; each process reports the median over its timed frames, the table the median over
processes. The 1-minute load average is recorded beside every number: a loaded machine slows everything.

Engines: ``torch`` (eager fp32), ``torch-cl`` (fp32 channels_last), ``torch-bf16`` (bf16 autocast +
channels_last), ``onnx`` (ONNX Runtime fp32), ``onnx-int8`` (ONNX Runtime static int8 QDQ, calibrated on the
benchmark frames), ``openvino`` (OpenVINO fp32), ``openvino-int8`` (OpenVINO on the same int8 QDQ graphs) and
``openvino-bf16`` (OpenVINO's bf16 inference precision: native on AMX only). The OpenVINO engines are in the
default set where the ``openvino`` package is installed.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mttjdt.errors import InputError

__all__ = [
    "ENGINES",
    "DEFAULT_ENGINES",
    "engines_for",
    "PIPELINES",
    "BenchConfig",
    "BenchRow",
    "run_benchmark",
    "run_worker",
    "worker_main",
    "count_gflops",
    "synthetic_frames",
    "format_table",
    "write_csv",
]

ENGINES = ("torch", "torch-cl", "torch-bf16", "onnx", "onnx-int8", "openvino", "openvino-int8", "openvino-bf16")
DEFAULT_ENGINES = ("torch", "torch-bf16", "onnx", "onnx-int8", "openvino", "openvino-int8", "openvino-bf16")


def engines_for(requested: tuple[str, ...] | None, choice) -> tuple[tuple[str, ...], str]:
    """The engines to time and a note on what was left out. ``requested`` None = :data:`DEFAULT_ENGINES`, less
    ``torch-bf16`` where bf16 is emulated (``choice``: this machine's :class:`~mttjdt.precision.EngineChoice`
    for torch; timing emulated bf16 takes 6-8x the fp32 time and shows nothing a user would run). ``auto`` in
    ``requested`` stands for the torch engine this machine chooses (``torch-bf16``, or fp32 channels_last:
    ``torch-cl``)."""
    if requested is None:
        from mttjdt.deploy.openvino_backend import openvino_available

        engines, notes = DEFAULT_ENGINES, []
        if not openvino_available():
            engines = tuple(e for e in engines if not e.startswith("openvino"))
            notes.append("openvino engines left out (pip install openvino)")
        if not choice.bf16:
            engines = tuple(e for e in engines if not e.endswith("-bf16"))
            notes.append(f"torch-bf16 and openvino-bf16 left out ({choice.reason}); name them in --engines to "
                         "time them anyway")
        return engines, "; ".join(notes)
    auto = "torch-bf16" if choice.bf16 else "torch-cl"  # what TorchBackend runs by itself on a CPU
    out: list[str] = []
    for e in requested:
        e = auto if e == "auto" else e
        if e not in out:
            out.append(e)
    return tuple(out), ""
PIPELINES = ("cache", "recompute")
STAGES = ("preprocess", "backbone", "head", "decode", "tracker")


@dataclass(frozen=True)
class BenchConfig:
    """What ``mttjdt bench model`` measures."""

    #: Frame sizes as (height, width); frames are generated (or resized) to exactly this size.
    sizes: tuple[tuple[int, int], ...] = ((384, 640), (608, 1088))
    #: Engines to time, a subset of :data:`ENGINES`.
    engines: tuple[str, ...] = DEFAULT_ENGINES
    #: Processes per configuration; the table shows the median. More = steadier numbers, longer run.
    repeats: int = 3
    #: Timed frames per process (after the warm-up); each process reports its median frame.
    frames: int = 8
    #: Untimed frames per process first (one-time allocations, kernel selection, thread start-up).
    warmup: int = 2
    #: Threads for torch and ONNX Runtime; None = every core of the machine.
    threads: int | None = None
    #: Also time the pipeline without the feature cache (both frames through the backbone).
    recompute: bool = True
    #: Frame pairs (from the benchmark frames) the int8 graphs are calibrated on.
    calib_pairs: int = 8
    #: Seed of the random-init model (when no checkpoint is given) and of the synthetic frames.
    seed: int = 0
    #: Objects drawn into each synthetic frame (decode and tracker load grows with the detections).
    objects: int = 40
    #: A process running longer than this (seconds) is stopped and its configuration reported as failed.
    process_timeout_s: float = 1200.0
    #: Run the network at this ``ModelConfig.input_scale`` instead of the checkpoint's (None = the checkpoint's);
    #: what ``mttjdt track --set model.input_scale=S`` would cost. Larger = more network time.
    input_scale: float | None = None

    def __post_init__(self):
        unknown = [e for e in self.engines if e not in ENGINES]
        if unknown or not self.engines:
            raise ValueError(f"unknown engine(s) {unknown}; known: {', '.join(ENGINES)}")
        if not self.sizes or any(len(s) != 2 or min(s) < 1 for s in self.sizes):
            raise ValueError(f"sizes must be (height, width) pairs > 0, got {self.sizes}")
        if self.repeats < 1 or self.frames < 1 or self.warmup < 0:
            raise ValueError("repeats and frames must be >= 1, warmup >= 0")
        if self.threads is not None and self.threads < 1:
            raise ValueError("threads must be >= 1")
        if self.calib_pairs < 1 or self.objects < 0:
            raise ValueError("calib_pairs must be >= 1 and objects >= 0")
        if self.input_scale is not None:
            from mttjdt.model.config import INPUT_SCALE_RANGE

            lo, hi = INPUT_SCALE_RANGE
            if not lo <= self.input_scale <= hi:
                raise ValueError(f"input_scale must lie in [{lo}, {hi}], got {self.input_scale}")


@dataclass(frozen=True)
class BenchRow:
    """One table row: a (size, engine, pipeline) configuration's medians."""

    height: int
    width: int
    engine: str
    pipeline: str
    #: Reading one frame from a JPEG file and decoding it to RGB (``cv2.imread`` + colour conversion, as
    #: ``mttjdt track`` reads images; not part of ``e2e_ms``, which starts from the decoded frame).
    read_ms: float
    #: Normalising, resizing and padding the frame for the network.
    preprocess_ms: float
    backbone_ms: float
    head_ms: float
    decode_ms: float
    tracker_ms: float
    e2e_ms: float
    #: The fastest frame seen over all processes: less sensitive to other load on the machine than the median.
    e2e_best_ms: float
    fps: float
    gflops_per_frame: float
    gflops_per_s: float
    detections: float
    tracks: float
    processes: int
    frames: int
    threads: int
    load_avg_1m: float
    error: str = ""


# ----------------------------------------------------------------------------------------------------- frames


def synthetic_frames(n: int, hw: tuple[int, int], objects: int = 40, seed: int = 0) -> list[np.ndarray]:
    """``n`` uint8 RGB frames (H, W, 3): a smooth textured background drifting slowly (camera motion) and
    ``objects`` coloured rectangles of UAV-like sizes (6..40 px) moving at constant velocity."""
    h, w = hw
    rng = np.random.default_rng(seed)
    # background: a few low-frequency waves plus fine noise, with room for the drift
    pad = 4 * n + 8
    yy, xx = np.mgrid[0 : h + pad, 0 : w + pad].astype(np.float32)
    bg = np.zeros((h + pad, w + pad, 3), np.float32)
    for c in range(3):
        for _ in range(3):
            fx, fy, ph = rng.uniform(0.005, 0.05), rng.uniform(0.005, 0.05), rng.uniform(0, 2 * np.pi)
            bg[..., c] += np.sin(xx * fx + yy * fy + ph)
    bg = 90 + 25 * bg + rng.normal(0, 6, bg.shape).astype(np.float32)
    sizes = rng.uniform(6, 40, (objects, 2))
    pos = rng.uniform(0, 1, (objects, 2)) * [w, h]
    vel = rng.normal(0, 2.0, (objects, 2))
    colors = rng.integers(0, 256, (objects, 3))
    frames = []
    for t in range(n):
        dx = dy = 2 * t  # camera drift, pixels
        im = bg[dy : dy + h, dx : dx + w].copy()
        for k in range(objects):
            x, y = pos[k] + vel[k] * t
            bw, bh = sizes[k]
            x0, y0 = int(np.clip(x, 0, w - 1)), int(np.clip(y, 0, h - 1))
            x1, y1 = int(np.clip(x + bw, 0, w)), int(np.clip(y + bh, 0, h))
            im[y0:y1, x0:x1] = colors[k]
        frames.append(np.clip(im, 0, 255).astype(np.uint8))
    return frames


def frames_from_data(data: str | Path, n: int, hw: tuple[int, int]) -> list[np.ndarray]:
    """``n`` consecutive frames of the first sequence of a VisDrone split / image folder / video, resized to hw."""
    import cv2

    from mttjdt.data.visdrone import open_split
    from mttjdt.infer.sources import from_sequence, open_source

    data = Path(data)
    if (data / "sequences").is_dir():
        src = from_sequence(open_split(data, require_annotations=False, check_frame_sizes=False).sequences[0])
    else:
        src = open_source(data)
    out = []
    for _, img in src:
        if img.shape[:2] != tuple(hw):
            img = cv2.resize(img, (hw[1], hw[0]), interpolation=cv2.INTER_AREA)
        out.append(img)
        if len(out) == n:
            break
    if len(out) < 2:
        raise InputError("benchmark data needs a sequence of at least two frames", data)
    while len(out) < n:  # a short sequence: play it back and forth (keeps consecutive frames similar)
        out.extend(out[::-1][1 : n - len(out) + 1])
    return out[:n]


# ------------------------------------------------------------------------------------------------------ FLOPs


def count_gflops(model, hw: tuple[int, int]) -> tuple[float, float]:
    """Convolution GFLOPs (2 per multiply-add) of ``model.extract`` and of ``model.head`` for a (1, 3, H, W) input."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    x = torch.zeros(1, 3, *hw)
    with torch.inference_mode():
        with FlopCounterMode(display=False) as fc:
            feats = model.extract(x)
        extract = fc.get_total_flops()
        with FlopCounterMode(display=False) as fc:
            model.head(feats, feats)
        head = fc.get_total_flops()
    return extract / 1e9, head / 1e9


# ----------------------------------------------------------------------------------------------------- worker


def _make_backend(spec: dict[str, Any]):
    engine, threads = spec["engine"], spec["threads"]
    if engine.startswith("openvino"):
        from mttjdt.deploy.openvino_backend import OpenVinoBackend

        precision = engine.partition("-")[2] or "fp32"
        return OpenVinoBackend(spec["onnx_dir"], threads=threads, precision=precision)
    if engine.startswith("onnx"):
        from mttjdt.deploy.onnx_backend import OnnxBackend

        return OnnxBackend(spec["onnx_dir"], providers="cpu", threads=threads,
                           precision="int8" if engine == "onnx-int8" else "fp32")
    import torch

    from mttjdt.infer.stream import TorchBackend
    from mttjdt.model import load_checkpoint

    torch.set_num_threads(threads)
    model, cfg, extra = load_checkpoint(spec["weights"])
    # torch = the eager fp32 reference in the contiguous (NCHW) layout; torch-cl and torch-bf16 run NHWC, as
    # TorchBackend does by itself on a CPU
    return TorchBackend(model, cfg, precision="bf16" if engine == "torch-bf16" else "fp32", threads=threads,
                        tuned_postprocess=extra.get("postprocess"), channels_last=engine != "torch")


def _read_times(frames: list[np.ndarray]) -> list[float]:
    """Milliseconds to read each frame back from a JPEG file (quality 95) and decode it to RGB, as the image
    sources of ``mttjdt track`` do."""
    import cv2

    out = []
    with tempfile.TemporaryDirectory(prefix="mttjdt-bench-read-") as tmp:
        for i, im in enumerate(frames):
            path = Path(tmp) / f"{i:07d}.jpg"
            cv2.imwrite(str(path), cv2.cvtColor(im, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 95])
        for i in range(len(frames)):
            t0 = time.perf_counter()
            img = cv2.imread(str(Path(tmp) / f"{i:07d}.jpg"), cv2.IMREAD_COLOR)
            cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
            out.append((time.perf_counter() - t0) * 1e3)
    return out


def _frames_for(spec: dict[str, Any]) -> list[np.ndarray]:
    n = spec["warmup"] + spec["frames"] + 1
    hw = tuple(spec["hw"])
    if spec.get("data"):
        return frames_from_data(spec["data"], n, hw)
    return synthetic_frames(n, hw, spec["objects"], spec["seed"])


def run_worker(spec: dict[str, Any]) -> dict[str, Any]:
    """Time one configuration in this process; returns per-stage medians over the timed frames."""
    from mttjdt.infer.stream import OnlineTracker
    from mttjdt.model import postprocess_config_for
    from mttjdt.model.postprocess import decode_paired
    from mttjdt.tracking import preset

    load0 = os.getloadavg()[0]
    backend = _make_backend(spec)
    frames = _frames_for(spec)
    read_ms = _read_times(frames[1:])
    # decoded as `mttjdt track` decodes: with the settings tuned with the weights (e.g. per-class thresholds)
    post_cfg = postprocess_config_for(backend.model_cfg, tuned=backend.tuned_postprocess)
    online = OnlineTracker(backend, post_cfg, preset("mttjdt"))
    per_frame: list[dict[str, float]] = []
    counts: list[tuple[int, int]] = []
    if spec["pipeline"] == "cache":
        for i, im in enumerate(frames[1:]):
            out = online.step(im)
            if i >= spec["warmup"]:
                per_frame.append(dict(out.timings_ms))
                counts.append((len(out.detections), len(out.tracks.ids)))
    else:
        tracker = online.tracker
        for i in range(1, len(frames)):
            t0 = time.perf_counter()
            xp, _ = backend.prepare(frames[i - 1])
            xc, meta = backend.prepare(frames[i])
            tp = time.perf_counter()
            fp = backend.extract(xp)
            fc = backend.extract(xc)
            t1 = time.perf_counter()
            raw = backend.head(fp, fc)
            t2 = time.perf_counter()
            points, strides = backend.locations(xc)
            dets = decode_paired(raw, points, strides, online.post_cfg, meta)
            t3 = time.perf_counter()
            boxes = dets.boxes_xyxy  # (N, 2, 4)
            tr = tracker.update(boxes[:, 1, :], dets.scores, dets.classes, prev_boxes_xyxy=boxes[:, 0, :])
            t4 = time.perf_counter()
            if i - 1 >= spec["warmup"]:
                per_frame.append({"preprocess": (tp - t0) * 1e3, "backbone": (t1 - tp) * 1e3, "head": (t2 - t1) * 1e3,
                                  "decode": (t3 - t2) * 1e3, "tracker": (t4 - t3) * 1e3})
                counts.append((len(dets), len(tr.ids)))
    med = {k: statistics.median(t[k] for t in per_frame) for k in STAGES}
    med["read"] = statistics.median(read_ms[spec["warmup"]:] or read_ms)
    med["e2e"] = statistics.median(sum(t[k] for k in STAGES) for t in per_frame)
    med["net"] = statistics.median(t["backbone"] + t["head"] for t in per_frame)
    med["e2e_min"] = min(sum(t[k] for k in STAGES) for t in per_frame)
    med["detections"] = statistics.median(c[0] for c in counts)
    med["tracks"] = statistics.median(c[1] for c in counts)
    med["load_avg_1m"] = max(load0, os.getloadavg()[0])
    med["frames"] = len(per_frame)
    return med


def worker_main() -> int:
    """Entry of a benchmark process: a JSON spec on stdin, a JSON result as the last line of stdout."""
    spec = json.loads(sys.stdin.read())
    try:
        result = run_worker(spec)
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which carries on with other configs
        result = {"error": f"{type(exc).__name__}: {exc}"[:500]}
    sys.stdout.write("\n" + json.dumps(result) + "\n")
    return 0


def _spawn(spec: dict[str, Any], timeout_s: float) -> dict[str, Any]:
    cmd = [sys.executable, "-c", "import sys; from mttjdt.bench.model import worker_main; sys.exit(worker_main())"]
    try:
        proc = subprocess.run(cmd, input=json.dumps(spec), capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout_s:.0f} s"}
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    try:
        return json.loads(lines[-1])
    except (IndexError, json.JSONDecodeError):
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        return {"error": f"benchmark process failed (exit {proc.returncode}): {' | '.join(tail)}"[:500]}


# ----------------------------------------------------------------------------------------------------- parent


def _prepare(cfg: BenchConfig, weights: str | Path | None, workdir: Path, data: str | Path | None,
             log: Callable[[str], None]) -> tuple[Path, Path | None, dict[tuple[int, int], tuple[float, float]]]:
    """Checkpoint (given, or a random-init one), ONNX export (+ int8) when needed, GFLOPs per size."""
    import torch

    from mttjdt.model import ModelConfig, build_model, load_checkpoint, save_checkpoint

    if weights is None:
        torch.manual_seed(cfg.seed)
        model_cfg = ModelConfig() if cfg.input_scale is None else ModelConfig(input_scale=cfg.input_scale)
        model = build_model(model_cfg).eval()
        extra = {}
        weights = workdir / "random_init.pt"
        save_checkpoint(weights, model, model.cfg, extra={"note": "random init for the speed benchmark"})
        log(f"model: random init (seed {cfg.seed}), default ModelConfig; decode/tracker see few detections")
    else:
        model, model_cfg, extra = load_checkpoint(weights)
        log(f"model: {weights}")
        if cfg.input_scale is not None and cfg.input_scale != model_cfg.input_scale:
            import dataclasses

            # an inference-only field: the same weights under the new scale, in the benchmark's own folder
            log(f"input scale: {cfg.input_scale} (the checkpoint's: {model_cfg.input_scale})")
            model_cfg = dataclasses.replace(model_cfg, input_scale=cfg.input_scale)
            model.cfg = model_cfg  # preprocessing, GFLOP counts and the ONNX export read it
            weights = workdir / "scaled.pt"
            save_checkpoint(weights, model, model_cfg, extra=extra)
    from mttjdt.model import preprocess_frame

    def network_hw(hw):  # the frame as the network gets it: resized by the model's input_scale, padded
        x, _ = preprocess_frame(np.zeros((*hw, 3), dtype=np.uint8), model.cfg)
        return tuple(int(v) for v in x.shape[-2:])

    gflops = {tuple(hw): count_gflops(model, network_hw(tuple(hw))) for hw in cfg.sizes}
    onnx_dir = None
    if any(e.startswith(("onnx", "openvino")) for e in cfg.engines):
        from mttjdt.deploy.export import ExportConfig, export_model

        onnx_dir = workdir / "onnx"
        t0 = time.perf_counter()
        export_model(model, onnx_dir, ExportConfig(), postprocess=extra.get("postprocess"))
        log(f"exported ONNX graphs in {time.perf_counter() - t0:.0f} s")
        if any(e.endswith("-int8") for e in cfg.engines):
            from mttjdt.deploy.quantize import QuantizeConfig, quantize_export

            hw = max(cfg.sizes, key=lambda s: s[0] * s[1])
            n = cfg.calib_pairs + 1
            frames = frames_from_data(data, n, hw) if data else synthetic_frames(n, hw, cfg.objects, cfg.seed + 1)
            pairs = list(zip(frames[:-1], frames[1:]))
            t0 = time.perf_counter()
            quantize_export(onnx_dir, pairs, QuantizeConfig(num_pairs=len(pairs)),
                            calibration_source=f"benchmark frames {hw[1]}x{hw[0]}" + (f" from {data}" if data else ""))
            log(f"int8: calibrated on {len(pairs)} benchmark frame pairs at {hw[1]}x{hw[0]} in "
                f"{time.perf_counter() - t0:.0f} s")
    return Path(weights), onnx_dir, gflops


def run_benchmark(
    cfg: BenchConfig,
    weights: str | Path | None = None,
    data: str | Path | None = None,
    log: Callable[[str], None] = print,
    workdir: str | Path | None = None,
) -> list[BenchRow]:
    """Run every configuration ``cfg.repeats`` times, each in its own process; one :class:`BenchRow` each."""
    threads = cfg.threads or os.cpu_count() or 1
    pipelines = PIPELINES if cfg.recompute else ("cache",)
    with tempfile.TemporaryDirectory(prefix="mttjdt-bench-") as tmp:
        work = Path(workdir) if workdir else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        weights_path, onnx_dir, gflops = _prepare(cfg, weights, work, data, log)
        configs = [(tuple(hw), e, p) for hw in cfg.sizes for e in cfg.engines for p in pipelines]
        results: dict[tuple, list[dict[str, Any]]] = {c: [] for c in configs}
        total = len(configs) * cfg.repeats
        done = 0
        for rep in range(cfg.repeats):  # round-robin: machine drift spreads over all configurations
            for hw, engine, pipeline in configs:
                spec = {
                    "hw": list(hw), "engine": engine, "pipeline": pipeline, "threads": threads,
                    "frames": cfg.frames, "warmup": cfg.warmup, "seed": cfg.seed, "objects": cfg.objects,
                    "weights": str(weights_path), "onnx_dir": str(onnx_dir) if onnx_dir else None,
                    "data": str(data) if data else None,
                }
                res = _spawn(spec, cfg.process_timeout_s)
                done += 1
                msg = res.get("error") or f"e2e {res['e2e']:.1f} ms (load {res['load_avg_1m']:.1f})"
                log(f"[{done}/{total}] {hw[1]}x{hw[0]} {engine} {pipeline}: {msg}")
                results[(hw, engine, pipeline)].append(res)
    rows = []
    for (hw, engine, pipeline), runs in results.items():
        ok = [r for r in runs if "error" not in r]
        g_ext, g_head = gflops[hw]
        gf = (2 if pipeline == "recompute" else 1) * g_ext + g_head
        if not ok:
            rows.append(BenchRow(hw[0], hw[1], engine, pipeline, *([float("nan")] * 9), gf, float("nan"),
                                 float("nan"), float("nan"), 0, 0, threads, float("nan"),
                                 error=runs[0].get("error", "no result")))
            continue
        med = {k: statistics.median(r[k] for r in ok) for k in
               ("read", "preprocess", "backbone", "head", "decode", "tracker", "e2e", "net", "detections", "tracks",
                "load_avg_1m")}
        rows.append(BenchRow(
            height=hw[0], width=hw[1], engine=engine, pipeline=pipeline,
            read_ms=med["read"], preprocess_ms=med["preprocess"], backbone_ms=med["backbone"], head_ms=med["head"],
            decode_ms=med["decode"], tracker_ms=med["tracker"],
            e2e_ms=med["e2e"], e2e_best_ms=min(r["e2e_min"] for r in ok), fps=1000.0 / med["e2e"], gflops_per_frame=gf,
            gflops_per_s=gf / (med["net"] / 1000.0), detections=med["detections"], tracks=med["tracks"],
            processes=len(ok), frames=int(sum(r["frames"] for r in ok)), threads=threads,
            load_avg_1m=med["load_avg_1m"],
            error="" if len(ok) == len(runs) else f"{len(runs) - len(ok)} process(es) failed",
        ))
    return rows


# ----------------------------------------------------------------------------------------------------- output


def _ratio(a: float, b: float) -> float:
    return a / b if b and b == b and a == a else float("nan")


def format_table(rows: list[BenchRow]) -> str:
    """One table per resolution; speed-ups vs torch eager fp32 (same pipeline) and cache vs recompute."""
    out = []
    sizes = sorted({(r.height, r.width) for r in rows}, key=lambda s: s[0] * s[1])
    for h, w in sizes:
        sel = [r for r in rows if (r.height, r.width) == (h, w)]
        base = {r.pipeline: r.e2e_ms for r in sel if r.engine == "torch"}
        cache_e2e = {r.engine: r.e2e_ms for r in sel if r.pipeline == "cache"}
        rec_e2e = {r.engine: r.e2e_ms for r in sel if r.pipeline == "recompute"}
        out.append(f"\n{w}x{h}  (threads {sel[0].threads}; ms per frame, medians of {sel[0].processes} processes)")
        head = (f"{'engine':<13} {'pipeline':<10} {'read':>6} {'prep':>6} {'backbone':>8} {'head':>7} {'decode':>7} "
                f"{'tracker':>7} "
                f"{'e2e':>8} {'best':>7} {'fps':>6} {'GFLOP':>6} {'GFLOP/s':>8} {'vs torch':>8} {'cache x':>7} {'dets':>5} "
                f"{'load':>5}")
        out.append(head)
        out.append("-" * len(head))
        for r in sel:
            if r.error and r.processes == 0:
                out.append(f"{r.engine:<13} {r.pipeline:<10} failed: {r.error}")
                continue
            vs = _ratio(base.get(r.pipeline, float("nan")), r.e2e_ms)
            cx = _ratio(rec_e2e.get(r.engine, float("nan")), cache_e2e.get(r.engine, float("nan"))) \
                if r.pipeline == "cache" else float("nan")
            out.append(
                f"{r.engine:<13} {r.pipeline:<10} {r.read_ms:6.1f} {r.preprocess_ms:6.1f} {r.backbone_ms:8.1f} "
                f"{r.head_ms:7.1f} {r.decode_ms:7.1f} "
                f"{r.tracker_ms:7.1f} {r.e2e_ms:8.1f} {r.e2e_best_ms:7.1f} {r.fps:6.2f} {r.gflops_per_frame:6.1f} "
                f"{r.gflops_per_s:8.1f} {vs:7.2f}x " + (f"{cx:6.2f}x" if cx == cx else f"{'':>7}")
                + f" {r.detections:5.0f} {r.load_avg_1m:5.1f}" + (f"  ({r.error})" if r.error else "")
            )
    out.append("\nread = a frame read from a JPEG file and decoded (not in e2e: `mttjdt track` reads the next frame "
               "in a thread while the network runs); prep = normalise, resize, pad; e2e = prep + network + decode + "
               "tracker. best = fastest single frame (e2e); vs torch = e2e speed-up over torch eager fp32 in the same "
               "pipeline; cache x = recompute e2e / cache e2e; load = 1-min load average during the runs (above the "
               "thread count means other work competed for the cores).")
    return "\n".join(out).lstrip("\n")


def write_csv(path: str | Path, rows: list[BenchRow]) -> None:
    """All rows as CSV (written atomically)."""
    import csv

    from mttjdt.fileio import atomic_write

    fields = list(asdict(rows[0]).keys()) if rows else list(BenchRow.__dataclass_fields__)
    with atomic_write(path, "w") as fh:
        wr = csv.DictWriter(fh, fieldnames=fields)
        wr.writeheader()
        for r in rows:
            wr.writerow(asdict(r))

"""The GPU run end to end within a wall-clock budget: ``scripts/gpu_run.sh OUT_DIR MINUTES``.

Made for a GPU machine lent for a few minutes, with only torch, numpy, scipy, pandas, opencv and tqdm installed
(no venv, no network): the repository is put on ``PYTHONPATH`` and run with ``python3``. Phases, each bounded by
its share of the budget (:class:`GpuRunConfig`) and each recorded in ``OUT_DIR/gpu_run.json`` as soon as it ends:

1. environment - torch, CUDA, GPU, cores, shared memory;
2. synthesis - a training split in chunks (seeds ``train_seed``, ``train_seed + 1``, ...; split name
   ``pretrain``, seeds no evaluation split uses), each chunk sized from the speed of the ones before so that the
   phase ends on time, merged into one split by symbolic links; and a held-out split (seed ``heldout_seed``);
3. training - :func:`mttjdt.engine.train.train` in a child process on CUDA: bf16 autocast, channels_last,
   DataLoader workers (the cores minus ``reserved_cores``), EMA, from the default packaged model when one is
   installed (its model config; lr x ``finetune_lr_factor``) else from scratch with the ``cpu`` config's model.
   A short first stage (``calib_steps``) measures the step time so that a checkpoint lands every
   ``checkpoint_interval_s``; the run then resumes exactly. The parent exports the EMA weights of every new
   checkpoint to ``OUT_DIR/model.pt``, so a kill leaves the latest model. A failed or stalled attempt is
   retried with safer settings (no workers, no channels_last; then no bf16), resuming its checkpoint;
4. evaluation - held-out AP50 per class and mAP50 (:func:`mttjdt.engine.train.evaluate_detections`), then
   streaming tracking and MOTA / IDF1 / HOTA under the official VisDrone protocol (:func:`mttjdt.eval.evaluate`);
5. speed - :mod:`mttjdt.engine.gpu_speed` at 1088 x 608: the network half per frame (fp32, fp32 without TF32,
   bf16, channels_last, one CUDA graph per frame), end to end with decode + soft-NMS + tracker, the paper-sized
   network, and the paper's 77 fps on a T4 (TensorRT) beside them; ``torch.compile`` in its own process, started
   before the evaluation so that it compiles meanwhile (when ``speed.compile_min_s`` is left) and timed last.

Outputs in ``OUT_DIR`` (at most 8 files, each under 16 MiB): ``gpu_run.json`` (every number, settings, phase
times, the command), ``model.pt`` (EMA weights, fp32; left out if it would exceed ``max_out_file_bytes``),
``gpu_run_fp16.pt`` + ``gpu_run_fp16.json`` (the same as a packaged fp16 model with its card,
:func:`mttjdt.engine.package.package_model`), ``train_log.jsonl`` (loss terms, lr, step time), and
``gpu_run.log`` (console output, written by the shell script). Data, checkpoints and tracking results go to a
work folder (``--work-dir``; by default a temporary folder, removed at the end unless ``--keep-work``).

``--cpu-smoke`` shrinks every size (:func:`smoke_config`) so that the whole script runs in well under a minute on
a CPU: the test of this module runs it.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

from mttjdt.engine.gpu_speed import SpeedConfig

__all__ = ["GpuRunConfig", "smoke_config", "Budget", "RunRecord", "run", "main", "check_imports",
           "train_config_for", "starting_point", "pick_workers", "export_checkpoint_model", "BLOCKED_MODULES",
           "REQUIRED_MODULES"]

#: Packages the GPU machine does not have (or this run must not need); :func:`check_imports` and the tests make
#: sure that nothing the run imports pulls them.
BLOCKED_MODULES = ("rerun", "motmetrics", "onnx", "onnxscript", "onnxruntime", "matplotlib", "PIL", "nbval",
                   "IPython")

#: Every module the run imports (most of them lazily, inside the phases).
REQUIRED_MODULES = (
    "torch", "numpy", "scipy", "pandas", "cv2", "tqdm",
    "mttjdt.config", "mttjdt.data.synth", "mttjdt.data.visdrone", "mttjdt.data.pairs", "mttjdt.data.categories",
    "mttjdt.model", "mttjdt.model.detector", "mttjdt.model.checkpoint", "mttjdt.model.zoo",
    "mttjdt.model.postprocess", "mttjdt.losses.multi", "mttjdt.engine.train", "mttjdt.engine.ema",
    "mttjdt.engine.checkpoint", "mttjdt.engine.infer", "mttjdt.engine.sources", "mttjdt.engine.bench_model",
    "mttjdt.engine.package", "mttjdt.engine.gpu_speed", "mttjdt.tracking", "mttjdt.eval",
)

#: Bytes of one training pair in a batch beyond its two uint8 crops (targets, boxes), as a fraction of the crops.
_PAIR_OVERHEAD = 0.3
#: Batches each DataLoader worker keeps in flight (torch's default ``prefetch_factor``).
_PREFETCH = 2
#: A worker's batches may use at most this share of the free shared memory (/dev/shm).
_SHM_SHARE = 0.5


@dataclass(frozen=True)
class GpuRunConfig:
    """Every setting of the GPU run. Budget shares are fractions of MINUTES; what is left after the last phase is
    kept for the final writes."""

    # ---- budget shares (the phase deadlines are cumulative: time a phase leaves unused goes to the next)
    #: Environment report + synthesis (the synthesis chunks are sized to end by then).
    synth_share: float = 0.15
    #: Training (child process start-up, calibration, training, final save).
    train_share: float = 0.63
    #: Held-out evaluation: detection AP, tracking, VisDrone metrics.
    eval_share: float = 0.06
    #: Speed measurements (compile variants only while ``speed.compile_min_s`` is left before the speed deadline).
    speed_share: float = 0.13

    # ---- data
    #: Training split: seed of the first chunk (chunk k uses ``train_seed + k``), split name, frames per sequence
    #: and frame size. Many short sequences: a detector trained from scratch mostly needs to see many scenes.
    train_seed: int = 1000
    train_split_name: str = "pretrain"
    train_frames: int = 15
    train_width: int = 960
    train_height: int = 540
    #: The first chunk has this many sequences per synthesis worker (it measures the synthesis speed).
    first_chunk_per_worker: int = 2
    #: A chunk is sized to fill this fraction of the time left (sequences differ in density and cost).
    synth_safety: float = 0.85
    #: No chunk is started for fewer sequences than this many per worker (process start-up would dominate).
    min_chunk_per_worker: int = 1
    #: Upper bound on the training sequences (and on one chunk: sequence names have 3 digits per seed).
    max_train_sequences: int = 3000
    max_chunk_sequences: int = 999
    #: Held-out split (sequences, frames, size, seed, split name): seeds apart from every training chunk.
    heldout_seed: int = 3000
    heldout_split_name: str = "val"
    heldout_sequences: int = 3
    heldout_frames: int = 60
    heldout_width: int = 960
    heldout_height: int = 540

    # ---- training (on top of the ``cpu`` named config)
    #: Pairs per step (random crops of ``crop_size``).
    batch_size: int = 32
    crop_size: int = 384
    #: Peak lr = the cpu config's lr x sqrt(batch_size / its batch size) (square-root scaling for Adam-type
    #: optimizers), capped at ``max_lr``; times ``finetune_lr_factor`` when starting from a packaged model.
    max_lr: float = 2e-3
    finetune_lr_factor: float = 0.5
    #: Linear warm-up steps (the larger lr of a large batch needs a longer start than the cpu config's 30).
    warmup_steps: int = 150
    #: EMA decay per step (about the last 1 / (1 - d) steps averaged); model.pt holds the average.
    ema_decay: float = 0.999
    #: channels_last model and inputs on CUDA (NHWC tensor-core convolutions).
    channels_last: bool = True
    #: DataLoader workers = cores - ``reserved_cores`` (training process, pin-memory thread, this parent),
    #: at most ``max_workers``, and fewer when /dev/shm cannot hold their batches.
    reserved_cores: int = 3
    max_workers: int = 14
    #: Seconds between checkpoints (each is exported to OUT_DIR/model.pt by the parent).
    checkpoint_interval_s: float = 30.0
    #: Steps of the first (calibration) stage; its median step time sets ``checkpoint_every``.
    calib_steps: int = 30
    #: Fewest steps between checkpoints whatever the measured speed.
    min_checkpoint_every: int = 10
    #: Record the loss terms every this many steps.
    log_every: int = 10
    #: Seconds of a training attempt spent outside training steps (process start, imports, data set indexing,
    #: workers, calibration checkpoint, final save): the attempt's time budget is its share minus this.
    train_overhead_s: float = 25.0
    #: An attempt that has not finished calibrating after this many seconds is stopped (a stalled loader).
    calib_timeout_s: float = 150.0
    #: No training attempt is started with fewer seconds of training budget than this.
    min_train_s: float = 20.0
    #: Cap on the training budget in seconds (0 = whatever the training share leaves).
    max_train_s: float = 0.0
    #: Seconds a stopped child gets between SIGTERM and SIGKILL.
    kill_grace_s: float = 10.0
    #: Start from the default packaged model when one is installed (``mttjdt.model.zoo``).
    use_packaged: bool = True
    #: Extra ``--set``-style overrides of the training config (e.g. "pairs.max_frame_gap=2").
    train_overrides: tuple[str, ...] = ()
    #: For the tests of the fallback: the training attempt of this name fails on purpose right after its
    #: calibration checkpoint ("" = none).
    fail_attempt: str = ""

    # ---- evaluation
    tracker_preset: str = "mttjdt"
    #: Evaluation frames per held-out sequence for the detection AP (0 = all).
    eval_frames: int = 0

    # ---- speed
    speed: SpeedConfig = field(default_factory=SpeedConfig)

    # ---- output
    #: A file sent back from the GPU machine must stay under 16 MiB; model.pt above this is left out (the fp16
    #: package stays).
    max_out_file_bytes: int = 16 * 2**20 - 2**16
    #: Name of the fp16 package written beside model.pt (``<name>.pt`` + ``<name>.json``).
    package_name: str = "gpu_run_fp16"
    #: Seconds between the parent's looks at the training child (checkpoint export, deadlines).
    poll_s: float = 2.0

    def __post_init__(self):
        shares = (self.synth_share, self.train_share, self.eval_share, self.speed_share)
        if min(shares) < 0 or sum(shares) > 1.0:
            raise ValueError(f"budget shares must be >= 0 and sum to at most 1, got {shares}")
        if self.batch_size < 1 or self.crop_size < 32 or self.calib_steps < 1 or self.train_frames < 2:
            raise ValueError("batch_size >= 1, crop_size >= 32, calib_steps >= 1, train_frames >= 2")
        if not 0 < self.synth_safety <= 1 or not 0 <= self.ema_decay < 1:
            raise ValueError("synth_safety must lie in (0, 1], ema_decay in [0, 1)")


def smoke_config() -> GpuRunConfig:
    """Every size shrunk so that the whole run takes well under a minute on a CPU (the test of this module)."""
    return GpuRunConfig(
        train_frames=4, train_width=256, train_height=160, first_chunk_per_worker=1, max_train_sequences=2,
        max_chunk_sequences=2, heldout_sequences=1, heldout_frames=6, heldout_width=256, heldout_height=160,
        batch_size=2, crop_size=96, warmup_steps=2, ema_decay=0.9, reserved_cores=0, max_workers=1,
        checkpoint_interval_s=1.0, calib_steps=2, min_checkpoint_every=2, log_every=1, train_overhead_s=4.0,
        calib_timeout_s=60.0, min_train_s=1.0, max_train_s=4.0, use_packaged=False, poll_s=0.5,
        speed=SpeedConfig(height=160, width=256, warmup=1, frames=3, e2e_frames=3, paper_model=True,
                          compile_modes=(), compile_min_s=0.0),
        train_overrides=("model.backbone_width=8", "model.fpn_channels=16", "model.head_convs=1"),
    )


# ------------------------------------------------------------------------------------------------ budget, record


class Budget:
    """The run's wall-clock budget, counted from ``t0`` (epoch seconds; the shell script's start)."""

    def __init__(self, total_s: float, t0: float | None = None):
        self.total_s = float(total_s)
        self.t0 = float(t0) if t0 is not None else time.time()

    def elapsed(self) -> float:
        return time.time() - self.t0

    def remaining(self) -> float:
        return self.total_s - self.elapsed()

    def deadline(self, share_end: float) -> float:
        """Epoch time at which a cumulative share ``share_end`` of the budget is used."""
        return self.t0 + self.total_s * share_end

    @staticmethod
    def left(deadline: float) -> float:
        return deadline - time.time()


def _clean(obj):
    """JSON-safe: NaN/inf -> None, numpy scalars -> Python, tuples -> lists, Paths -> str."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "item") and callable(obj.item) and getattr(obj, "ndim", 1) == 0:
        obj = obj.item()
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    return str(obj)


class RunRecord:
    """The JSON record of the run, rewritten atomically after every change (a kill leaves the last state)."""

    def __init__(self, path: Path, data: dict[str, Any]):
        self.path = Path(path)
        self.data = data
        self.write()

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    def update(self, section: str, values: dict[str, Any]) -> None:
        self.data.setdefault(section, {}).update(values)
        self.write()

    def write(self) -> None:
        from mttjdt.fileio import atomic_write_text

        atomic_write_text(self.path, json.dumps(_clean(self.data), indent=2, allow_nan=False) + "\n")


def _log(msg: str) -> None:
    print(f"[gpu_run {time.strftime('%H:%M:%S')}] {msg}", flush=True)


@contextmanager
def _phase(rec: RunRecord, name: str, budget: Budget, deadline: float) -> Iterator[dict[str, Any]]:
    """Record a phase: status running -> ok / failed (with the error), its seconds and its deadline."""
    t0 = time.time()
    info: dict[str, Any] = {"status": "running", "start_s": round(t0 - budget.t0, 2),
                            "deadline_s": round(deadline - budget.t0, 2)}
    rec.data.setdefault("phases", {})[name] = info
    rec.write()
    _log(f"phase {name}: {max(deadline - t0, 0):.0f} s until its deadline")
    try:
        yield info
        if info["status"] == "running":
            info["status"] = "ok"
    except Exception as exc:  # noqa: BLE001 - a failed phase is recorded; the run goes on with the next one
        info["status"] = "failed"
        info["error"] = f"{type(exc).__name__}: {exc}"[:1000]
        info["traceback"] = traceback.format_exc()[-3000:]
        _log(f"phase {name} FAILED: {info['error']}")
    finally:
        info["seconds"] = round(time.time() - t0, 2)
        rec.write()


# ------------------------------------------------------------------------------------------------- environment


def environment_report() -> dict[str, Any]:
    """Versions, the device and the machine's cores and shared memory."""
    import platform

    import numpy as np
    import torch

    env: dict[str, Any] = {
        "python": platform.python_version(), "platform": platform.platform(), "torch": torch.__version__,
        "numpy": np.__version__, "cuda_available": torch.cuda.is_available(), "torch_cuda": torch.version.cuda,
        "cpu_count": os.cpu_count(), "hostname": platform.node(),
    }
    try:
        import cv2

        env["opencv"] = cv2.__version__
    except ImportError as exc:  # pragma: no cover - opencv is a requirement
        env["opencv"] = f"missing: {exc}"
    if os.path.isdir("/dev/shm"):
        env["shm_free_bytes"] = shutil.disk_usage("/dev/shm").free
    if torch.cuda.is_available():
        props = torch.cuda.get_device_properties(0)
        env.update(
            gpu=torch.cuda.get_device_name(0), gpu_count=torch.cuda.device_count(),
            gpu_memory_gib=round(props.total_memory / 2**30, 1), compute_capability=f"{props.major}.{props.minor}",
            multiprocessors=props.multi_processor_count, cudnn=torch.backends.cudnn.version(),
            bf16_supported=torch.cuda.is_bf16_supported(),
        )
        try:
            q = "name,driver_version,memory.total,clocks.max.sm,power.limit"
            out = subprocess.run(["nvidia-smi", f"--query-gpu={q}", "--format=csv,noheader"], capture_output=True,
                                 text=True, timeout=15)
            env["nvidia_smi"] = out.stdout.strip() or out.stderr.strip()
        except (OSError, subprocess.SubprocessError) as exc:
            env["nvidia_smi"] = f"unavailable: {exc}"
    else:
        env["gpu"] = None
    return env


def check_imports() -> list[str]:
    """Import every module the run needs (:data:`REQUIRED_MODULES`); return them. Raises ImportError naming a
    module that fails; a test runs this with :data:`BLOCKED_MODULES` made unimportable."""
    import importlib

    for name in REQUIRED_MODULES:
        importlib.import_module(name)
    return list(REQUIRED_MODULES)


#: The repository root (this file is mttjdt/engine/gpu_run.py): child processes get it on PYTHONPATH.
_ROOT = Path(__file__).resolve().parents[2]


def _child_env() -> dict[str, str]:
    """The environment of a child process: this one's, with the repository root first on PYTHONPATH."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(_ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def header_image_size(path: str | Path) -> tuple[int, int]:
    """``(width, height)`` of a JPEG or PNG from its header (OpenCV decodes anything else): what
    :func:`mttjdt.data.visdrone.image_size` gives, without Pillow. InputError for a missing or unreadable file."""
    import struct

    from mttjdt.errors import InputError

    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(24)
            if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR":
                w, h = struct.unpack(">II", head[16:24])
                return int(w), int(h)
            if head[:2] == b"\xff\xd8":
                fh.seek(2)
                while True:
                    byte = fh.read(1)
                    while byte and byte != b"\xff":
                        byte = fh.read(1)
                    while byte == b"\xff":
                        byte = fh.read(1)
                    if not byte:
                        break
                    marker = byte[0]
                    if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
                        continue  # markers without a length
                    (length,) = struct.unpack(">H", fh.read(2))
                    if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):  # start of frame
                        _, h, w = struct.unpack(">BHH", fh.read(5))
                        return int(w), int(h)
                    fh.seek(length - 2, 1)
    except FileNotFoundError:
        raise InputError("image not found", path) from None
    except (OSError, struct.error):
        pass
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError("unreadable image", path)
    return int(img.shape[1]), int(img.shape[0])


def ensure_image_size_reader() -> str:
    """Opening a split reads every frame's size with Pillow (``mttjdt.data.visdrone.image_size``), which the GPU
    machine may lack: without Pillow, the modules that use it get :func:`header_image_size` instead. Returns
    what was done (for the record)."""
    import importlib.util

    try:
        have_pil = importlib.util.find_spec("PIL") is not None
    except (ImportError, ValueError):
        have_pil = False
    if have_pil:
        try:
            import PIL.Image  # noqa: F401

            return "pillow"
        except ImportError:
            pass
    import mttjdt.data.visdrone as visdrone
    import mttjdt.eval.io as eval_io

    visdrone.image_size = header_image_size
    eval_io.image_size = header_image_size
    return "header reader (no Pillow): mttjdt.data.visdrone.image_size and mttjdt.eval.io.image_size replaced"


# --------------------------------------------------------------------------------------------------- synthesis


def _merge_splits(chunks: list[Path], out: Path) -> None:
    """One VisDrone-layout split at ``out`` whose sequences and annotation files link to the chunks' ones."""
    if out.exists():
        shutil.rmtree(out)
    (out / "sequences").mkdir(parents=True)
    (out / "annotations").mkdir()
    for chunk in chunks:
        for seq in sorted((chunk / "sequences").iterdir()):
            (out / "sequences" / seq.name).symlink_to(seq.resolve(), target_is_directory=True)
            ann = chunk / "annotations" / f"{seq.name}.txt"
            (out / "annotations" / ann.name).symlink_to(ann.resolve())


def synthesize(cfg: GpuRunConfig, work: Path, deadline: float, workers: int, info: dict[str, Any]) -> tuple[Path, Path]:
    """Write the held-out split and the training chunks (sized to end by ``deadline``); return both split paths.

    ``info`` receives the chunk sizes and seconds, the synthesis rate, and the split sizes.
    """
    from mttjdt.data.synth import SynthConfig, generate_split

    t0 = time.time()
    heldout = work / "heldout"
    hcfg = SynthConfig(num_sequences=cfg.heldout_sequences, num_frames=cfg.heldout_frames,
                       width=cfg.heldout_width, height=cfg.heldout_height, split_name=cfg.heldout_split_name)
    generate_split(heldout, hcfg, seed=cfg.heldout_seed, progress=False, workers=min(workers, cfg.heldout_sequences))
    info["heldout"] = {"path": str(heldout), "sequences": cfg.heldout_sequences, "frames": cfg.heldout_frames,
                       "size": [cfg.heldout_width, cfg.heldout_height], "seed": cfg.heldout_seed,
                       "split_name": cfg.heldout_split_name, "seconds": round(time.time() - t0, 2)}
    chunks: list[Path] = []
    info["chunks"] = []
    total, rate = 0, None
    while total < cfg.max_train_sequences:
        left = deadline - time.time()
        if rate is None:
            n = cfg.first_chunk_per_worker * workers
        else:
            n = int(rate * left * cfg.synth_safety)
            if n < cfg.min_chunk_per_worker * workers:
                break
        n = max(1, min(n, cfg.max_chunk_sequences, cfg.max_train_sequences - total))
        seed = cfg.train_seed + len(chunks)
        path = work / "chunks" / f"{cfg.train_split_name}_s{seed}"
        scfg = SynthConfig(num_sequences=n, num_frames=cfg.train_frames, width=cfg.train_width,
                           height=cfg.train_height, split_name=cfg.train_split_name)
        tc = time.time()
        generate_split(path, scfg, seed=seed, progress=False, workers=workers)
        dt = time.time() - tc
        rate = n / max(dt, 1e-3)  # sequences per second, worker start-up included (a cautious estimate)
        chunks.append(path)
        total += n
        info["chunks"].append({"seed": seed, "sequences": n, "seconds": round(dt, 2)})
        info["sequences_per_s"] = round(rate, 3)
        _log(f"synthesis: chunk seed {seed}: {n} sequences in {dt:.1f} s ({rate:.2f}/s); {total} so far")
    train_dir = work / "train"
    _merge_splits(chunks, train_dir)
    info["train"] = {"path": str(train_dir), "sequences": total, "frames_per_sequence": cfg.train_frames,
                     "pairs": total * (cfg.train_frames - 1), "size": [cfg.train_width, cfg.train_height],
                     "seeds": [cfg.train_seed + i for i in range(len(chunks))], "split_name": cfg.train_split_name}
    return train_dir, heldout


# ---------------------------------------------------------------------------------------------------- training


def starting_point(use_packaged: bool = True, weights_dir: str | Path | None = None) -> dict[str, Any]:
    """Where training starts: the default packaged model (its file and model config) when one is installed and
    ``use_packaged``, else from scratch (``init_weights`` None, the ``cpu`` config's model)."""
    if use_packaged:
        from mttjdt.model.zoo import list_models

        cards = list_models(weights_dir)
        if cards:
            from mttjdt.config import from_dict
            from mttjdt.model.checkpoint import read_checkpoint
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
    from mttjdt.engine.train import named_config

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
        num_threads=0, channels_last=bool(on_gpu and cfg.channels_last), bf16=True,
    )
    return apply_overrides(tc, list(cfg.train_overrides))


def export_checkpoint_model(last_pt: Path, out_path: Path) -> dict[str, Any]:
    """Write the model of a training checkpoint (its EMA weights when it has them) as a model checkpoint at
    ``out_path`` (atomic); also returns the checkpoint's step, time and loss history."""
    import torch

    from mttjdt.fileio import atomic_write_bytes
    from mttjdt.model.checkpoint import CHECKPOINT_FORMAT, CHECKPOINT_VERSION

    obj = torch.load(last_pt, map_location="cpu", weights_only=True)
    st = obj["extra"]["training_state"]
    ema = st.get("ema")
    sd = ema["weights"] if ema else obj["state_dict"]
    extra = {"train_config": st["train_config"], "step": st["step"], "elapsed_s": st["elapsed_s"],
             "ema": ema is not None, "init_weights": st.get("init_weights"),
             "source": "periodic training checkpoint (last.pt), exported by mttjdt.engine.gpu_run"}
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
    from mttjdt.config import from_dict
    from mttjdt.engine.train import TrainConfig, train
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
            cfg = from_dict(TrainConfig, spec["train_config"], where="train_config.")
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


def _stop(proc: subprocess.Popen, grace_s: float) -> None:
    """Stop a child started in its own session, with its DataLoader workers: SIGTERM to its process group, then
    SIGKILL after ``grace_s``."""
    if proc.poll() is not None:
        return
    for sig, wait in ((signal.SIGTERM, grace_s), (signal.SIGKILL, grace_s)):
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            return
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


#: The attempts of the training phase: each later one changes these settings (resuming the checkpoint so far).
TRAIN_ATTEMPTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("primary", {}),
    ("no-workers", {"num_workers": 0, "channels_last": False}),
    ("no-workers-fp32", {"num_workers": 0, "channels_last": False, "bf16": False}),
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
             f"{tcfg.batch_size}, lr {tcfg.lr:.2e}, bf16 {tcfg.bf16}, channels_last {tcfg.channels_last}, "
             f"{'resuming' if resume else 'fresh'}")
        t0 = time.time()
        proc = subprocess.Popen([sys.executable, "-m", "mttjdt.engine.gpu_run", "--train-worker", str(spec_path)],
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
    from mttjdt.engine.package import package_model
    from mttjdt.fileio import atomic_write_bytes

    files = rec.data.setdefault("files", {})
    size = model_path.stat().st_size
    if size <= cfg.max_out_file_bytes:
        atomic_write_bytes(out / "model.pt", model_path.read_bytes())
        files["model.pt"] = {"bytes": size, "what": "EMA weights, fp32 model checkpoint (mttjdt track --weights)"}
    else:
        files["model.pt"] = {"left_out": f"{size} bytes is over the {cfg.max_out_file_bytes} byte limit"}
    base = {"training": {k: rec.data.get("training", {}).get(k) for k in ("start", "result", "device")},
            "data": rec.data.get("data"), "produced_by": "scripts/gpu_run.sh (mttjdt.engine.gpu_run)"}
    try:
        package_model(model_path, cfg.package_name, _clean({**base, **(card or {})}), out_dir=out)
        files[f"{cfg.package_name}.pt"] = {"what": "the same weights as float16 (a packaged model; card beside it)"}
    except Exception as exc:  # noqa: BLE001 - model.pt is there; the package is a convenience
        files[f"{cfg.package_name}.pt"] = {"error": f"{type(exc).__name__}: {exc}"[:500]}


# -------------------------------------------------------------------------------------------------- evaluation


class _DeviceModel:
    """A model on a device, seen as a CPU model: inputs go to the device, head outputs come back. Lets
    :func:`mttjdt.engine.train.evaluate_detections` (which feeds CPU tensors) run the network on a GPU."""

    def __init__(self, model, device):
        self.model = model.to(device).eval()
        self.cfg = model.cfg
        self.device = device

    def eval(self):
        self.model.eval()
        return self

    def extract(self, x):
        return self.model.extract(x.to(self.device))

    def head(self, feats_prev, feats_cur):
        return {k: (None if v is None else v.float().cpu()) for k, v in self.model.head(feats_prev, feats_cur).items()}

    def locations(self, hw):
        return self.model.locations(hw)


def evaluate_phase(cfg: GpuRunConfig, model_path: Path, heldout: Path, work: Path, deadline: float,
                   info: dict[str, Any], rec: RunRecord) -> None:
    """Held-out detection AP (per class, mAP50) and, time permitting, tracking + VisDrone MOTA / IDF1 / HOTA."""
    import torch

    from mttjdt.data.categories import category_name
    from mttjdt.engine.train import evaluate_detections
    from mttjdt.model import load_checkpoint, postprocess_config_for

    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    model, mcfg, _ = load_checkpoint(model_path)
    t0 = time.time()
    try:
        det = evaluate_detections(_DeviceModel(model, device), heldout, max_frames_per_sequence=cfg.eval_frames)
        where = str(device)
    except Exception as exc:  # noqa: BLE001 - an evaluator that cannot take the adapter: the CPU
        _log(f"evaluation: detection AP on {device} failed ({exc}); on the CPU instead")
        model = model.cpu()
        det = evaluate_detections(model, heldout, max_frames_per_sequence=cfg.eval_frames)
        where = "cpu"
    per_class = {f"{int(c)} {category_name(int(c))}": v for c, v in det.get("ap50_per_class", {}).items()}
    info["detection"] = {**det, "mAP50": det.get("ap50"), "ap50_per_class_named": per_class, "device": where,
                         "seconds": round(time.time() - t0, 2)}
    rec.write()
    _log(f"evaluation: mAP50 {det.get('ap50', float('nan')):.4f} on the held-out split")
    if Budget.left(deadline) < 5:
        info["tracking"] = {"skipped": "no time left in the evaluation share"}
        return
    from mttjdt.data.visdrone import open_split
    from mttjdt.engine.infer import OnlineTracker, TorchBackend, config_fingerprint, track_sources
    from mttjdt.engine.sources import from_sequence
    from mttjdt.eval import evaluate
    from mttjdt.tracking import preset

    t0 = time.time()
    model.to(device)
    backend = TorchBackend(model, mcfg, device=str(device))
    post_cfg = postprocess_config_for(mcfg)
    tracker_cfg = preset(cfg.tracker_preset)
    online = OnlineTracker(backend, post_cfg, tracker_cfg)
    res_dir = work / "results"
    fp = config_fingerprint(mcfg, post_cfg, tracker_cfg, extra={"model": str(model_path), "t": time.time()})
    split = open_split(heldout)
    track_sources([from_sequence(s) for s in split.sequences], online, res_dir, fp, save_dets=False, progress=False)
    track_s = time.time() - t0
    n_frames = sum(s.num_frames for s in split.sequences)
    result = evaluate(heldout, res_dir, protocol="visdrone", classes="all")
    d = result.to_dict()
    info["tracking"] = {"protocol": "visdrone", "classes": "all", "tracker_preset": cfg.tracker_preset,
                        "device": str(device), "precision": "fp32", "overall": d["OVERALL"],
                        "per_sequence": {k: v for k, v in d.items() if k not in ("OVERALL", "per_class")},
                        "per_class": d.get("per_class"), "frames": n_frames, "track_seconds": round(track_s, 2),
                        "seconds": round(time.time() - t0, 2)}
    o = d["OVERALL"]
    _log(f"evaluation: MOTA {o.get('MOTA')} IDF1 {o.get('IDF1')} HOTA {o.get('HOTA')} (visdrone protocol)")


# ------------------------------------------------------------------------------------------------------- speed


#: Frames handed to a compile process (cycled; network time does not depend on the content).
_COMPILE_FRAMES = 16


def speed_frames(cfg: GpuRunConfig, heldout: Path | None) -> tuple[list, str]:
    """The frames the speed phase cycles through, at its size: the first held-out sequence resized (its objects
    give decoding and the tracker their real load), or synthetic frames without one; and what they are."""
    sc = cfg.speed
    hw = (sc.height, sc.width)
    n = sc.warmup + max(sc.frames, sc.e2e_frames)
    if heldout is not None:
        from mttjdt.engine.bench_model import frames_from_data

        return (frames_from_data(heldout, min(n, cfg.heldout_frames), hw),
                f"held-out sequence 1 resized to {sc.width}x{sc.height}, cycled")
    from mttjdt.engine.bench_model import synthetic_frames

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
            proc = subprocess.Popen([sys.executable, "-m", "mttjdt.engine.gpu_run", "--compile-worker", str(spec_path)],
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

    from mttjdt.engine import gpu_speed as gs
    from mttjdt.engine.train import named_config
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

    for v in gs.VARIANTS:
        if v.name not in first:
            run_variant(v.name, v, model, ref)

    if compile_jobs:
        finish_compile_jobs(compile_jobs, work, deadline, info, cfg.kill_grace_s)
        rec.write()


# --------------------------------------------------------------------------------------------------------- run


def _summary(rec: RunRecord) -> dict[str, Any]:
    d = rec.data
    ev = d.get("evaluation", {})
    sp = d.get("speed", {})
    tr = d.get("training", {}).get("result", {})
    nets = {k: v["fps"] for k, v in sp.get("variants", {}).items() if "fps" in v and not k.startswith("paper/")}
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

            from mttjdt.engine.train import pick_num_threads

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
    """``python -m mttjdt.engine.gpu_run OUT_DIR MINUTES [--cpu-smoke] [--work-dir DIR] [--keep-work]
    [--set k=v ...]`` (and the internal ``--train-worker SPEC`` / ``--compile-worker SPEC``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--train-worker"]:
        return train_worker_main(argv[1])
    if argv[:1] == ["--compile-worker"]:
        from mttjdt.engine.gpu_speed import compile_worker_main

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

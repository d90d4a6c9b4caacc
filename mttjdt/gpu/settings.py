"""Settings of the GPU run (:mod:`mttjdt.gpu.run`): :class:`GpuRunConfig` (budget shares, data, training,
evaluation, speed and output settings), :func:`smoke_config` (the tiny sizes of ``--cpu-smoke``), and the module
lists the import rule of the run is checked against (:data:`BLOCKED_MODULES`, :data:`REQUIRED_MODULES`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from mttjdt.gpu.speed import SpeedConfig

__all__ = ["GpuRunConfig", "smoke_config", "BLOCKED_MODULES", "REQUIRED_MODULES"]

#: Packages the GPU machine does not have (or this run must not need); :func:`check_imports` and the tests make
#: sure that nothing the run imports pulls them.
BLOCKED_MODULES = ("rerun", "motmetrics", "onnx", "onnxscript", "onnxruntime", "matplotlib", "PIL", "nbval",
                   "IPython")

#: Every module the run imports (most of them lazily, inside the phases).
REQUIRED_MODULES = (
    "torch", "numpy", "scipy", "pandas", "cv2", "tqdm",
    "mttjdt.config", "mttjdt.data.synth", "mttjdt.data.visdrone", "mttjdt.data.pairs", "mttjdt.data.categories",
    "mttjdt.model", "mttjdt.model.detector", "mttjdt.model.checkpoint", "mttjdt.model.checkpoint_file",
    "mttjdt.model.zoo", "mttjdt.model.postprocess", "mttjdt.losses.multi", "mttjdt.train.config", "mttjdt.train.loop",
    "mttjdt.train.ema", "mttjdt.train.detection_eval", "mttjdt.precision",
    "mttjdt.train.state", "mttjdt.infer.stream", "mttjdt.infer.sources", "mttjdt.bench.model",
    "mttjdt.train.package", "mttjdt.gpu.speed", "mttjdt.gpu.settings",
    "mttjdt.gpu.record", "mttjdt.gpu.env", "mttjdt.gpu.synth", "mttjdt.gpu.train",
    "mttjdt.gpu.eval", "mttjdt.gpu.speed_phase", "mttjdt.gpu.run",
    "mttjdt.tracking", "mttjdt.eval",
)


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

"""The training loop on frame pairs of a VisDrone-layout split: resumable, DDP, EMA, the engine chosen from the
machine. Its settings and named configs are :mod:`mttjdt.train.config`.

Reproducibility and ``--resume``: the model is initialised from ``seed``; every pair's augmentation is a pure
function of (seed, epoch, index); the epoch's order is a permutation drawn from (seed, epoch); the learning rate is
a pure function of the step (and, under a time budget, of the accumulated training time saved in the checkpoint).
A checkpoint (``RUN_DIR/last.pt``, atomic, every ``checkpoint_every`` steps and at the end) holds model, optimizer,
step, data position, time and RNG state, so a killed run resumed with ``--resume`` reaches the same parameters as an
uninterrupted one (exactly for step budgets; time budgets end at a machine-dependent step).

Distributed: under ``torchrun`` (``WORLD_SIZE`` > 1) the process group is initialised (gloo on CPU, nccl on GPU),
the model is wrapped in DistributedDataParallel, each rank takes its slice of every global batch, and rank 0 alone
writes checkpoints and shows progress.
"""

from __future__ import annotations

import functools
import json
import os
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mttjdt.config import to_dict
from mttjdt.errors import InputError
from mttjdt.fileio import atomic_write_text
from mttjdt.train.config import TrainConfig, lr_at, named_config, progress, train_config_from_dict

__all__ = ["train", "epoch_order", "pick_num_threads"]


def pick_num_threads(max_threads: int | None = None, size: int = 384, reps: int = 12, margin: float = 1.2,
                     verdicts: int = 3) -> int:
    """All cores (torch's default) or 1 thread, by timing a bf16-sized matmul probe with each (~0.2 s a verdict).

    Several threads win only when they are ``margin`` times faster: with other processes on the cores, OpenMP
    threads wait on each other and a multi-threaded step can be many times slower than a single-threaded one.
    One probe on an idle 2-core VM says "1 thread" about one time in ten (measured: 3 of 30, the two timings
    interleaved or not), which halves a whole training run and everything after it in the process; so 1 thread is
    chosen only when ``verdicts`` probes in a row agree (all cores as soon as one disagrees). Leaves torch's thread
    count as it found it.
    """
    import torch

    n = max_threads or torch.get_num_threads()
    if n <= 1:
        return 1
    before = torch.get_num_threads()
    a, b = torch.randn(size, size), torch.randn(size, size)

    def probe(k: int) -> float:
        torch.set_num_threads(k)
        torch.mm(a, b)
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            for _ in range(reps):
                torch.mm(a, b)
            best = min(best, time.perf_counter() - t0)
        return best

    try:
        for _ in range(max(1, int(verdicts))):
            one, many = probe(1), probe(n)
            if many * margin < one:
                return n
        return 1
    finally:
        torch.set_num_threads(before)


def _restores_num_threads(fn):
    """``train`` sets torch's (process-wide) thread count for its steps; put it back when it returns or raises, so
    what runs next in the process (the demo's tracking stage, a notebook's next cell) is not left on 1 thread."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        import torch

        before = torch.get_num_threads()
        try:
            return fn(*args, **kwargs)
        finally:
            torch.set_num_threads(before)

    return wrapper


def _dist_env() -> tuple[int, int, int]:
    return int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1)), int(os.environ.get("LOCAL_RANK", 0))


def _param_groups(model, weight_decay: float):
    decay, no_decay = [], []
    for name, p in model.named_parameters():
        if not p.requires_grad:
            continue
        (no_decay if p.ndim <= 1 or name.endswith(".bias") else decay).append(p)
    return [{"params": decay, "weight_decay": weight_decay}, {"params": no_decay, "weight_decay": 0.0}]


def _make_optimizer(cfg: TrainConfig, model):
    import torch

    groups = _param_groups(model, cfg.weight_decay)
    if cfg.optimizer == "adamw":
        return torch.optim.AdamW(groups, lr=cfg.lr)
    if cfg.optimizer == "adam":
        return torch.optim.Adam(groups, lr=cfg.lr)
    return torch.optim.SGD(groups, lr=cfg.lr, momentum=cfg.momentum)


def epoch_order(seed: int, epoch: int, n: int) -> np.ndarray:
    """The order of pair indices in an epoch (a permutation drawn from (seed, epoch))."""
    return np.random.default_rng((int(seed), 7919, int(epoch))).permutation(n)


def _targets_for_batch(batch, points_t, strides_t, cfg: TrainConfig):
    import torch

    from mttjdt.losses.targets import assign_targets

    out = []
    for boxes, present, classes, ign in zip(batch["boxes_xyxy"], batch["present"], batch["classes"], batch["ignored_xyxy"]):
        out.append(assign_targets(points_t, strides_t, boxes, present, classes, ign, cfg.loss.targets, cfg.model.get_point))
    return out


#: The per-item batch entries that the training targets are assigned from (dropped once the targets exist).
_TARGET_INPUTS = ("boxes_xyxy", "present", "classes", "ids", "ignored_xyxy")


class _PairCollate:
    """The DataLoader's collate function (a class, so that workers started by spawn or forkserver can unpickle it):
    :func:`~mttjdt.data.pairs.collate_pairs`, and with ``with_targets`` the batch's training targets assigned on
    the CPU (``batch["targets"]``: each target key stacked over the batch, e.g. ``labels`` [B, L]) in place of the
    per-item boxes they come from. On a GPU this keeps the assignment's many small, synchronising operations off the
    device and, with workers, off the training process."""

    def __init__(self, cfg: TrainConfig, with_targets: bool):
        self.cfg = cfg
        self.with_targets = with_targets
        self._locations: dict = {}

    def __call__(self, items: list[dict]) -> dict:
        import torch

        from mttjdt.data.pairs import collate_pairs
        from mttjdt.model.detector import compute_locations

        batch = collate_pairs(items, self.cfg.model.size_divisor)
        if self.with_targets:
            hw = tuple(batch["images"].shape[-2:])
            if hw not in self._locations:
                pts, strd = compute_locations(self.cfg.model, hw)
                self._locations[hw] = (torch.from_numpy(pts), torch.from_numpy(strd))
            per_image = _targets_for_batch(batch, *self._locations[hw], self.cfg)
            batch["targets"] = {k: torch.stack([t[k] for t in per_image]) for k in per_image[0]}
            for k in _TARGET_INPUTS:  # consumed: fewer tensors to pass between processes and to pin
                del batch[k]
        return batch


class _EpochBatches:
    """The batch sampler of the run's one DataLoader: the current epoch's batches, replaced at each epoch (so that
    persistent workers serve every epoch)."""

    def __init__(self):
        self.batches: list = []

    def __iter__(self):
        return iter(self.batches)

    def __len__(self) -> int:
        return len(self.batches)


def _loader_worker_init(worker_id: int) -> None:
    """A DataLoader worker decodes and warps with OpenCV on one thread (torch already runs one per worker): many
    workers with a thread pool each would oversubscribe the cores."""
    import cv2

    cv2.setNumThreads(1)


@_restores_num_threads
def train(
    data_dir: str | Path,
    out_dir: str | Path,
    cfg: TrainConfig | None = None,
    resume: bool = False,
    backbone_weights: str | Path | None = None,
    progress_bar: bool = True,
    stop_after_steps: int | None = None,
    overrides_on_resume: list[str] | None = None,
    init_weights: str | Path | None = None,
    prune: bool = False,
    log: Callable[[str], None] | None = print,
) -> dict[str, Any]:
    """Train on the split at ``data_dir``; write checkpoints to ``out_dir``; return a summary dict.

    The first thing it says (through ``log``; None = silent) is the engine choice
    (``engine: torch bf16 (AMX: native bf16)``), also kept in ``out_dir/engine.json``, the checkpoints and the
    summary's ``engine``.

    ``resume``: continue from ``out_dir/last.pt`` with its saved config (``overrides_on_resume`` may change the
    budgets); no checkpoint there = start fresh. ``init_weights``: a model checkpoint (or packaged model file) to
    start from with a fresh schedule and optimizer (fine-tuning); its model config must equal ``cfg.model``
    (InputError naming the fields that differ). Ignored when resuming. ``prune``: ``cfg.model`` may be narrower than
    ``init_weights``' model (:data:`mttjdt.model.prune.PRUNABLE_FIELDS`); the weights are pruned to it first, keeping
    each layer's strongest channels (:func:`mttjdt.model.prune.prune_to`). ``stop_after_steps``: return after this
    many total steps as if killed (for tests), leaving the last periodic checkpoint. Writes ``last.pt`` (training
    state), ``model.pt`` (final model; the EMA weights when ``ema_decay`` > 0, then also ``model_raw.pt``),
    ``config.json`` and ``log.jsonl``.
    """
    import torch
    import torch.distributed as dist
    from torch.utils.data import DataLoader

    from mttjdt.config import apply_overrides
    from mttjdt.data.pairs import PairDataset
    from mttjdt.train.state import load_training_state, save_training_state
    from mttjdt.losses.multi import mttjdt_loss
    from mttjdt.model.checkpoint_file import save_checkpoint
    from mttjdt.model.detector import build_model, compute_locations

    out = Path(out_dir)
    rank, world, local_rank = _dist_env()
    distributed = world > 1
    if distributed and not dist.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        dist.init_process_group(backend)
    device = torch.device(f"cuda:{local_rank}") if torch.cuda.is_available() else torch.device("cpu")
    on_gpu = device.type == "cuda"
    if on_gpu:
        torch.cuda.set_device(device)
        torch.backends.cudnn.benchmark = True  # fixed crop sizes: pick the fastest convolution kernels once

    last = out / "last.pt"
    state = None
    if resume and last.is_file():
        state, model_sd, _ = load_training_state(last)
        cfg = train_config_from_dict(state["train_config"], where=f"{last}: train_config.")
        if overrides_on_resume:
            cfg = apply_overrides(cfg, overrides_on_resume)
    cfg = cfg or named_config("cpu")
    if cfg.num_threads:
        torch.set_num_threads(cfg.num_threads)
    elif on_gpu:  # the GPU does the arithmetic: leave the cores to the DataLoader workers
        torch.set_num_threads(max(1, (os.cpu_count() or 1) - cfg.num_workers))
    else:
        torch.set_num_threads(pick_num_threads())

    torch.manual_seed(cfg.seed)
    model = build_model(cfg.model, backbone_weights=backbone_weights if state is None else None).to(device)
    from mttjdt.precision import choose_torch

    choice = choose_torch(cfg.precision, model, cfg.model, device=str(device), purpose="training")
    if rank == 0 and log is not None:
        log(choice.line())
    if cfg.channels_last:
        model = model.to(memory_format=torch.channels_last)
    if state is not None:
        model.load_state_dict(model_sd, strict=True)
        init_weights = state.get("init_weights")  # recorded again in the checkpoints this run writes
        prune = bool(state.get("init_pruned", False))
    elif init_weights is not None:
        from mttjdt.model.checkpoint import load_checkpoint

        init_model, _, _ = load_checkpoint(init_weights, expected_config=None if prune else cfg.model)
        if prune:
            from mttjdt.model.prune import prune_to

            try:
                init_model = prune_to(init_model.float(), cfg.model)
            except ValueError as exc:
                raise InputError(f"cannot prune to the run's model config: {exc}", init_weights) from None
        model.load_state_dict({k: v.float() if v.is_floating_point() else v
                               for k, v in init_model.state_dict().items()}, strict=True)
        del init_model
    from mttjdt.train.freeze import apply_freeze, frozen_modules_to_eval

    apply_freeze(model, cfg.freeze)  # before the optimizer and DDP: neither holds a fixed parameter
    ema = None
    if cfg.ema_decay > 0:
        from mttjdt.train.ema import ModelEMA

        ema = ModelEMA(model, cfg.ema_decay)
        if state is not None and state.get("ema") is not None:
            ema.load_state_dict(state["ema"])
    optimizer = _make_optimizer(cfg, model)
    if state is not None:
        optimizer.load_state_dict(state["optimizer"])
        torch.set_rng_state(state["torch_rng"])
    ddp_model = model
    if distributed:
        from torch.nn.parallel import DistributedDataParallel

        ddp_model = DistributedDataParallel(model, device_ids=[local_rank] if device.type == "cuda" else None)

    dataset = PairDataset(data_dir, cfg.pairs, seed=cfg.seed)
    if len(dataset) == 0:
        raise InputError("no training pairs: every sequence needs at least 2 frames", data_dir)
    global_batch = cfg.batch_size * world
    steps_per_epoch = len(dataset) // global_batch
    if steps_per_epoch == 0:
        raise InputError(f"{len(dataset)} pairs are fewer than one global batch of {global_batch}", data_dir)

    step = int(state["step"]) if state else 0
    epoch = int(state["epoch"]) if state else 0
    batch_in_epoch = int(state["batch_in_epoch"]) if state else 0
    elapsed = float(state["elapsed_s"]) if state else 0.0
    history: list = list(state.get("history", [])) if state else []

    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "config.json", json.dumps(to_dict(cfg), indent=2) + "\n")
        atomic_write_text(out / "engine.json", json.dumps(choice.to_dict(), indent=2) + "\n")

    def save_state():
        if rank != 0:
            return
        save_training_state(
            last, model, cfg.model,
            {
                "train_config": to_dict(cfg), "step": step, "epoch": epoch, "batch_in_epoch": batch_in_epoch,
                "elapsed_s": elapsed, "optimizer": optimizer.state_dict(), "torch_rng": torch.get_rng_state(),
                "history": history, "world_size": world,
                "ema": ema.state_dict() if ema is not None else None,
                "init_weights": None if init_weights is None else str(init_weights),
                "init_pruned": bool(prune),
            },
        )
        atomic_write_text(out / "log.jsonl", "".join(json.dumps(h) + "\n" for h in history))

    def done() -> bool:
        return progress(cfg, step, steps_per_epoch, elapsed) >= 1.0

    loc_cache: dict = {}
    bar = None
    if rank == 0 and progress_bar:
        from tqdm.auto import tqdm

        total = cfg.max_steps or (cfg.epochs * steps_per_epoch if cfg.epochs else None)
        bar = tqdm(total=total, initial=step, desc="train", unit="step", dynamic_ncols=True)
    ddp_model.train()
    frozen_modules_to_eval(model, cfg.freeze)
    autocast = torch.autocast(device.type, dtype=torch.bfloat16, enabled=choice.bf16)
    collate = _PairCollate(cfg, with_targets=on_gpu)
    epoch_batches = _EpochBatches()
    workers = {"num_workers": cfg.num_workers, "pin_memory": on_gpu}
    if cfg.num_workers > 0:
        workers.update(persistent_workers=True, worker_init_fn=_loader_worker_init,
                       multiprocessing_context=cfg.worker_start_method)
    loader = DataLoader(dataset, batch_sampler=epoch_batches, collate_fn=collate, **workers)
    interrupted = False
    while not done():
        order = epoch_order(cfg.seed, epoch, len(dataset))
        batches = [
            [(epoch, int(i)) for i in order[b * global_batch + rank * cfg.batch_size: b * global_batch + (rank + 1) * cfg.batch_size]]
            for b in range(batch_in_epoch, steps_per_epoch)
        ]
        epoch_batches.batches = batches
        t0 = time.perf_counter()  # a step's time includes loading its batch and writing checkpoints
        for batch in loader:
            imgs = batch["images"].to(device, non_blocking=True)  # (B, 2, 3, H, W) uint8
            hw = tuple(imgs.shape[-2:])
            if hw not in loc_cache:
                pts, strd = compute_locations(cfg.model, hw)
                loc_cache[hw] = (torch.from_numpy(pts).to(device), torch.from_numpy(strd).to(device))
            points_t, strides_t = loc_cache[hw]
            if "targets" in batch:  # assigned on the CPU by the collate (GPU runs): one copy per target key
                stacked = {k: v.to(device, non_blocking=True) for k, v in batch["targets"].items()}
                targets = [{k: v[i] for k, v in stacked.items()} for i in range(imgs.shape[0])]
            else:
                targets = _targets_for_batch(batch, points_t, strides_t, cfg)
            for g in optimizer.param_groups:
                g["lr"] = lr_at(cfg, step, steps_per_epoch, elapsed)
            x_prev = model.normalize(imgs[:, 0])  # on the device, with the model's mean/std buffers
            x_cur = model.normalize(imgs[:, 1])
            if cfg.channels_last:
                x_prev = x_prev.contiguous(memory_format=torch.channels_last)
                x_cur = x_cur.contiguous(memory_format=torch.channels_last)
            with autocast:
                raw = ddp_model(x_prev, x_cur, prev_grad=cfg.prev_frame_grad)
            loss, terms = mttjdt_loss(raw, targets, points_t, cfg.loss, cfg.model.get_point,
                                      quality=cfg.model.quality_target or "none")
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip_norm > 0:
                torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip_norm)
            optimizer.step()
            if ema is not None:
                ema.update(model)
            dt = time.perf_counter() - t0
            if distributed:
                flag = torch.tensor([dt], dtype=torch.float64, device=device)  # nccl reduces device tensors only
                dist.all_reduce(flag, op=dist.ReduceOp.MAX)  # every rank agrees on the elapsed time
                dt = float(flag)
            elapsed += dt
            step += 1
            batch_in_epoch += 1
            if batch_in_epoch >= steps_per_epoch:
                epoch, batch_in_epoch = epoch + 1, 0
            if step % cfg.log_every == 0 or step == 1:
                history.append({"step": step, "loss": float(loss.detach()), **terms, "lr": optimizer.param_groups[0]["lr"],
                                "step_s": round(dt, 4), "elapsed_s": round(elapsed, 2)})
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{float(loss.detach()):.3f}", cls=f"{terms['cls']:.3f}", reg=f"{terms['reg']:.3f}",
                                id=f"{terms['id']:.3f}", lr=f"{optimizer.param_groups[0]['lr']:.1e}")
            if step % cfg.checkpoint_every == 0:
                save_state()
            t0 = time.perf_counter()
            if stop_after_steps is not None and step >= stop_after_steps:
                interrupted = True
                break
            if done():
                break
        if interrupted:
            break
    if bar is not None:
        bar.close()
    if distributed:
        summary_sync = _rank_weight_sums(model, world)
    summary = {"step": step, "epoch": epoch, "elapsed_s": elapsed, "steps_per_epoch": steps_per_epoch,
               "interrupted": interrupted, "last_loss": history[-1] if history else None, "out": str(out),
               "num_threads": torch.get_num_threads(), "engine": choice.to_dict()}
    if not interrupted:
        if step % cfg.checkpoint_every != 0:
            save_state()
        if rank == 0:
            model.eval()
            extra = {"train_config": to_dict(cfg), "engine": choice.to_dict(), "step": step, "elapsed_s": elapsed,
                     "init_weights": None if init_weights is None else str(init_weights),
                     "init_pruned": bool(prune)}
            if ema is not None:
                save_checkpoint(out / "model_raw.pt", model, cfg.model, {**extra, "ema": False})
                ema.copy_to(model)
                extra["ema"] = True
            save_checkpoint(out / "model.pt", model, cfg.model, extra)
    if distributed:
        # every rank's weights, compared: DDP averages the gradients, so ranks that saw different batches still
        # end with the same weights (RUN_DIR/ddp.json; a divergence is an error, not a silent average of noise)
        summary.update(summary_sync)
        if rank == 0:
            atomic_write_text(out / "ddp.json", json.dumps(summary_sync, indent=2) + "\n")
        dist.barrier()
        if not summary_sync["ranks_in_sync"]:
            raise RuntimeError(f"DDP ranks ended with different weights: {summary_sync['rank_weight_sums']}")
    return summary


def _rank_weight_sums(model, world: int) -> dict[str, Any]:
    """Per rank, the float64 sum of every parameter tensor, gathered from all ranks (a collective: every rank
    calls it): ``rank_weight_sums`` (one total per rank) and ``ranks_in_sync`` (all tensors' sums identical)."""
    import torch
    import torch.distributed as dist

    sums = torch.stack([p.detach().double().sum() for p in model.parameters()]).cpu()  # (P,)
    gathered = [torch.zeros_like(sums) for _ in range(world)]
    dist.all_gather(gathered, sums)
    return {"rank_weight_sums": [float(g.sum()) for g in gathered],
            "ranks_in_sync": all(torch.equal(g, gathered[0]) for g in gathered)}

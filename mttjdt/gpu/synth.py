"""The synthesis phase of the GPU run (:mod:`mttjdt.gpu.run`): the held-out split, then training chunks
each sized from the speed of the ones before so that the phase ends on time, merged into one split by links."""

from __future__ import annotations

import shutil
import time
from pathlib import Path
from typing import Any

from mttjdt.gpu.record import _log
from mttjdt.gpu.settings import GpuRunConfig

__all__ = ["synthesize"]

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

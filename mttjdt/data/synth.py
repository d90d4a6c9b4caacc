"""The synthetic UAV benchmark: VisDrone2019-MOT-layout splits whose difficulties are those of real drone video.

What it makes real (each a named field of :class:`SynthConfig`):

* tiny objects -- a per-sequence ground resolution (``pixels_per_metre``) puts most boxes at 8-60 px; per-class real
  sizes in metres, per-object jitter, zoom during the sequence;
* the 10 VisDrone categories with the VisDrone class imbalance (``class_shares``: cars and pedestrians dominate,
  awning-tricycles and buses are rare), each with its own look (shape, parts, colours, size), so they can be told apart;
* densities from about 10 to over 100 annotated objects per frame (``densities``: the real test-dev ones);
* a cluttered, textured ground: road grid with lanes and markings, sidewalks, buildings with roofs and rooftop units,
  parking lots, parks, plazas, small clutter;
* static occluders (tree canopies, shelters) drawn over the objects, with the occlusion column filled (VisDrone: 0 none,
  1 partial 1-50 %, 2 heavy 50-100 %); objects hidden beyond ``min_visible_fraction`` are not annotated in that frame
  but keep their id when they come out (the occlusion column counts the static occluders only, not objects
  overlapping each other -- as at intersections and in queues, which happen too);
* truncation at the border (truncation column 1 for 1-50 % outside; beyond ``max_truncation`` not annotated);
* day / dusk / night light (night: street lamps, headlights), sensor noise, motion blur from camera motion;
* ignored regions (category 0, score 0, one id each) with dense unannotated crowds inside;
* camera motion from :mod:`mttjdt.data.camera_motion`, calibrated against the real VisDrone motion;
* traffic that follows lanes, keeps its distance, turns at intersections; parked vehicles; pedestrians that walk,
  wander and turn, sitting/standing "people".

Output layout (exactly VisDrone's)::

    OUT/sequences/<seq>/0000001.jpg ...
    OUT/annotations/<seq>.txt            frame,id,x,y,w,h,score,category,truncation,occlusion
    OUT/camera_motion/GMC-<seq>.txt      the true per-frame camera motion (format of the real GMC files)
    OUT/synth_manifest.json              config, seed, per-sequence statistics and a content hash

Everything is drawn from ``numpy.random.Generator`` streams seeded by ``(seed, split name, sequence index)``: the
same seed gives byte-identical files.

Modules: :mod:`mttjdt.data.synth_config` (``SynthConfig``, the presets), :mod:`mttjdt.data.synth_sequence` (one
sequence: world, simulation, rendering, annotation), :mod:`mttjdt.data.synth_scene` (the ground),
:mod:`mttjdt.data.synth_sprites` (the objects' looks); this module writes splits and the benchmark.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from mttjdt.config import from_dict, to_dict
from mttjdt.data.camera_motion import write_gmc_file
from mttjdt.data.synth_config import PRESETS, SynthConfig, preset_configs, sequence_names
from mttjdt.data.synth_sequence import _seq_rng, _Sequence
from mttjdt.errors import InputError
from mttjdt.fileio import atomic_write_text

__all__ = [
    "SynthConfig",
    "PRESETS",
    "preset_configs",
    "generate_split",
    "make_benchmark",
    "sequence_names",
    "MANIFEST_NAME",
    "config_from_dict",
]

MANIFEST_NAME = "synth_manifest.json"
#: Bump when the generator's output changes for the same config (invalidates cached splits).
GENERATOR_VERSION = 4

# --------------------------------------------------------------------------------------------------------------
# Splits and the benchmark
# --------------------------------------------------------------------------------------------------------------


#: Fields added after the generator's hash was first shipped, at their default: left out of the hash, so a split made
#: before they existed (and everything it caches) keeps its hash.
_HASH_OPTIONAL_DEFAULTS = {"density_match": False}


def _config_hash(cfg: SynthConfig, seed: int) -> str:
    d = to_dict(cfg)
    for k, default in _HASH_OPTIONAL_DEFAULTS.items():
        if d.get(k) == default:
            d.pop(k)
    payload = json.dumps({"config": d, "seed": int(seed), "version": GENERATOR_VERSION}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def _densities(cfg: SynthConfig, seed: int) -> list[float]:
    """Stratified draw of one density per sequence from ``cfg.densities`` (so even 3 sequences span the range)."""
    rng = _seq_rng(seed, cfg.split_name, 10**6, 3)
    vals = np.sort(np.asarray(cfg.densities, np.float64))
    n = cfg.num_sequences
    q = (np.arange(n) + rng.uniform(0.1, 0.9, n)) / n
    d = np.quantile(vals, q) * rng.uniform(1 - cfg.density_jitter, 1 + cfg.density_jitter, n)
    return [float(x) for x in rng.permutation(d)]


def _read_manifest(out_dir: Path) -> dict | None:
    try:
        return json.loads((out_dir / MANIFEST_NAME).read_text())
    except (OSError, ValueError):
        return None


def _make_sequence(cfg: SynthConfig, seed: int, index: int, density: float, tmp: Path, name: str,
                   bar=None) -> dict[str, Any]:
    """Simulate, render and write one sequence into the split folder ``tmp``; return its manifest entry."""
    from mttjdt.data.visdrone import write_annotations

    seq = _Sequence(cfg, seed, index, density)
    rows, info = seq.run(tmp / "sequences" / name, bar)
    arr = np.asarray(rows, np.float64).reshape(-1, 10)  # (M, 10)
    write_annotations(tmp / "annotations" / f"{name}.txt", arr)
    write_gmc_file(tmp / "camera_motion" / f"GMC-{name}.txt", seq.motion)
    return {"name": name, **info, **_row_stats(arr, cfg.num_frames)}


def split_is_current(out_dir: str | Path, cfg: SynthConfig, seed: int) -> bool:
    """Whether ``out_dir`` holds the split that :func:`generate_split` would make from ``cfg`` and ``seed`` (so it
    would skip the work)."""
    out_dir = Path(out_dir)
    old = _read_manifest(out_dir) if out_dir.is_dir() else None
    return old is not None and old.get("hash") == _config_hash(cfg, seed)


def generate_split(out_dir: str | Path, cfg: SynthConfig = SynthConfig(), seed: int = 0, progress: bool = True,
                   force: bool = False, workers: int = 1) -> dict[str, Any]:
    """Write one synthetic VisDrone-layout split to ``out_dir`` and return its manifest (a dict).

    ``workers`` > 1 renders that many sequences in parallel processes (same files as with one worker).

    Skips the work when ``out_dir`` already holds a split made with the same config and seed (its manifest's hash
    matches) unless ``force``. The split is generated in a temporary folder beside ``out_dir`` and moved into place
    at the end, so an interrupted run never leaves a half split behind. A synthetic split made with other settings is
    replaced; an existing ``out_dir`` that is not a synthetic split (no manifest) and is not empty is an InputError:
    nothing of the user's is overwritten.
    """
    from tqdm import tqdm

    out_dir = Path(out_dir)
    digest = _config_hash(cfg, seed)
    old = _read_manifest(out_dir) if out_dir.is_dir() else None
    if old is not None and old.get("hash") == digest and not force:
        return {**old, "skipped": True}
    if out_dir.exists() and old is None and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise InputError("exists and is not a synthetic split made by 'mttjdt synth' (no synth_manifest.json); "
                         "refusing to overwrite it: choose an empty or new folder", out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".tmp", dir=out_dir.parent))
    start = time.perf_counter()
    try:
        names = sequence_names(cfg, seed)
        dens = _densities(cfg, seed)
        bar = tqdm(total=cfg.num_sequences * cfg.num_frames, desc=f"synth {out_dir.name}", unit="frame",
                   disable=not progress)
        with bar:
            if workers <= 1 or cfg.num_sequences == 1:
                per_seq = [_make_sequence(cfg, seed, i, dens[i], tmp, name, bar) for i, name in enumerate(names)]
            else:  # sequences are independent random streams: the files are the same as with one worker
                import multiprocessing
                from concurrent.futures import ProcessPoolExecutor

                ctx = multiprocessing.get_context("spawn")
                with ProcessPoolExecutor(max_workers=min(workers, cfg.num_sequences), mp_context=ctx) as pool:
                    futures = [pool.submit(_make_sequence, cfg, seed, i, dens[i], tmp, name)
                               for i, name in enumerate(names)]
                    per_seq = []
                    for f in futures:
                        per_seq.append(f.result())
                        bar.update(cfg.num_frames)
        seconds = time.perf_counter() - start
        manifest = {
            "generator": "mttjdt.data.synth", "version": GENERATOR_VERSION, "seed": int(seed), "hash": digest,
            "config": to_dict(cfg), "sequences": per_seq,
            "frames": cfg.num_sequences * cfg.num_frames, "seconds": round(seconds, 2),
            "frames_per_second": round(cfg.num_sequences * cfg.num_frames / max(seconds, 1e-9), 2),
        }
        atomic_write_text(tmp / MANIFEST_NAME, json.dumps(manifest, indent=1) + "\n")
        done = _read_manifest(out_dir) if out_dir.is_dir() else None
        if done is not None and done.get("hash") == digest and not force:
            # another process finished the same split meanwhile: keep theirs
            shutil.rmtree(tmp, ignore_errors=True)
            return {**done, "skipped": True}
        if out_dir.exists():
            trash = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".old", dir=out_dir.parent))
            os.replace(out_dir, trash / "x")
            os.replace(tmp, out_dir)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return {**manifest, "skipped": False}


def _row_stats(rows: np.ndarray, num_frames: int) -> dict[str, float]:
    obj = rows[rows[:, 7] > 0]
    side = np.maximum(obj[:, 4], obj[:, 5]) if len(obj) else np.zeros(0)
    return {
        "objects_per_frame": round(len(obj) / max(num_frames, 1), 2),
        "tracks": int(len(np.unique(obj[:, 1]))) if len(obj) else 0,
        "median_box_side_px": float(np.median(side)) if len(side) else 0.0,
        "share_box_side_8_60": round(float(np.mean((side >= 8) & (side <= 60))), 3) if len(side) else 0.0,
        "occluded_share": round(float(np.mean(obj[:, 9] > 0)), 3) if len(obj) else 0.0,
        "truncated_share": round(float(np.mean(obj[:, 8] > 0)), 3) if len(obj) else 0.0,
    }


def make_benchmark(root: str | Path, preset: str = "demo", seed: int = 0, progress: bool = True,
                   workers: int = 1) -> dict[str, Any]:
    """Write (or reuse) the ``root/train`` and ``root/val`` splits of a preset (``demo``, ``ci``, ``tiny``).

    The two splits have disjoint sequences (different names and random streams). Each split is skipped when it
    already exists with the same config and seed; ``workers`` renders sequences in parallel. Returns ``{"preset", "seed", "root", "train", "val",
    "generated": [...], "skipped": [...], "manifests": {split: manifest}}`` with ``train``/``val`` the split paths.
    """
    train_cfg, val_cfg = preset_configs(preset)
    root = Path(root)
    out: dict[str, Any] = {"preset": preset, "seed": int(seed), "root": str(root), "generated": [], "skipped": [],
                           "manifests": {}}
    for split, cfg in (("train", train_cfg), ("val", val_cfg)):
        m = generate_split(root / split, cfg, seed=seed, progress=progress, workers=workers)
        out[split] = str(root / split)
        out["skipped" if m["skipped"] else "generated"].append(split)
        out["manifests"][split] = m
    return out


def config_from_dict(data: dict[str, Any]) -> SynthConfig:
    """A :class:`SynthConfig` from a (possibly partial) dict, e.g. a manifest's ``config``."""
    return from_dict(SynthConfig, data)

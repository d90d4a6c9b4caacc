"""What each part of ChainingX buys: every part switched off alone, on the same detections, paired run by run.

ChainingX (the ``mttjdt`` tracker preset) is CTracker's node chaining plus ByteTrack's association. Its parts, each
removed alone (:data:`PART_VARIANTS`):

* ``low-score association``: ByteTrack's second association of the detections scored between the low and the
  high threshold, off (``low_score_thresh = high_score_thresh``);
* ``lost-track buffer``: lost tracks kept for re-association, off (``track_buffer = 0``; nothing to re-find);
* ``chain cue``: the paired previous-frame boxes, off (``chain_mode = "none"``: the Kalman prediction alone);

and ``M4 as a whole``: CTracker's chaining-only association (:func:`mttjdt.studies.ablate.plan.chaining_only_tracker`:
chain cue alone, no second association, no buffer) at its own thresholds (the preset's high threshold for both
``high`` and ``low``). Each variant tracks exactly the detections ChainingX tracks, so the per-run difference
``ChainingX - variant`` is what the part buys on that run; its mean, the 95% Student-t interval, the paired t-test
and Holm's correction across the four effects (per metric and benchmark) say whether it is a finding
(``p_holm < 0.05``).

Two benchmarks: ``camera`` -- the 17 real VisDrone camera motions of ``shared/data/visdrone-camera-motion`` with
synthetic paired detections (``mttjdt.bench.camera``), one run per (sequence, scene seed), IDF1 by py-motmetrics and
MOTA / IDSW / HOTA by the MOT protocol; ``detections`` -- a model's cached detections (``<seq>.dets.npz`` of
``mttjdt track``) on its split, one run per sequence, official VisDrone protocol.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd

from mttjdt.errors import InputError

__all__ = ["PART_VARIANTS", "variant_config", "camera_runs", "detection_runs", "part_effects", "EFFECT_METRICS"]

#: name -> what is switched off (TrackerConfig overrides of the ``mttjdt`` preset; "chaining_only" = M4 off).
PART_VARIANTS: dict[str, dict] = {
    "ChainingX": {},
    "no low-score association": {"low_score_thresh": "high"},
    "no lost-track buffer": {"track_buffer": 0},
    "no chain cue": {"chain_mode": "none"},
    "chaining only (M4 off)": {"chaining_only": True},
}
#: The effect each variant measures (ChainingX minus it).
EFFECT_OF = {"no low-score association": "low-score association", "no lost-track buffer": "lost-track buffer",
             "no chain cue": "chain cue", "chaining only (M4 off)": "M4 as a whole"}
EFFECT_METRICS: tuple[str, ...] = ("IDF1", "MOTA", "HOTA", "IDSW")


def variant_config(name: str):
    """The TrackerConfig of a variant of :data:`PART_VARIANTS`."""
    from mttjdt.studies.ablate.plan import chaining_only_tracker
    from mttjdt.tracking.config import preset

    if name not in PART_VARIANTS:
        raise InputError(f"unknown tracker variant {name!r}: expected one of {list(PART_VARIANTS)}")
    base = preset("mttjdt")
    over = dict(PART_VARIANTS[name])
    if over.pop("chaining_only", False):
        return chaining_only_tracker(base)
    if over.get("low_score_thresh") == "high":
        over["low_score_thresh"] = base.high_score_thresh
    return dataclasses.replace(base, **over)


def _camera_job(job):
    name, seed, gmc_dir = job
    from mttjdt.bench.camera import CameraBenchConfig, gt_rows, make_sequence, run_tracker
    from mttjdt.bench.peers import score_rows
    from mttjdt.data.camera_motion import read_gmc_file

    seq = make_sequence(name, read_gmc_file(Path(gmc_dir) / f"GMC-{name}.txt"),
                        dataclasses.replace(CameraBenchConfig(), seed=seed))
    gt = gt_rows(seq)
    rows = []
    for v in PART_VARIANTS:
        s = score_rows(gt, run_tracker(seq, variant_config(v), use_pairs=True))
        rows.append({"benchmark": "camera", "variant": v, "sequence": name, "seed": seed,
                     **{k: float(s[k]) for k in EFFECT_METRICS}})
    return rows


def camera_runs(gmc_dir, seeds: Sequence[int], names: Sequence[str] | None = None, workers: int = 1,
                progress: bool = True) -> pd.DataFrame:
    """Every variant on every (sequence, scene seed) of the camera-motion benchmark: one row per (variant,
    sequence, seed) with IDF1, MOTA, HOTA (fractions) and IDSW."""
    from multiprocessing import Pool

    from tqdm.auto import tqdm

    gmc_dir = Path(gmc_dir)
    all_names = sorted(p.name[4:-4] for p in gmc_dir.glob("GMC-*.txt"))
    if not all_names:
        raise InputError("expected camera-motion files GMC-<sequence>.txt", gmc_dir)
    names = list(names) if names else all_names
    jobs = [(n, int(s), str(gmc_dir)) for s in seeds for n in names]
    out = []
    if workers > 1:
        with Pool(workers) as pool:
            for rows in tqdm(pool.imap(_camera_job, jobs), total=len(jobs), desc="tracker parts: camera",
                             disable=not progress):
                out += rows
    else:
        for j in tqdm(jobs, desc="tracker parts: camera", disable=not progress):
            out += _camera_job(j)
    return pd.DataFrame(out)


def detection_runs(data_dir, results_dir, label: str) -> pd.DataFrame:
    """Every variant over a model's detection caches (``results_dir/<seq>.dets.npz``) on the split ``data_dir``,
    scored per sequence under the VisDrone protocol: one row per (variant, sequence)."""
    import tempfile

    from mttjdt.eval import evaluate
    from mttjdt.studies.ablate.stages import retrack_dir

    out = []
    for v in PART_VARIANTS:
        with tempfile.TemporaryDirectory() as tmp:
            retrack_dir(Path(results_dir), Path(tmp), variant_config(v), use_chain=True)
            per = evaluate(data_dir, tmp, protocol="visdrone").per_sequence
        for seq, m in per.items():
            out.append({"benchmark": label, "variant": v, "sequence": seq, "seed": -1,
                        **{k: float(m[k]) for k in EFFECT_METRICS}})
    return pd.DataFrame(out)


def part_effects(runs: pd.DataFrame) -> pd.DataFrame:
    """Per benchmark, effect and metric: ChainingX minus the variant, paired by (sequence, seed): ``n``, ``effect``
    (rates in percentage points), ``paired_std``, ``ci_low``, ``ci_high``, ``p_value``, ``p_holm`` (Holm across
    the four effects of the metric and benchmark), ``finding`` (p_holm < ALPHA), ``ahead`` / ``behind`` (runs where
    ChainingX is better / worse; for IDSW fewer is better)."""
    from mttjdt.studies.ablate.effects import holm_by, paired_t

    rows = []
    for bench, g in runs.groupby("benchmark", sort=False):
        full = g[g["variant"] == "ChainingX"].set_index(["sequence", "seed"])
        for v, eff in EFFECT_OF.items():
            other = g[g["variant"] == v].set_index(["sequence", "seed"])
            keys = full.index.intersection(other.index)
            for m in EFFECT_METRICS:
                scale = 1.0 if m == "IDSW" else 100.0
                d = (full.loc[keys, m].to_numpy(float) - other.loc[keys, m].to_numpy(float)) * scale
                lo, hi, p = paired_t(d)
                better = d < 0 if m == "IDSW" else d > 0
                worse = d > 0 if m == "IDSW" else d < 0
                rows.append({"benchmark": bench, "effect_of": eff, "variant": v, "metric": m, "n": len(d),
                             "effect": float(np.mean(d)) if len(d) else np.nan,
                             "paired_std": float(np.std(d, ddof=1)) if len(d) > 1 else np.nan,
                             "ci_low": lo, "ci_high": hi, "p_value": p, "ahead": int(better.sum()),
                             "behind": int(worse.sum())})
    out = pd.DataFrame(rows)
    if len(out) == 0:
        return out
    return holm_by(out, ["benchmark", "metric"], "finding")

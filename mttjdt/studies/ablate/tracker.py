"""The tracker-level ablation: many trackers (:class:`TrackerVariant`) on one model's fixed, cached detections."""

from __future__ import annotations

import dataclasses
import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import pandas as pd

from mttjdt.studies.ablate.manifests import fingerprint_of, is_done, read_manifest, slug, write_manifest
from mttjdt.studies.ablate.plan import AblationConfig, chaining_only_tracker
from mttjdt.studies.ablate.stages import AblationStages, track_and_score
from mttjdt.studies.ablate.tables import pick_metrics, summarize_runs
from mttjdt.errors import InputError

__all__ = ["TrackerVariant", "default_tracker_variants", "run_tracker_ablation"]


@dataclass(frozen=True)
class TrackerVariant:
    """One tracker of the tracker-level ablation: a preset plus ``(field, value)`` overrides."""

    #: Row name in the table.
    name: str
    #: What the variant varies ("preset", "chain_mode", "track_buffer", "threshold", ...): groups the table.
    group: str
    #: Tracker preset to start from ("mttjdt", "bytetrack"), or "chaining_only" (M4 off).
    preset: str = "mttjdt"
    #: Field overrides of the preset, as ``(name, value)`` pairs.
    overrides: tuple[tuple[str, Any], ...] = ()
    #: Hand the detections' paired previous-frame boxes to the tracker.
    use_chain: bool = True

    def tracker_config(self):
        from mttjdt.tracking.config import preset

        base = chaining_only_tracker() if self.preset == "chaining_only" else preset(self.preset)
        try:
            return dataclasses.replace(base, **dict(self.overrides))
        except (TypeError, ValueError) as exc:
            raise InputError(f"tracker variant {self.name!r}: {exc}") from None


def default_tracker_variants(buffers: Sequence[int] = (0, 5, 10, 30, 60),
                             thresholds: Sequence[float] = (0.2, 0.3, 0.4, 0.5)) -> tuple[TrackerVariant, ...]:
    """ByteTrack's preset, chaining-only (M4 off), ChainingX (the ``mttjdt`` preset) with every chain mode, with
    several lost-track buffers, and with several detection thresholds (high-score = new-track threshold)."""
    from mttjdt.tracking.config import CHAIN_MODES

    out = [
        TrackerVariant("ByteTrack preset", "preset", "bytetrack", (), use_chain=False),
        TrackerVariant("chaining only (M4 off)", "preset", "chaining_only"),
        TrackerVariant("ChainingX (mttjdt preset)", "preset", "mttjdt"),
    ]
    out += [TrackerVariant(f"ChainingX chain_mode={m}", "chain_mode", "mttjdt", (("chain_mode", m),))
            for m in CHAIN_MODES]
    out += [TrackerVariant(f"ChainingX track_buffer={b}", "track_buffer", "mttjdt", (("track_buffer", int(b)),))
            for b in buffers]
    out += [TrackerVariant(f"ChainingX det. threshold={t:g}", "threshold", "mttjdt",
                           (("high_score_thresh", float(t)), ("new_track_thresh", float(t))))
            for t in thresholds]
    return tuple(out)


def run_tracker_ablation(
    det_dirs: Sequence[str | Path] | str | Path,
    eval_dir: str | Path,
    out_dir: str | Path,
    variants: Sequence[TrackerVariant],
    cfg: AblationConfig,
    stages: AblationStages,
    counts: Counter | None = None,
    progress: bool = True,
) -> pd.DataFrame:
    """Re-track cached detections (``<det_dir>/<seq>.dets.npz``; one folder per seed of one model) with every
    variant and evaluate.

    Results of variant v on the i-th folder live in ``out_dir/<v>/seed<i>/`` with a manifest; finished ones are
    reused. Returns one row per variant (index = name): ``group``, ``repeats``, then each metric's mean and
    ``<metric>_std`` over the folders (rates in percent), as :func:`summarize_runs`.
    """
    from tqdm.auto import tqdm

    if isinstance(det_dirs, (str, Path)):
        det_dirs = [det_dirs]
    det_dirs = [Path(d) for d in det_dirs]
    eval_dir, out_dir = Path(eval_dir), Path(out_dir)
    counts = counts if counts is not None else Counter()
    names = [v.name for v in variants]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"tracker variants with the same name: {dup}")
    rows = []
    jobs = [(v, i, d) for v in variants for i, d in enumerate(det_dirs)]
    for v, i, det_dir in tqdm(jobs, desc="tracker ablation", disable=not progress):
        det_fp = read_manifest(det_dir).get("fingerprint") or fingerprint_of(
            [p.name for p in sorted(det_dir.glob("*.dets.npz"))])
        tcfg = v.tracker_config()
        fp = fingerprint_of("variant", det_fp, tcfg, v.use_chain, cfg.protocol, cfg.classes, cfg.frame_rate)
        vdir = out_dir / slug(v.name) / f"seed{i}"
        if is_done(vdir, fp) and (vdir / "metrics.json").is_file():
            metrics = json.loads((vdir / "metrics.json").read_text())
            counts["reused_variant"] += 1
        else:
            metrics = track_and_score(stages, det_dir, vdir, eval_dir, tcfg, v.use_chain, cfg)
            write_manifest(vdir, {"fingerprint": fp, "status": "done", "variant": v.name, "tracker_cfg": tcfg,
                                   "use_chain": v.use_chain, "detections": str(det_dir)})
            counts["retracked"] += 1
        row = {"variant": v.name, "repeat": i}
        row.update(pick_metrics(metrics))
        rows.append(row)
    table = summarize_runs(pd.DataFrame(rows), names, key="variant")
    table.insert(0, "group", [v.group for v in variants])
    return table

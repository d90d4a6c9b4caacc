"""What each part of ChainingX buys, each switched off alone on the same detections (issue 32; docs/ablation/README.md):

    python scripts/chainingx_parts.py --out docs/ablation/chainingx_parts --seeds 0,1,4,5,6 \
        --dets demo_val=runs/data/demo_val:runs/errors/track_demo_val \
        --dets eval3000=runs/data/eval3000:runs/errors/track_eval3000

``--seeds``: scene seeds of the camera-motion benchmark (2 and 3 are left out: the preset's last two fields were
chosen on them). ``--dets LABEL=SPLIT:RESULTS``: a model's detection caches (``mttjdt track --data SPLIT --out
RESULTS``, as scripts/errors_packaged.sh makes them). Writes OUT/runs.csv (one row per benchmark, variant, sequence
and seed) and OUT/effects.csv (mttjdt.studies.tracker_parts.part_effects); camera runs already in runs.csv are kept
(a rerun resumes). Then ``mttjdt report docs/ablation/README.md`` writes the page's numbers.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
GMC = ROOT / ".." / "shared" / "data" / "visdrone-camera-motion"


def _camera_task(out_dirs, gmc: Path, seed: int, workers: int):
    from mttjdt.studies.tracker_parts import camera_runs

    return camera_runs(gmc, [seed], workers=workers)


def main() -> int:
    from mttjdt.fileio import atomic_write
    from mttjdt.studies.executor import Task, make_executor
    from mttjdt.studies.tracker_parts import detection_runs, part_effects

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seeds", default="0,1,4,5,6")
    ap.add_argument("--gmc", type=Path, default=GMC)
    ap.add_argument("--dets", action="append", default=[], metavar="LABEL=SPLIT:RESULTS")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--executor", choices=("local", "ray"), default="local",
                    help="local (default) or ray: each seed one Ray task (mttjdt.studies.executor)")
    ap.add_argument("--ray-address", default=None, help="with --executor ray: the cluster to join (ray.init's)")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    runs_path = a.out / "runs.csv"
    old = pd.read_csv(runs_path) if runs_path.is_file() else pd.DataFrame()
    seeds = [int(s) for s in a.seeds.split(",")]
    have = set(old[old["benchmark"] == "camera"]["seed"]) if len(old) else set()
    parts = [old[old["benchmark"] == "camera"]] if len(old) else []
    todo = [Task(f"camera-seed{s}", _camera_task, (), (a.gmc.resolve(), s, a.workers), num_cpus=float(a.workers))
            for s in seeds if s not in have]
    with make_executor(a.executor, a.ray_address) as ex:
        for _, rows in ex.run(todo, desc="camera seeds"):  # each seed written at once: a rerun resumes
            parts.append(rows)
            with atomic_write(runs_path) as fh:
                pd.concat(parts, ignore_index=True).sort_values(["seed"], kind="stable").to_csv(
                    fh, index=False, float_format="%.6g")
    for spec in a.dets:
        label, _, paths = spec.partition("=")
        split, _, results = paths.partition(":")
        parts.append(detection_runs(split, results, label))
    if not a.dets and len(old):
        parts += [old[old["benchmark"] != "camera"]]
    runs = pd.concat(parts, ignore_index=True)
    with atomic_write(runs_path) as fh:
        runs.to_csv(fh, index=False, float_format="%.6g")
    eff = part_effects(runs)
    with atomic_write(a.out / "effects.csv") as fh:
        eff.to_csv(fh, index=False, float_format="%.6g")
    show = eff[eff["metric"].isin(["IDF1", "MOTA", "IDSW"])]
    print(show[["benchmark", "effect_of", "metric", "n", "effect", "ci_low", "ci_high", "p_holm", "finding"]]
          .to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())

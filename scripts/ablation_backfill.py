#!/usr/bin/env python
"""``runs_by_sequence.csv`` and ``costs.csv`` for an ablation made by an mttjdt older than those files (Table 2's
seeds 3 and 4 were made with the code of seeds 0-2, commit 43c1bd8, so that only the machine differs):

    python scripts/ablation_backfill.py runs/t2/old runs/t2/old/visdrone docs/ablation/seeds3_4/visdrone

ABLATION: the ``mttjdt ablate`` folder (its stage manifests). PROTOCOL_COPY: the copy of one protocol's tables
(its ``runs.csv``) with a ``metrics/`` folder: the ``runs/`` tree's ``metrics.json`` files taken before another
protocol's re-scoring replaced them. DEST: where the two CSVs go, with ``runs.csv`` (its folders made relative to
ABLATION). The CPU columns of ``costs.csv`` are this machine's: run it on the machine that trained (the script says
so in its output). That code timed its trainings only, so ``costs.csv`` has no network-pass rows.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd


def main() -> int:
    from mttjdt.fileio import atomic_write
    from mttjdt.precision import detect_capabilities
    from mttjdt.studies.ablate.tables import METRICS, pick_metrics
    from mttjdt.studies.report_io import read_csv

    if len(sys.argv) != 4:
        print(__doc__, file=sys.stderr)
        return 2
    ablation, copy, dest = (Path(a) for a in sys.argv[1:])
    runs = read_csv(copy / "runs.csv")
    # the old code wrote the folders as the command line named them (e.g. runs/t2/old/models/...): make them
    # relative to the ablation folder, as the shipped tables hold them
    prefix = f"{ablation.as_posix().rstrip('/')}/"
    for col in ("model_dir", "detections_dir", "run_dir"):
        runs[col] = [v[len(prefix):] if v.startswith(prefix) else v for v in runs[col].astype(str)]
    metrics_root = copy / "metrics"
    rows = []
    for _, r in runs.iterrows():
        m = json.loads((metrics_root / r["run_dir"] / "metrics.json").read_text())
        for name, per in sorted(m["per_sequence"].items()):
            rows.append({"config": r["config"], "repeat": r["repeat"], "seed": r["seed"], "sequence": name,
                         **pick_metrics(per)})
    dest.mkdir(parents=True, exist_ok=True)
    with atomic_write(dest / "runs.csv") as fh:
        runs.to_csv(fh, index=False)
    with atomic_write(dest / "runs_by_sequence.csv") as fh:
        pd.DataFrame(rows, columns=["config", "repeat", "seed", "sequence", *METRICS]).to_csv(fh, index=False)

    caps = detect_capabilities()
    run_cfg = json.loads((ablation / "ablation.json").read_text())["config"]
    threads = int(run_cfg["threads"])
    costs = []
    for folder, g in runs.groupby("model_dir", sort=False):  # one row per training (that code timed only those)
        man = json.loads((ablation / folder / "stage.json").read_text())
        facts = man.get("facts") or {}
        costs.append({"stage": "train", "label": man.get("config"), "seed": int(g["seed"].iloc[0]),
                      "steps": facts.get("step"), "wall_s": facts.get("wall_s"), "threads": threads,
                      "cpu_kind": caps.kind, "cpu_name": caps.cpu_name,
                      "precision": run_cfg.get("inference_precision", "auto"), "folder": folder})
    cost = pd.DataFrame(costs)
    with atomic_write(dest / "costs.csv") as fh:
        cost.to_csv(fh, index=False)
    print(f"{len(rows)} per-sequence rows, {len(cost)} cost rows; CPU columns from this machine: {caps.cpu_name} "
          f"({caps.kind})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

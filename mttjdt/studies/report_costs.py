"""The ``study_costs`` report block: what a study's stages cost, from the ``costs.csv`` that ``mttjdt ablate``
writes (one row per training and per network pass), and what a Table 2 with more seeds costs on one machine and on
a cluster (docs/studies.md)."""

from __future__ import annotations

import math
from pathlib import Path

from mttjdt.errors import InputError
from mttjdt.studies.report_io import read_csv

__all__ = ["study_costs_block", "TABLE2_MODELS_PER_SEED", "PLANNED_SEEDS", "CLUSTER_SIZES"]

#: Trainings per seed of the paper's Table 2: BM, BM+M1, BM+M1+M2 (M3 and M4 reuse their row's model).
TABLE2_MODELS_PER_SEED = 3
#: The seed count the costs are projected to: the bar for a shipped answer.
PLANNED_SEEDS = 5
#: Cluster sizes (machines like the measured one, each running one training at a time) the wall time is given for.
CLUSTER_SIZES = (1, 3, 15)


def study_costs_block(sources: dict[str, Path]) -> str:
    """``sources``: ``label -> folder`` with a ``costs.csv``. Per label and CPU: the trainings and network passes
    measured, their median wall time, seconds per step and CPU-hours (wall x threads); then a 5-seed Table 2 at that
    budget: CPU-hours, and wall time on 1, 3 and 15 such machines (a training and its pass per machine at a time)."""
    if not sources:
        raise InputError("study_costs: give at least one label=FOLDER with a costs.csv")
    out = ["| study | CPU (kind, threads) | trainings | steps | median wall per training | s / step | CPU-h per "
           "training | median network pass | CPU-h, 5-seed Table 2 | wall on " +
           " / ".join(str(k) for k in CLUSTER_SIZES) + " machines |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for label, folder in sources.items():
        costs = read_csv(folder / "costs.csv")
        train = costs[(costs["stage"] == "train") & costs["wall_s"].notna()]
        detect = costs[(costs["stage"] == "detect") & costs["wall_s"].notna()]
        if train.empty:
            raise InputError("costs.csv has no timed training (stages finished before their time was recorded?)",
                             folder / "costs.csv")
        for (kind, name, threads), g in train.groupby(["cpu_kind", "cpu_name", "threads"], sort=True):
            d = detect[(detect["cpu_kind"] == kind) & (detect["threads"] == threads)]
            wall = float(g["wall_s"].median())
            steps = int(g["steps"].median())
            det = float(d["wall_s"].median()) if len(d) else 0.0  # untimed passes: the projection omits them
            cpu_h = wall * threads / 3600
            n_models = PLANNED_SEEDS * TABLE2_MODELS_PER_SEED
            total = n_models * (wall + det) * threads / 3600
            walls = [math.ceil(n_models / k) * (wall + det) / 3600 for k in CLUSTER_SIZES]
            out.append(f"| {label} | {name} ({kind}, {int(threads)}) | {len(g)} | {steps:,} | {wall / 60:.1f} min | "
                       f"{wall / steps:.2f} | {cpu_h:.2f} | {f'{det / 60:.1f} min' if len(d) else 'not timed'} | {total:.1f} | "
                       + " / ".join(f"{w:.1f} h" for w in walls) + " |")
    out += ["", f"A {PLANNED_SEEDS}-seed Table 2 is {PLANNED_SEEDS} x {TABLE2_MODELS_PER_SEED} trainings, each followed "
            "by one network pass over the evaluation split (tracking and scoring take seconds; a pass marked *not "
            "timed* was not recorded and is left out of the projection). CPU-hours = wall "
            "time x threads. Wall on k machines: the trainings split evenly, one at a time per machine, as "
            "`--executor ray` runs them when each task asks for all of a machine's cores (`--threads`)."]
    return "\n".join(out) + "\n"

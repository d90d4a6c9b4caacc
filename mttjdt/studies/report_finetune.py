"""The ``finetune`` report block: the demo's fine-tune recipe against the packaged model it starts from
(``scripts/finetune_recipe.py``'s ``runs.csv``: one row per learning rate and training seed, the fine-tuned and the
packaged model's MOTA / IDF1 / HOTA on the demo's held-out split).

Per source of the fine-tuned model's per-class thresholds and learning rate: each seed's change (fine-tuned minus
packaged, points), their mean, the 95% Student-t interval over seeds and the two-sided p of a zero mean,
Holm-corrected across every row and metric of the block; a change is a finding only at p_holm < 0.05. Learning
rate 0 is the control without fine-tuning (the packaged weights, with the thresholds of its row)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mttjdt.errors import InputError
from mttjdt.studies.ablate.effects import ALPHA, holm, paired_t
from mttjdt.studies.report_io import read_csv

__all__ = ["finetune_block", "FINETUNE_METRICS"]

_THRESHOLDS = {"packaged": "the packaged model's", "tune": "chosen again on the tune split"}

#: The held-out metrics tested, one Holm family over every learning rate.
FINETUNE_METRICS = ("MOTA", "IDF1")


def finetune_block(sources: dict[str, Path]) -> str:
    """``sources``: one folder holding ``runs.csv``. A table per learning rate (see the module's docstring)."""
    d = Path(next(iter(sources.values()))) if sources else None
    if d is None:
        raise InputError("finetune: give the folder of runs.csv (runs=FOLDER)")
    runs = read_csv(d / "runs.csv")
    if runs.empty:
        raise InputError("finetune: runs.csv has no runs", d / "runs.csv")
    if "thresholds" not in runs:  # a table from before the choice of thresholds: they were chosen on the tune split
        runs["thresholds"] = "tune"
    rows, tests = [], []
    for (thresholds, lr), g in runs.groupby(["thresholds", "lr"], sort=True):
        g = g.sort_values("train_seed")
        cells = []
        for m in FINETUNE_METRICS:
            k = m.lower()
            change = 100 * (g[f"{k}_ft"].to_numpy(float) - g[f"{k}_packaged"].to_numpy(float))  # (seeds,)
            lo, hi, p = paired_t(change)
            tests.append(p)
            cells.append((m, change, lo, hi, p))
        rows.append((thresholds, lr, g, cells))
    p_holm = iter(holm(tests))
    out = ["| per-class thresholds | peak learning rate | training seeds | steps (s) | change per seed, MOTA / IDF1 | "
           "mean MOTA change [95%], p_holm | mean IDF1 change [95%], p_holm |", "|---|---|---|---|---|---|---|"]
    verdicts = []
    for thresholds, lr, g, cells in rows:
        seeds = ", ".join(str(int(s)) for s in g["train_seed"])
        steps = ", ".join(f"{int(n)} ({t:.0f})" for n, t in zip(g["steps"], g["train_s"]))
        per_seed = ", ".join(f"{a:+.1f} / {b:+.1f}" for a, b in zip(cells[0][1], cells[1][1]))
        means = []
        for m, change, lo, hi, _ in cells:
            ph = next(p_holm)
            interval = "" if np.isnan(lo) else f" [{lo:+.1f}, {hi:+.1f}], {ph:.2g}"
            means.append(f"{change.mean():+.1f}{interval}")
            if ph < ALPHA:
                verdicts.append(f"thresholds {thresholds}, lr {lr:g}: {m} {change.mean():+.1f} is a finding "
                                f"(p_holm {ph:.2g})")
        out.append(f"| {_THRESHOLDS.get(thresholds, thresholds)} | {lr:g} | {seeds} | {steps} | {per_seed} | "
                   f"{means[0]} | {means[1]} |")
    packaged = runs.iloc[0]
    out += ["", f"The packaged model scores MOTA {100 * packaged['mota_packaged']:.1f} / IDF1 "
            f"{100 * packaged['idf1_packaged']:.1f} on the same split (the same in every run). "
            + ("; ".join(verdicts) + "." if verdicts else
               f"No change is resolved (p_holm >= {ALPHA:g} for every learning rate and metric).")]
    return "\n".join(out) + "\n"

"""The ``finetune`` report block: the demo's fine-tune recipe against the packaged model it starts from
(``scripts/finetune_recipe.py``'s ``runs.csv``: one row per learning rate and training seed, the fine-tuned and the
packaged model's MOTA / IDF1 / HOTA on the demo's held-out split).

Per source of the fine-tuned model's per-class thresholds, what the fine-tune left fixed (``freeze``), share of
the fine-tuned weights in the model tracked (``mix``, the rest the packaged model's) and learning rate: each seed's
change (fine-tuned minus packaged, points), their mean, the 95% Student-t interval over seeds and the two-sided p of
a zero mean, Holm-corrected across every row and metric of the block; a change is a finding only at p_holm < 0.05.
Learning rate 0 is the control without fine-tuning (the packaged weights, with the thresholds of its row).

Then each change of one setting, paired by training seed: a row that fixes part of the model against the row that
trains everything with its other settings, and a row that interpolates (``mix`` below 1) against the same weights
at ``mix`` 1 (the same checkpoints, so the pairing is exact), over the seeds both hold; the difference of the two
rows' scores per seed, its mean, 95% interval and p, Holm-corrected over every effect and metric of this table."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mttjdt.errors import InputError
from mttjdt.studies.ablate.effects import ALPHA, holm, paired_t
from mttjdt.studies.report_io import read_csv

__all__ = ["finetune_block", "FINETUNE_METRICS"]

_THRESHOLDS = {"packaged": "the packaged model's", "tune": "chosen again on the tune split"}
_FROZEN = {"none": "nothing", "batchnorm": "backbone BatchNorms", "backbone": "whole backbone"}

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
    if "freeze" not in runs:  # a table from before TrainConfig.freeze: everything was trained
        runs["freeze"] = "none"
    runs["freeze"] = runs["freeze"].fillna("none")
    if "mix" not in runs:  # nor interpolated with the packaged weights
        runs["mix"] = 1.0
    runs["mix"] = runs["mix"].fillna(1.0)
    rows, tests = [], []
    for (thresholds, freeze, mix, lr), g in runs.groupby(["thresholds", "freeze", "mix", "lr"], sort=True):
        g = g.sort_values("train_seed")
        cells = []
        for m in FINETUNE_METRICS:
            k = m.lower()
            change = 100 * (g[f"{k}_ft"].to_numpy(float) - g[f"{k}_packaged"].to_numpy(float))  # (seeds,)
            lo, hi, p = paired_t(change)
            tests.append(p)
            cells.append((m, change, lo, hi, p))
        rows.append((f"{_THRESHOLDS.get(thresholds, thresholds)} | {_FROZEN.get(freeze, freeze)} | {mix:g} | {lr:g}",
                     f"thresholds {thresholds}, fixed {_FROZEN.get(freeze, freeze)}, mix {mix:g}, lr {lr:g}", g, cells))
    p_holm = iter(holm(tests))
    out = ["| per-class thresholds | fixed in the fine-tune | fine-tuned share of the weights | peak learning rate | "
           "training seeds | steps (s) | change per seed, MOTA / IDF1 | mean MOTA change [95%], p_holm | "
           "mean IDF1 change [95%], p_holm |", "|---|---|---|---|---|---|---|---|---|"]
    verdicts = []
    for cells_md, name, g, cells in rows:
        seeds = ", ".join(str(int(s)) for s in g["train_seed"])
        steps = ", ".join(f"{int(n)} ({t:.0f})" for n, t in zip(g["steps"], g["train_s"]))
        per_seed = ", ".join(f"{a:+.1f} / {b:+.1f}" for a, b in zip(cells[0][1], cells[1][1]))
        means = []
        for m, change, lo, hi, _ in cells:
            ph = next(p_holm)
            interval = "" if np.isnan(lo) else f" [{lo:+.1f}, {hi:+.1f}], {ph:.2g}"
            means.append(f"{change.mean():+.1f}{interval}")
            if ph < ALPHA:
                verdicts.append(f"{name}: {m} {change.mean():+.1f} is a finding (p_holm {ph:.2g})")
        out.append(f"| {cells_md} | {seeds} | {steps} | {per_seed} | {means[0]} | {means[1]} |")
    packaged = runs.iloc[0]
    out += ["", f"The packaged model scores MOTA {100 * packaged['mota_packaged']:.1f} / IDF1 "
            f"{100 * packaged['idf1_packaged']:.1f} on the same split (the same in every run). "
            + ("Findings after Holm's correction: " + "; ".join(verdicts) + "." if verdicts else
               f"No change is resolved (p_holm >= {ALPHA:g} for every learning rate and metric).")]
    return "\n".join(out + _one_change_effects(runs)) + "\n"


def _one_change_effects(runs) -> list[str]:
    """The table of paired one-setting effects (the module's docstring); empty when no two rows pair."""
    index = {key: g.set_index("train_seed") for key, g in runs.groupby(["thresholds", "freeze", "mix", "lr"])}
    pairs = []
    for (thresholds, freeze, mix, lr), g in index.items():
        if freeze != "none" and (thresholds, "none", mix, lr) in index:
            pairs.append((f"fix the {_FROZEN.get(freeze, freeze)} (share {mix:g}, lr {lr:g}) vs fix nothing", g,
                          index[(thresholds, "none", mix, lr)]))
        if mix < 1 and (thresholds, freeze, 1.0, lr) in index:
            pairs.append((f"share {mix:g} of the fine-tuned weights vs all (fixed: {_FROZEN.get(freeze, freeze)}, "
                          f"lr {lr:g})", g, index[(thresholds, freeze, 1.0, lr)]))
    cells, tests = [], []
    for name, a, b in pairs:
        seeds = sorted(set(a.index) & set(b.index))
        if not seeds:  # no seed in common: nothing pairs
            continue
        row = []
        for m in FINETUNE_METRICS:
            k = f"{m.lower()}_ft"
            diff = 100 * (a.loc[seeds, k].to_numpy(float) - b.loc[seeds, k].to_numpy(float))  # (seeds,)
            lo, hi, p = paired_t(diff)
            tests.append(p)
            row.append((diff, lo, hi))
        cells.append((name, seeds, row))
    if not cells:
        return []
    p_holm = iter(holm(tests))
    out = ["", "| one change, paired by seed | seeds | MOTA difference per seed | mean MOTA difference [95%], p_holm | "
           "mean IDF1 difference [95%], p_holm |", "|---|---|---|---|---|"]
    found = []
    for name, seeds, row in cells:
        means = []
        for m, (diff, lo, hi) in zip(FINETUNE_METRICS, row):
            ph = next(p_holm)
            means.append(f"{diff.mean():+.1f}" + ("" if np.isnan(lo) else f" [{lo:+.1f}, {hi:+.1f}], {ph:.2g}"))
            if ph < ALPHA:
                found.append(f"{name}: {m} {diff.mean():+.1f} (p_holm {ph:.2g})")
        per_seed = ", ".join(f"{d:+.1f}" for d in row[0][0])
        out.append(f"| {name} | {', '.join(str(int(x)) for x in seeds)} | {per_seed} | {means[0]} | {means[1]} |")
    out += ["", "Findings after Holm's correction: " + "; ".join(found) + "." if found else
            f"No one-setting effect is resolved (p_holm >= {ALPHA:g} for every effect and metric)."]
    return out

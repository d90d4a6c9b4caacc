"""The ``learning_curve`` report block: where each packaged model's line stands against its targets, and what more
training would take to reach them if the last stage's gain per doubling of steps held.

One source (label ``curve``): a folder with
- ``points.csv`` (``scripts/curve_points.py``): per model of a line (``default``, ``fast``) and held-out split, its
  stage (0, 1, ...: the runs of one stage with different seeds share it), the steps of the line's stages (from
  scratch for ``default``; from the pruning for ``fast``), the seed of its last stage, ``parent_seed`` (the seed of
  the previous stage's run it continued; empty for a line's first stage), MOTA / IDF1 / mAP50 (the same evaluation
  for every row);
- ``targets.csv``: ``line, split, metric, target`` (fractions, as the points);
- ``steps.csv`` (``scripts/curve_points.py steps``): ``line, threads, step_s, machine, source``, the measured
  seconds a training step of that line takes.

Per line, split and metric: the last stage (the mean over its seeds, steps included; the spread is max - min over
them), the gain per doubling of steps from its parent (the previous stage's run that the last stage continued: the
previous stage's rows whose seed is a ``parent_seed`` of the last stage; all of them without that column), and, where the target is not met and that gain is positive, the
doublings, the further steps and the hours at the measured step time it would take. A log-linear extrapolation
from one stage is a rough reading (held-out gains usually shrink on a fixed data set, and a stage's gain carries
its seeds' noise); it says how far off a target is, not that the steps would reach it.

Where a line has three stages or more, the reading one stage earlier is checked against what the last stage then
measured (the backtest: the value predicted at the last stage's steps beside the measured one).

Where a line's last stage has two seeds or more, its change against its parent (a single model) is tested per
split and metric: the mean difference over the seeds, its 95% Student-t interval, the t-test's p-value and the same
Holm-corrected over every row of that table (:func:`mttjdt.studies.ablate.effects.paired_t` and ``holm``); a
finding is a corrected p-value below ``ALPHA``.
"""

from __future__ import annotations

import math
from pathlib import Path

from mttjdt.errors import InputError
from mttjdt.studies.ablate.effects import ALPHA, holm, paired_t
from mttjdt.studies.report_io import read_csv

__all__ = ["learning_curve_block", "extrapolate"]

_METRICS = ("MOTA", "IDF1")


def extrapolate(steps_prev: float, value_prev: float, steps_last: float, value_last: float,
                target: float) -> dict:
    """The log-linear reading of one stage: ``gain`` per doubling of steps from (steps_prev, value_prev) to
    (steps_last, value_last); to reach ``target`` from the last point, ``doublings`` and ``more_steps``
    (``steps_last * (2**doublings - 1)``). ``more_steps`` is 0 when the target is met and None when the stage gained
    nothing (no doubling reaches it on this reading)."""
    if not (0 < steps_prev < steps_last):
        raise ValueError(f"expected 0 < steps_prev < steps_last, got {steps_prev} and {steps_last}")
    gain = (value_last - value_prev) / math.log2(steps_last / steps_prev)
    short = target - value_last
    if short <= 0:
        return {"gain": gain, "doublings": 0.0, "more_steps": 0.0}
    if gain <= 0:
        return {"gain": gain, "doublings": None, "more_steps": None}
    d = short / gain
    return {"gain": gain, "doublings": d, "more_steps": steps_last * (2.0 ** d - 1.0)}


def _fmt_steps(n: float) -> str:
    return f"{n:,.0f}" if n < 1e7 else f"{n:.1e}"


def _parent_and_last(p):
    """The rows of one line's last stage and of the run(s) it continued (the previous stage's rows whose seed is a
    ``parent_seed`` of the last stage; the whole previous stage where the column is absent)."""
    stages = sorted(set(p["stage"]))
    prev, last = (p[p["stage"] == s] for s in stages[-2:])
    if "parent_seed" in p.columns:
        parents = set(last["parent_seed"].dropna().astype(int))
        parent = prev[prev["train_seed"].isin(parents)]
        if parent.empty:
            raise InputError(f"learning_curve: line {p['line'].iloc[0]!r}: stage {stages[-1]} continues seed(s) "
                             f"{sorted(parents)}, but stage {stages[-2]} has seeds {sorted(set(prev['train_seed']))}")
        prev = parent
    return prev, last


def _backtest(points, targets) -> list[str]:
    """How the reading one stage earlier fared, per line with three stages or more and per target's split and
    metric: the stage before the last, read against its own parent, predicts the value at the last stage's (mean)
    steps; beside it, what the last stage reached (the mean over its seeds)."""
    rows = []
    for t in targets.itertuples():
        p = points[(points["line"] == t.line) & (points["split"] == t.split)]
        stages = sorted(set(p["stage"]))
        if len(stages) < 3:
            continue
        before, mid = _parent_and_last(p[p["stage"].isin(stages[:-1])])
        _, last = _parent_and_last(p)
        steps_mid, value_mid = float(mid["total_steps"].mean()), float(mid[t.metric].mean())
        gain = extrapolate(float(before["total_steps"].mean()), float(before[t.metric].mean()), steps_mid,
                           value_mid, float(t.target))["gain"]
        steps_last = float(last["total_steps"].mean())
        predicted = value_mid + gain * math.log2(steps_last / steps_mid)
        observed = float(last[t.metric].mean())
        rows.append(f"| {t.line} | {t.split} | {t.metric} | {stages[-2]} | {100 * gain:+.1f} | {steps_last:,.0f} | "
                    f"{100 * predicted:.1f}% | {100 * observed:.1f}% | {100 * (observed - predicted):+.1f} |")
    if not rows:
        return []
    return ["", "How the reading one stage earlier fared (it predicted the value at the last stage's steps from the "
            "stage before's gain per doubling; the last stage then measured it):", "",
            "| line | split | metric | stage read | its gain per doubling | last stage's steps | predicted | "
            "measured | measured - predicted |", "|---|---|---|---:|---:|---:|---:|---:|---:|", *rows]


def _stage_effects(points) -> list[str]:
    """The last stage against its parent, per line with >= 2 seeds in its last stage (the lines above)."""
    rows = []
    for line in sorted(set(points["line"])):
        p = points[points["line"] == line]
        if len(set(p["stage"])) < 2:
            continue
        prev, last = _parent_and_last(p)
        for split in sorted(set(last["split"])):
            before, after = prev[prev["split"] == split], last[last["split"] == split]
            if len(after) < 2 or len(before) != 1:
                continue
            for metric in _METRICS:
                d = 100 * (after[metric].to_numpy() - float(before[metric].iloc[0]))  # (seeds,) points
                lo, hi, pv = paired_t(d)
                rows.append((line, split, metric, len(d), float(d.mean()), lo, hi, pv))
    if not rows:
        return []
    adjusted = holm([r[-1] for r in rows])
    out = ["", "The last stage against its parent, where it has two seeds or more (points; Holm over the rows "
           "of this table):", "", "| line | split | metric | seeds | change | 95% interval | p | p (Holm) | "
           "finding |", "|---|---|---|---:|---:|---|---:|---:|---|"]
    for (line, split, metric, n, mean, lo, hi, pv), pa in zip(rows, adjusted):
        out.append(f"| {line} | {split} | {metric} | {n} | {mean:+.1f} | [{lo:+.1f}, {hi:+.1f}] | {pv:.3g} | "
                   f"{pa:.3g} | {'yes' if pa < ALPHA else 'no'} |")
    return out


def learning_curve_block(sources: dict[str, Path]) -> str:
    if set(sources) != {"curve"}:
        raise InputError("learning_curve: give one source, curve=FOLDER (points.csv, targets.csv, steps.csv)")
    folder = Path(sources["curve"])
    points = read_csv(folder / "points.csv")
    targets = read_csv(folder / "targets.csv")
    steps = read_csv(folder / "steps.csv")
    out = ["| line | model | steps (the line's stages) | seed of the last stage | split | MOTA | IDF1 | mAP50 |",
           "|---|---|---:|---:|---|---:|---:|---:|"]
    for r in points.sort_values(["line", "stage", "train_seed", "split"]).itertuples():
        out.append(f"| {r.line} | {r.model} | {r.total_steps:,} | {r.train_seed} | {r.split} | "
                   f"{100 * r.MOTA:.1f}% | {100 * r.IDF1:.1f}% | {r.mAP50:.3f} |")
    machines = sorted(set(points["machine"]))
    out += ["", f"Every row scored the same way ({'; '.join(machines)}): tracked frame by frame at the model's input "
            "scale with the current `mttjdt` tracker preset, per-class thresholds chosen on `tune16` (F1), official "
            "VisDrone protocol, all 10 classes (`scripts/study_eval.py`).", ""]
    out += ["| line | split | metric | last stage (mean over its seeds) | seed spread | gain per doubling of steps (last stage) | target | "
            "doublings to it | more steps | hours of training |", "|---|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for t in targets.itertuples():
        p = points[(points["line"] == t.line) & (points["split"] == t.split)]
        stages = sorted(set(p["stage"]))
        if len(stages) < 2:
            raise InputError(f"learning_curve: line {t.line!r} on {t.split} needs points of two stages, has "
                             f"{stages}", folder / "points.csv")
        prev, last = _parent_and_last(p)
        e = extrapolate(float(prev["total_steps"].mean()), float(prev[t.metric].mean()),
                        float(last["total_steps"].mean()), float(last[t.metric].mean()), float(t.target))
        last = last[t.metric]
        cost = steps[steps["line"] == t.line]
        if cost.empty:
            raise InputError(f"learning_curve: no step time for line {t.line!r}", folder / "steps.csv")
        c = cost.iloc[0]
        spread = f"{100 * (last.max() - last.min()):.1f} ({len(last)} seeds)" if len(last) > 1 else "one run"
        if e["more_steps"] is None:
            doubl, more, hours = "—", "not on this reading (the stage gained nothing)", "—"
        elif e["more_steps"] == 0:
            doubl, more, hours = "met", "0", "0"
        else:
            doubl, more = f"{e['doublings']:.1f}", _fmt_steps(e["more_steps"])
            hours = f"{e['more_steps'] * float(c.step_s) / 3600:,.0f} h at {int(c.threads)} thread(s)"
        out.append(f"| {t.line} | {t.split} | {t.metric} | {100 * last.mean():.1f}% | {spread} | "
                   f"{100 * e['gain']:+.1f} | {100 * t.target:.0f}% | {doubl} | {more} | {hours} |")
    out += _backtest(points, targets)
    out += _stage_effects(points)
    out += ["", "Step times (the hours column): " + "; ".join(
        f"{r.line} {r.step_s:.2f} s a step at {int(r.threads)} thread(s) on {r.machine} ({r.source})"
        for r in steps.itertuples()) + ".",
        "The gain per doubling is the last stage's: from the model it continued to its runs (the mean over their "
        "seeds), per doubling of the line's steps. Extrapolated log-linearly from one stage it is a rough "
        "reading, not a forecast: held-out gains usually shrink on a fixed set of training sequences, and one "
        "stage's gain carries its seeds' noise, so the reading can miss either way (where a line has three stages, "
        "the backtest table above says by how much its reading one stage earlier missed)."]
    return "\n".join(out) + "\n"

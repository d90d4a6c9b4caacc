"""The ``tracker_tuning`` report block: the tracker's thresholds chosen by MOTA on a tune split per packaged model
(``scripts/tune_tracker.py``: ``chosen.json`` and ``heldout.csv``), and whether the choice holds on held-out splits,
paired by sequence, with Holm's correction across every model and metric of the block."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from mttjdt.errors import InputError
from mttjdt.studies.ablate.effects import ALPHA, holm, paired_t
from mttjdt.studies.report_io import read_csv

__all__ = ["tracker_tuning_block", "TUNING_METRICS"]

#: The held-out metrics tested (points), each model's two effects in one Holm family with the other models'.
TUNING_METRICS = ("MOTA", "IDF1")


def tracker_tuning_block(sources: dict[str, Path]) -> str:
    """``sources``: model name -> folder of ``chosen.json`` and ``heldout.csv``. A table per model: the settings
    chosen on the tune split (preset value -> chosen), tune MOTA / IDF1, each held-out split's MOTA / IDF1 with the
    preset and with the choice; then the per-sequence paired change over every held-out sequence, its 95% interval
    and Holm-corrected p, and what that says (a finding only at p_holm < 0.05)."""
    if not sources:
        raise InputError("tracker_tuning: give at least one MODEL=FOLDER")
    out = ["| model | chosen on the tune split (preset -> chosen) | tune MOTA / IDF1, preset -> chosen | "
           "held-out MOTA / IDF1, preset -> chosen |", "|---|---|---|---|"]
    tests, gains = [], []
    for model, folder in sources.items():
        path = Path(folder) / "chosen.json"
        if not path.is_file():
            raise InputError("tracker_tuning: no chosen.json (run scripts/tune_tracker.py)", path)
        rec = json.loads(path.read_text())
        held = read_csv(Path(folder) / "heldout.csv")
        ch = rec["chosen"]
        change = ", ".join(f"`{k}` {rec['preset_values'][k]:g} -> {v:g}" for k, v in ch.items()) or \
            "none (the preset wins)"
        tp, tc = rec["tune_preset"], rec["tune_chosen"]
        gains.append(f"{model} {100 * (tc['MOTA'] - tp['MOTA']):+.1f}")
        tune = f"{100 * tp['MOTA']:.1f} / {100 * tp['IDF1']:.1f} -> {100 * tc['MOTA']:.1f} / {100 * tc['IDF1']:.1f}"
        ho = "; ".join(f"{label} ({h['sequences']} seq.) {100 * h['preset']['MOTA']:.1f} / "
                       f"{100 * h['preset']['IDF1']:.1f} -> {100 * h['chosen']['MOTA']:.1f} / "
                       f"{100 * h['chosen']['IDF1']:.1f}" for label, h in rec["heldout"].items())
        out.append(f"| {model} | {change} | {tune} ({rec['settings_tried']} settings, {rec['tune_sequences']} "
                   f"sequences) | {ho} |")
        for m in TUNING_METRICS:
            d = 100 * (held[f"{m}_chosen"] - held[f"{m}_preset"])
            lo, hi, p = paired_t(d)
            tests.append({"model": model, "metric": m, "n": len(d), "mean": float(d.mean()), "lo": lo, "hi": hi,
                          "p": p, "changed": bool(ch)})
    t = pd.DataFrame(tests)
    t["p_holm"] = holm(t["p"])
    out += ["", f"Per held-out sequence, chosen minus preset (points), mean [95% interval], p after Holm's "
            f"correction across the {len(t)} effects of this block; **bold**: a finding (p_holm < {ALPHA:g}):", ""]
    for r in t.itertuples(index=False):
        if not r.changed:
            out.append(f"- {r.model} {r.metric}: no change (the preset kept).")
            continue
        cell = f"{r.mean:+.2f} [{r.lo:+.2f}, {r.hi:+.2f}], p_holm {r.p_holm:.2g} ({r.n} sequences)"
        if r.p_holm < ALPHA:
            word = "better" if r.mean > 0 else "worse"
            out.append(f"- {r.model} {r.metric}: **{cell}**: the choice is {word} on held-out data.")
        else:
            out.append(f"- {r.model} {r.metric}: {cell}: not resolved on these sequences.")
    mota = t[t["metric"] == "MOTA"]
    out += ["", f"MOTA gained on the tune split by the choice: {'; '.join(gains)}. The held-out MOTA intervals are "
            + ", ".join(f"{(r.hi - r.lo) / 2:.1f}" for r in mota.itertuples(index=False))
            + " points either side of their means (" + ", ".join(mota["model"]) + ")."]
    return "\n".join(out) + "\n"

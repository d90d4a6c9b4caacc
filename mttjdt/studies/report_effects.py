"""The ``effects`` generator of ``mttjdt report``: a paired effects table (``effects.csv``: ``metric, n, effect,
ci_low, ci_high, p_value, p_holm, finding, better_on, worse_on``, as ``scripts/class_by_track.py`` writes it) as one
line per metric, findings in bold, the others labelled unresolved with their interval."""

from __future__ import annotations

from pathlib import Path

from mttjdt.errors import InputError

__all__ = ["effects_block"]

#: Metrics given in percentage points (the rest are counts per split).
_POINTS = ("MOTA", "IDF1", "HOTA", "DetA", "AssA")


def effects_block(sources: dict[str, Path]) -> str:
    from mttjdt.studies.ablate.effects import ALPHA
    from mttjdt.studies.report_io import read_csv as _read_csv

    if len(sources) != 1:
        raise InputError(f"the effects generator takes one folder, got {len(sources)}")
    e = _read_csv(next(iter(sources.values())) / "effects.csv")
    n = int(e["n"].max()) if len(e) else 0
    out = [f"Per split, the change minus the baseline on the same detections ({n} splits), mean [95% interval], p "
           f"after Holm's correction across the {len(e)} metrics; **bold**: a finding (p_holm < {ALPHA:g}). MOTA and "
           "IDF1 in points, counts per split.", "",
           "| metric | effect [95% interval] | p_holm | better on | worse on |", "|---|---|---:|---:|---:|"]
    for r in e.itertuples(index=False):
        f = "{:+.2f}" if r.metric in _POINTS else "{:+.1f}"
        txt = f"{f.format(r.effect)} [{f.format(r.ci_low)}, {f.format(r.ci_high)}]"
        txt = f"**{txt}**" if bool(r.finding) else f"{txt} (not resolved)"
        out.append(f"| {r.metric} | {txt} | {r.p_holm:.2g} | {int(r.better_on)} | {int(r.worse_on)} |")
    return "\n".join(out) + "\n"

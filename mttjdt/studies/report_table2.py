"""The ``ablation_table`` report block: Table 2 as mean ± sample std over seeds, from an ablation folder's
``table.csv`` and ``runs.csv``; where the seeds were run apart (``scripts/ablation_merge.py``: a ``part`` column),
which seeds each part holds and whether the parts' module effects disagree (``effects_by_part.csv``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mttjdt.errors import InputError
from mttjdt.studies.ablate.effects import holm
from mttjdt.studies.report_io import read_csv

__all__ = ["ablation_table_block", "TABLE_COLUMNS", "PART_ALPHA"]

#: The columns of the page's table (metric, higher is better), in order.
TABLE_COLUMNS = (("MOTA", True), ("IDF1", True), ("HOTA", True), ("Prcn", True), ("Rcll", True), ("FP", False),
                 ("FN", False), ("IDSW", False))
#: A part-to-part difference is reported as one when its Welch p-value is below this (before any correction: the
#: check is meant to flag, not to conclude).
PART_ALPHA = 0.05


def _cell(mean: float, std: float, rate: bool) -> str:
    if rate:
        return f"{mean:.1f} ± {std:.1f}"
    return f"{mean:,.0f} ± {std:,.0f}"


def ablation_table_block(sources: dict[str, Path]) -> str:
    """``sources``: one ``label -> folder`` (``table.csv``, ``runs.csv``; ``effects_by_part.csv`` where the seeds
    come in parts)."""
    from mttjdt.studies.ablate.tables import RATE_METRICS

    if len(sources) != 1:
        raise InputError(f"the ablation_table generator takes one folder, got {len(sources)}")
    d = next(iter(sources.values()))
    table = read_csv(d / "table.csv").set_index("config")
    runs = read_csv(d / "runs.csv")
    n = sorted({int(v) for v in table["repeats"]})
    seeds = ", ".join(str(int(s)) for s in sorted(runs["seed"].unique()))
    out = [f"Mean ± sample std over {'/'.join(map(str, n))} training seeds ({seeds}); rates in %.", "",
           "| Models | " + " | ".join(f"{m} {'↑' if up else '↓'}" for m, up in TABLE_COLUMNS) + " |",
           "|---|" + "---:|" * len(TABLE_COLUMNS)]
    for config, r in table.iterrows():
        out.append(f"| {config} | " + " | ".join(_cell(r[m], r[f"{m}_std"], m in RATE_METRICS)
                                                for m, _ in TABLE_COLUMNS) + " |")
    # every run's ground-truth count, FN / (1 - recall): runs made apart were scored against the same boxes or not
    gt = (runs["FN"] / (1.0 - runs["Rcll"])).round().astype(int)
    if gt.nunique() == 1:
        out += ["", f"Every run was scored against the same {int(gt.iloc[0]):,} ground-truth boxes (FN / (1 - Rcll) "
                "of each row of runs.csv)."]
    else:
        out += ["", "**The runs were not scored against the same ground truth**: FN / (1 - Rcll) takes the values "
                + ", ".join(f"{v:,}" for v in sorted(gt.unique())) + "."]
    if "part" in runs:
        out += ["", "**The seeds' parts** (run apart and merged): " + "; ".join(
            f"`{part}`: seed{'s' if g['seed'].nunique() > 1 else ''} "
            f"{', '.join(str(int(s)) for s in sorted(g['seed'].unique()))}"
            for part, g in runs.groupby("part", sort=False)) + "."]
        if (d / "effects_by_part.csv").is_file():
            bp = read_csv(d / "effects_by_part.csv")
            parts = list(dict.fromkeys(bp["part"]))
            lines, flagged, tests = [], [], []
            for (module, metric), g in bp.groupby(["module", "metric"], sort=False):
                if metric not in ("MOTA", "IDF1", "IDSW"):
                    continue
                by = g.set_index("part")
                rate = metric in RATE_METRICS
                fmt = (lambda v: f"{v:+.1f}") if rate else (lambda v: f"{v:+,.0f}")
                p = float(g["part_p"].iloc[0])
                test = f"Welch p {p:.2g}" if p == p else "no spread to test"
                cell = " vs ".join(fmt(by.loc[pt, "effect"]) for pt in parts) + f" ({test})"
                lines.append(f"{module} {metric} {cell}")
                tests.append((f"{module} {metric}", p))
                if p < PART_ALPHA:
                    flagged.append(f"{module} {metric}")
            tested = bp["part_p"].notna().any()
            adj = holm([p for _, p in tests])
            n_tests = int(np.isfinite(adj).sum())
            after = [f"{name} (p_holm {a:.2g})" for (name, _), a in zip(tests, adj) if a < PART_ALPHA]
            holm_line = (f" After Holm's correction across the {n_tests} test{'s' if n_tests != 1 else ''}: "
                         + (", ".join(after) if after else f"none (smallest p_holm {np.nanmin(adj):.2g})") + ".")
            if flagged:
                verdict = ("**Parts that disagree** (Welch p < 0.05, uncorrected): " + ", ".join(flagged) + "."
                           + holm_line)
            elif tested:
                verdict = "**No effect differs between the parts** (every Welch p >= 0.05, uncorrected)." + holm_line
            else:
                verdict = ("**Not tested yet**: Welch's test needs two seeds in each part with a spread; until then "
                           "the parts' effects stand side by side above, untested.")
            out += ["", "**Per part** (" + " vs ".join(f"`{p}`" for p in parts) + ", mean paired effect within "
                    "each): " + "; ".join(lines) + ".", "", verdict]
    return "\n".join(out) + "\n"

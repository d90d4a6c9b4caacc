#!/usr/bin/env python
"""One Table 2 from ablations run apart (other seeds, another session, another machine): the same configurations,
data and budget, disjoint seeds.

    python scripts/ablation_merge.py docs/ablation/visdrone \\
        amx_bf16=docs/ablation/seeds0_2/visdrone avx2_fp32=docs/ablation/seeds3_4/visdrone

Each ``LABEL=FOLDER`` is an ``mttjdt ablate`` output (its ``runs.csv``; ``runs_by_sequence.csv`` and ``costs.csv``
where it has them). Writes OUT/runs.csv (every seed's row, with a ``part`` column: the label of the folder it came
from), OUT/runs_by_sequence.csv and OUT/costs.csv (the parts that have them), OUT/table.csv (mean and std over all
seeds), OUT/effects.csv (the paired effects over all seeds, Holm across the modules), and OUT/effects_by_part.csv
(the same effects within each part, and ``part_p``: a Welch test of whether the parts' per-seed differences
differ, so that mixing machines or precisions is checked rather than assumed harmless); with ``--plots``,
OUT/plots/{MOTA,IDF1,IDSW}.png over all seeds. A seed met in two parts is
an error: it would be counted twice.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import pandas as pd


def main() -> int:
    from mttjdt.errors import InputError
    from mttjdt.fileio import atomic_write
    from mttjdt.studies.ablate.effects import module_effects, module_pairs
    from mttjdt.studies.ablate.plan import PAPER_CONFIGS
    from mttjdt.studies.ablate.tables import RATE_METRICS, summarize_runs
    from mttjdt.studies.report_io import read_csv

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("parts", nargs="+", metavar="LABEL=FOLDER")
    ap.add_argument("--plots", action="store_true", help="also OUT/plots/{MOTA,IDF1,IDSW}.png over all seeds")
    a = ap.parse_args()
    runs, by_seq, costs = [], [], []
    for spec in a.parts:
        label, _, folder = spec.partition("=")
        if not label or not folder:
            raise SystemExit(f"error: expected LABEL=FOLDER, got {spec!r}")
        folder = Path(folder)
        r = read_csv(folder / "runs.csv").drop(columns=["part"], errors="ignore")
        runs.append(r.assign(part=label))
        for name, acc in (("runs_by_sequence.csv", by_seq), ("costs.csv", costs)):
            if (folder / name).is_file():
                acc.append(pd.read_csv(folder / name).assign(part=label))
    allruns = pd.concat(runs, ignore_index=True)
    twice = allruns.groupby(["config", "seed"])["part"].nunique()
    if (twice > 1).any():
        raise InputError(f"seeds met in two parts (they would count twice): {twice[twice > 1].index.tolist()}")
    configs = [c for c in PAPER_CONFIGS if c in set(allruns["config"])]
    allruns = allruns.sort_values(["config", "seed"], key=lambda s: s.map(configs.index) if s.name == "config"
                                  else s, kind="stable").reset_index(drop=True)
    a.out.mkdir(parents=True, exist_ok=True)
    with atomic_write(a.out / "runs.csv") as fh:
        allruns.to_csv(fh, index=False)
    for name, acc in (("runs_by_sequence.csv", by_seq), ("costs.csv", costs)):
        if acc:
            with atomic_write(a.out / name) as fh:
                pd.concat(acc, ignore_index=True).to_csv(fh, index=False)
    table = summarize_runs(allruns, configs)
    with atomic_write(a.out / "table.csv") as fh:
        table.to_csv(fh, float_format="%.6g")
    if a.plots:
        from mttjdt.studies.ablate.plots import write_plots

        write_plots(table, a.out / "plots", runs=allruns, metrics=("MOTA", "IDF1", "IDSW"))
    effects = module_effects(allruns, configs)
    with atomic_write(a.out / "effects.csv") as fh:
        effects.to_csv(fh, index=False, float_format="%.6g")

    # the same effects within each part, and whether the parts disagree (Welch's t-test on the per-seed differences)
    from scipy import stats

    parts = list(dict.fromkeys(allruns["part"]))
    rows = []
    for module, without, with_ in module_pairs(configs):
        for metric in effects[effects["module"] == module]["metric"]:
            scale = 100.0 if metric in RATE_METRICS else 1.0
            diffs = {}
            for part in parts:
                p = allruns[allruns["part"] == part]
                w = p[p["config"] == with_].set_index("seed")[metric]
                wo = p[p["config"] == without].set_index("seed")[metric]
                d = ((w - wo).dropna() * scale).to_numpy()
                diffs[part] = d
                rows.append({"module": module, "metric": metric, "part": part, "n": len(d),
                             "effect": float(d.mean()) if len(d) else math.nan})
            if len(parts) == 2 and all(len(d) >= 2 for d in diffs.values()):
                pv = float(stats.ttest_ind(*diffs.values(), equal_var=False).pvalue)
            else:
                pv = math.nan
            for r in rows[-len(parts):]:
                r["part_p"] = pv
    with atomic_write(a.out / "effects_by_part.csv") as fh:
        pd.DataFrame(rows).to_csv(fh, index=False, float_format="%.6g")
    show = effects[effects["metric"].isin(["MOTA", "IDF1", "IDSW"])]
    print(show[["module", "metric", "n", "effect", "ci_low", "ci_high", "p_holm", "finding"]].to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())

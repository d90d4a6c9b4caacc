"""Prose written by the data (``mttjdt report DOC``): the numbers of a results page come from its committed CSVs,
never typed by hand.

A page marks each block a command writes::

    <!-- mttjdt report: errors demo_val=errors/demo_val eval3000=errors/eval3000 -->
    ... (written by the generator; never edit by hand) ...
    <!-- end of mttjdt report -->

The first word after ``mttjdt report:`` names the generator (:data:`GENERATORS`), the ``label=folder`` pairs its
inputs (folders relative to the page): ``errors`` (folders of ``mttjdt analyze --errors``), ``ablation`` (an
``mttjdt ablate`` folder: its ``effects.csv`` and ``runs.csv``), ``sweeps`` (the collected sweeps' ``sweeps.csv``),
``tracker_parts`` (``scripts/chainingx_parts.py``'s ``effects.csv``), ``camera_sources`` / ``camera_sources_row``, ``study_costs`` (``mttjdt ablate``'s ``costs.csv``, :mod:`mttjdt.studies.report_costs`), ``ablation_table``
(Table 2's mean ± std and its seeds' parts, :mod:`mttjdt.studies.report_table2`), ``training_stages`` (the
packaged models' training stages from their cards, :mod:`mttjdt.studies.report_training`)
(``bench tracker --plain``'s summary and ``scripts/camera_sources_study.py``'s table, :mod:`mttjdt.studies.report_camera`). :func:`render_page` rewrites every block from the CSVs as they are now;
``mttjdt report --check DOC`` fails when a block differs from what its CSVs give (the test suite runs it on the
shipped pages), so a number in the text cannot drift from its data.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Callable

from mttjdt.errors import InputError

__all__ = ["GENERATORS", "render_page", "check_page", "errors_block", "ablation_block", "sweeps_block",
           "tracker_parts_block", "answers_block",
           "engine_track_block"]

_BEGIN = re.compile(r"<!-- mttjdt report: (?P<gen>[a-z][a-z0-9_]*)(?P<args>(?: [A-Za-z0-9_.-]+=[^ ]+)*) -->")
_MARKER = "<!-- mttjdt report:"  # any line that starts a block must match _BEGIN (else it would be skipped silently)
_END = "<!-- end of mttjdt report -->"


from mttjdt.studies.report_io import read_csv as _read_csv  # noqa: E402  (shared with the other generators)


def _num(v: float) -> str:
    """A measured characteristic, with as many decimals as its size needs."""
    return f"{v:,.0f}" if abs(v) >= 100 else (f"{v:.1f}" if abs(v) >= 1 else f"{v:.3f}")


def _pp(x: float, signed: bool = True) -> str:
    """A fraction in percentage points, two decimals."""
    return f"{100 * x:+.2f}" if signed else f"{100 * x:.2f}"


def errors_block(sources: dict[str, Path]) -> str:
    """The results of ``mttjdt analyze --errors`` for one or more splits (``label -> OUT folder`` with
    ``errors.json``, ``repairs.csv``, ``errors_by_cause.csv``, ``causes_by_class.csv``): each split's scores, the
    repair table side by side, the per-class breakdown, the causes, and the findings stated from those tables."""
    labels = list(sources)
    base, rep, cause, by_class = {}, {}, {}, {}
    for lab, d in sources.items():
        meta = json.loads((d / "errors.json").read_text()) if (d / "errors.json").is_file() else None
        if meta is None:
            raise InputError("expected errors.json (mttjdt analyze --errors)", d / "errors.json")
        base[lab] = meta["base"]
        rep[lab] = _read_csv(d / "repairs.csv")
        cause[lab] = _read_csv(d / "errors_by_cause.csv")
        by_class[lab] = _read_csv(d / "causes_by_class.csv")
    out = []
    for lab in labels:
        b = base[lab]
        out.append(f"- `{lab}`: MOTA {100 * b['MOTA']:.1f}%, IDF1 {100 * b['IDF1']:.1f}%; "
                   f"{int(b['num_objects']):,} GT boxes, FN {int(b['FN']):,}, FP {int(b['FP']):,}, "
                   f"IDSW {int(b['IDSW']):,}.")
    out += ["", "**What each repair gains** (each alone, on ground-truth identity; `count / GT` is the gain if it "
            "removes exactly its errors; down to `interaction` the rows sum to 100 - MOTA):", ""]
    head = "| repair | " + " | ".join(f"{lab}: errors | count / GT | dMOTA | dIDF1" for lab in labels) + " |"
    out += [head, "|---|" + "---:|---:|---:|---:|" * len(labels)]
    fams = [r for r in rep[labels[0]][rep[labels[0]]["scope"] == "all"]["repair"]]
    for f in fams:
        cells = []
        for lab in labels:
            r = rep[lab][(rep[lab]["scope"] == "all") & (rep[lab]["repair"] == f)].iloc[0]
            cnt = "" if f == "interaction" else f"{int(r['count']):,}"
            cog = "" if f == "interaction" else _pp(r["count_over_gt"], False)
            cells.append(f"{cnt} | {cog} | {_pp(r['dMOTA'])} | {_pp(r['dIDF1'])}")
        out.append(f"| {f} | " + " | ".join(cells) + " |")
    out += ["", "**Per class** (MOTA / IDF1 of the class, its largest repair and its interaction, percentage points):",
            "", "| class | " + " | ".join(f"{lab}: GT | MOTA / IDF1 | largest repair | interaction" for lab in labels)
            + " |", "|---|" + "---:|---:|---|---:|" * len(labels)]
    classes = [c for c in rep[labels[0]]["scope"].drop_duplicates() if c != "all"]
    for lab in labels[1:]:
        classes += [c for c in rep[lab]["scope"].drop_duplicates() if c != "all" and c not in classes]
    for c in classes:
        cells = []
        for lab in labels:
            g = rep[lab][rep[lab]["scope"] == c]
            if len(g) == 0:
                cells.append(" |  |  | ")
                continue
            allr = g[g["repair"] == "all"].iloc[0]
            fam = g[~g["repair"].isin(["interaction", "all"])]
            top = fam.loc[fam["dMOTA"].idxmax()]
            inter = g[g["repair"] == "interaction"]["dMOTA"].iloc[0]
            cells.append(f"{int(allr['GT']):,} | {100 * (allr['MOTA'] - allr['dMOTA']):.1f} / "
                         f"{100 * (allr['IDF1'] - allr['dIDF1']):.1f} | {top['repair']} {_pp(top['dMOTA'])} | "
                         f"{_pp(inter)}")
        out.append(f"| {c} | " + " | ".join(cells) + " |")
    out += ["", "**Causes** (each cause's errors removed alone: a miss inserted, a false positive dropped, a switch "
            "joined; count, share of its kind, dMOTA, dIDF1 in points):", "",
            "| kind | cause | " + " | ".join(f"{lab}: count | share | dMOTA | dIDF1" for lab in labels) + " |",
            "|---|---|" + "---:|---:|---:|---:|" * len(labels)]
    keys = list(dict.fromkeys(zip(cause[labels[0]]["kind"], cause[labels[0]]["cause"])))
    for lab in labels[1:]:
        keys += [k for k in zip(cause[lab]["kind"], cause[lab]["cause"]) if k not in keys]
    order = {"FN": 0, "FP": 1, "IDSW": 2}
    keys.sort(key=lambda k: (order[k[0]], k[1] == "(all)"))
    for kind, cs in keys:
        cells = []
        for lab in labels:
            t = cause[lab]
            r = t[(t["kind"] == kind) & (t["cause"] == cs)]
            if len(r) == 0:
                cells.append("0 |  |  | ")
                continue
            r = r.iloc[0]
            cells.append(f"{int(r['count']):,} | {100 * r['share']:.1f}% | {_pp(r['dMOTA'])} | {_pp(r['dIDF1'])}")
        out.append(f"| {kind} | {cs} | " + " | ".join(cells) + " |")
    out += ["", "**What the tables say** (each line read off the tables above):", ""]
    out += _error_findings(labels, base, rep, cause, by_class)
    return "\n".join(out) + "\n"


def _error_findings(labels, base, rep, cause, by_class) -> list[str]:
    lines = []
    for lab in labels:
        r = rep[lab][rep[lab]["scope"] == "all"]
        fam = r[~r["repair"].isin(["interaction", "all"])].sort_values("dMOTA", ascending=False)
        inter = r[r["repair"] == "interaction"].iloc[0]
        gap = 1 - base[lab]["MOTA"]
        ranked = ", ".join(f"{x.repair} {_pp(x.dMOTA)}" for x in fam.itertuples(index=False))
        lines.append(f"- `{lab}`: of the {_pp(gap, False)} MOTA points to 100, the repairs rank {ranked}; "
                     f"interaction {_pp(inter['dMOTA'])} ({100 * abs(inter['dMOTA']) / max(gap, 1e-12):.1f}% of the "
                     "gap).")
        t = cause[lab]
        fn = t[(t["kind"] == "FN") & (t["cause"] != "(all)")].sort_values("dMOTA", ascending=False).head(3)
        lines.append(f"  Largest miss causes: " + "; ".join(
            f"{x.cause} {100 * x.share:.1f}% of the misses ({_pp(x.dMOTA)} MOTA)" for x in fn.itertuples(index=False))
            + ".")
        fp = t[(t["kind"] == "FP") & (t["cause"] != "(all)")].sort_values("count", ascending=False)
        if len(fp):
            x = fp.iloc[0]
            lines.append(f"  Most false positives are {x['cause']} ({100 * x['share']:.1f}%).")
        sw = t[(t["kind"] == "IDSW") & (t["cause"] == "(all)")]
        if len(sw):
            x = sw.iloc[0]
            top = t[(t["kind"] == "IDSW") & (t["cause"] != "(all)")].sort_values("count", ascending=False).head(2)
            lines.append(f"  ID switches: {int(x['count'])} cost {_pp(x['dMOTA'])} MOTA and {_pp(x['dIDF1'])} IDF1; "
                         "the most frequent causes " + ", ".join(f"{y.cause} ({100 * y.share:.0f}%)"
                                                                 for y in top.itertuples(index=False)) + ".")
        bc = by_class[lab]
        miss = bc[bc["kind"] == "FN"].groupby("class")["count"].sum().sort_values(ascending=False).head(3)
        lines.append("  Misses by class: " + ", ".join(f"{c} {int(n):,}" for c, n in miss.items()) + ".")
    return lines


_EFFECT_COLUMNS = ("MOTA", "IDF1", "HOTA", "FP", "IDSW")


def ablation_block(sources: dict[str, Path]) -> str:
    """What each module buys, from an ablation folder's ``effects.csv`` and ``runs.csv`` (one source, label
    ``table``): per module the paired effect, its 95% interval and Holm's p-value for MOTA, IDF1, HOTA, FP and
    IDSW, the paper's Table 2 difference beside; then the findings (p_holm < 0.05) and what is not resolved."""
    from mttjdt.studies.ablate.effects import ALPHA
    from mttjdt.studies.ablate.tables import RATE_METRICS
    from mttjdt.studies.paper_tables import paper_table2

    if len(sources) != 1:
        raise InputError(f"the ablation generator takes one folder, got {len(sources)}")
    d = next(iter(sources.values()))
    e = _read_csv(d / "effects.csv")
    runs = _read_csv(d / "runs.csv")
    paper = paper_table2()
    seeds = sorted(runs["seed"].unique())
    seqs = f", {runs['sequence'].nunique()} sequences" if "sequence" in runs else ""
    out = [f"{len(seeds)} training seeds per configuration ({', '.join(str(int(x)) for x in seeds)}){seqs}; "
           "each cell: mean paired difference (with minus without, same seed) [95% interval], p after Holm's "
           f"correction across the {e['module'].nunique()} modules of each metric; **bold**: a finding "
           f"(p_holm < {ALPHA:g}). Rates in percentage points.", "",
           "| module | " + " | ".join(_EFFECT_COLUMNS) + " | paper: MOTA / IDF1 / IDSW |",
           "|---|" + "---:|" * len(_EFFECT_COLUMNS) + "---|"]

    def fmt(r) -> str:
        rate = r["metric"] in RATE_METRICS
        f = (lambda v: f"{v:+.1f}") if rate else (lambda v: f"{v:+,.0f}")
        txt = f"{f(r['effect'])} [{f(r['ci_low'])}, {f(r['ci_high'])}] p {r['p_holm']:.2g}"
        return f"**{txt}**" if bool(r["finding"]) else txt

    findings, open_, vs_paper = [], [], []
    for (module, without, with_), g in e.groupby(["module", "without", "with"], sort=False):
        by = g.set_index("metric")
        cells = [fmt(by.loc[m].to_dict() | {"metric": m}) if m in by.index else "—" for m in _EFFECT_COLUMNS]
        pd_ = ""
        if with_ in paper.index and without in paper.index:
            diff = paper.loc[with_] - paper.loc[without]
            pd_ = f"{diff['MOTA']:+.1f} / {diff['IDF1']:+.1f} / {diff['IDSW']:+,.0f}"
            inside = []
            for m in ("MOTA", "IDF1", "IDSW"):
                if m in by.index:
                    lo, hi = by.loc[m, "ci_low"], by.loc[m, "ci_high"]
                    inside.append(f"{m} {'inside' if lo <= diff[m] <= hi else 'outside'}")
            vs_paper.append(f"{module}: " + ", ".join(inside))
        out.append(f"| {module} ({without} → {with_}) | " + " | ".join(cells) + f" | {pd_} |")
        for m in _EFFECT_COLUMNS:
            if m not in by.index:
                continue
            r = by.loc[m].to_dict() | {"metric": m}
            line = f"{module} on {m}: {fmt(r).strip('*')}"
            (findings if bool(r["finding"]) else open_).append(line)
    out += ["", f"**Findings** (p_holm < {ALPHA:g}): " + ("; ".join(findings) if findings else "none") + ".", "",
            "**Not resolved at this budget** (the interval says how large the effect could be): "
            + "; ".join(open_) + ".", "",
            "**The paper's difference against this interval**: " + "; ".join(vs_paper) + "."]
    return "\n".join(out) + "\n"


_SWEEP_CHARS = (("chr_size", "box area px²", "{:.0f}"), ("chr_density", "objects/frame", "{:.1f}"),
                ("chr_brightness", "brightness", "{:.0f}"), ("chr_occluded_share", "occluded share", "{:.1%}"),
                ("chr_camera_shift_px", "camera px/frame", "{:.2f}"), ("chr_center_move", "centre move px/frame",
                                                                     "{:.2f}"))


def sweeps_block(sources: dict[str, Path]) -> str:
    """The sweeps' answer from ``sweeps.csv`` (one source, label ``sweeps``): per tracker and metric the F-test of
    each factor with Holm's correction, the ranking of the significant factors and the tied rest, every level's
    mean ± std (MOTA, IDF1, DetA, AssA), ChainingX minus ByteTrack per level, and the confounds (characteristics a
    level moves by more than the tolerance though its factor does not sweep them), computed by
    ``mttjdt.studies.sweep.stats`` (which also gives ``collect_sweeps``' ``tests.csv`` and ``confounds.csv``)."""
    import numpy as np

    from mttjdt.studies.ablate.effects import ALPHA
    from mttjdt.studies.sweep.report import PAPER_FIG7
    from mttjdt.studies.sweep.stats import CONFOUND_TOLERANCE, confounds, level_tests, ranked_factors

    if len(sources) != 1:
        raise InputError(f"the sweeps generator takes one folder, got {len(sources)}")
    d = next(iter(sources.values()))
    import pandas as pd

    if not (d / "sweeps.csv").is_file():
        raise InputError("expected sweeps.csv (mttjdt.studies.sweep.report.collect_sweeps)", d / "sweeps.csv")
    s = pd.read_csv(d / "sweeps.csv", dtype={"level": str})
    tests = level_tests(s)
    conf = confounds(s)
    seeds = sorted(s["seed"].unique())
    trackers = list(dict.fromkeys(s["tracker"]))
    out = [f"Scene seeds {', '.join(str(int(x)) for x in seeds)} at every level of every factor; trackers "
           f"{', '.join(f'`{t}`' for t in trackers)}. Each factor's test: does the level change the metric (F-test, "
           f"levels x seeds with the seed as a block), Holm-corrected across the {s['factor'].nunique()} factors; "
           f"**bold**: p_holm < {ALPHA:g}. Range: best minus worst level mean, percentage points.", ""]
    main = trackers[0]
    metrics = ("MOTA", "IDF1", "DetA", "AssA")
    out += [f"| factor (`{main}`) | " + " | ".join(f"{m} range, best → worst | p_holm" for m in metrics)
            + " | the paper (Section V-A, Fig. 7) |", "|---|" + "---|---:|" * len(metrics) + "---|"]
    for fac in dict.fromkeys(s["factor"]):
        cells = []
        for m in metrics:
            r = tests[(tests["tracker"] == main) & (tests["metric"] == m) & (tests["factor"] == fac)].iloc[0]
            p = f"{r['p_holm']:.2g}"
            cells.append(f"{r['range']:.1f}, {r['best']} → {r['worst']} | " + (f"**{p}**" if r["significant"] else p))
        out.append(f"| {fac} | " + " | ".join(cells) + f" | {PAPER_FIG7.get(fac, '')} |")
    out.append("")
    for t in trackers:
        for m in ("MOTA", "IDF1"):
            ranked, tied = ranked_factors(tests, t, m)
            out.append(f"- `{t}` {m}: ranked (significant, largest range first): "
                       + (" > ".join(ranked) if ranked else "none") + "; tied, not resolved at this many seeds: "
                       + (", ".join(tied) if tied else "none") + ".")
    n_bad = int((~conf["within"]).sum())
    n_tested = int((~conf["swept"] & (conf["level"] != conf["base_level"])).sum())
    n_sys = int(conf["systematic"].sum()) if "systematic" in conf else 0
    out += ["", f"**Confounds**: {n_bad} of {n_tested} (level, characteristic) cells move by more than "
            f"{100 * CONFOUND_TOLERANCE:.0f}% from their factor's base level though the factor does not sweep them; "
            f"{n_sys} of those move systematically (the paired test over the scene seeds, Holm across the factor's "
            "cells, p_holm < 0.05), the rest within the scenes' own spread:",
            "", "| factor | level (base) | characteristic | value | base | change | p_holm |",
            "|---|---|---|---:|---:|---:|---:|"]
    for r in conf[~conf["within"]].itertuples(index=False):
        p = getattr(r, "p_holm", float("nan"))
        cell = f"**{p:.2g}**" if getattr(r, "systematic", False) else f"{p:.2g}"
        out.append(f"| {r.factor} | {r.level} ({r.base_level}) | {r.what} | {_num(r.value)} | {_num(r.base)} | "
                   f"{100 * r.relative:+.0f}% | {cell} |")
    out += ["", "**Per factor** (mean ± sample std over seeds, rates in %; `ChainingX - ByteTrack` is the per-seed "
            "IDF1 difference of the two trackers on the same detections, mean over seeds, points):", ""]
    for fac, g in s.groupby("factor", sort=False):
        levels = list(dict.fromkeys(g["level"]))
        out += [f"*{fac}*", "", "| level | " + " | ".join(levels) + " |", "|---|" + "---|" * len(levels)]
        for t in trackers:
            for m in metrics:
                cells = []
                for lv in levels:
                    v = 100 * g[(g["tracker"] == t) & (g["level"] == lv)][m].to_numpy(float)
                    cells.append(f"{v.mean():.1f} ± {v.std(ddof=1):.1f}" if len(v) > 1 else f"{v.mean():.1f}")
                out.append(f"| {m} `{t}` | " + " | ".join(cells) + " |")
        a = trackers[0]
        for b in trackers[1:]:  # the first tracker against each other one, per seed (e.g. the chain cue off)
            cells = []
            for lv in levels:
                ga = g[(g["tracker"] == a) & (g["level"] == lv)].set_index("seed")["IDF1"]
                gb = g[(g["tracker"] == b) & (g["level"] == lv)].set_index("seed")["IDF1"]
                k = ga.index.intersection(gb.index)
                cells.append(f"{100 * float(np.mean(ga[k] - gb[k])):+.1f}" if len(k) else "")
            out.append(f"| IDF1 `{a}` - `{b}` | " + " | ".join(cells) + " |")
        first = g[g["tracker"] == trackers[0]]
        for c, label, fmt in _SWEEP_CHARS:
            if c in first:
                out.append(f"| {label} | " + " | ".join(fmt.format(first[first["level"] == lv][c].mean())
                                                      for lv in levels) + " |")
        out.append("")
    return "\n".join(out)


def tracker_parts_block(sources: dict[str, Path]) -> str:
    """What each part of ChainingX buys (``scripts/chainingx_parts.py``'s ``effects.csv`` and ``runs.csv``, one
    source): per benchmark, each part's effect (ChainingX minus ChainingX without it) on IDF1, MOTA, HOTA and ID
    switches, with the 95% interval, Holm's p across the four effects and the runs ChainingX is ahead on."""
    from mttjdt.studies.ablate.effects import ALPHA

    if len(sources) != 1:
        raise InputError(f"the tracker_parts generator takes one folder, got {len(sources)}")
    d = next(iter(sources.values()))
    e = _read_csv(d / "effects.csv")
    runs = _read_csv(d / "runs.csv")
    out = [f"Each cell: ChainingX minus ChainingX without the part, per run on the same detections, mean [95% "
           f"interval], p after Holm's correction across the four effects of that metric and benchmark, and the "
           f"runs where ChainingX is better / worse; **bold**: a finding (p_holm < {ALPHA:g}). IDF1, MOTA, HOTA in "
           "points; IDSW in switches per run (negative: the part removes switches).", ""]
    metrics = ("IDF1", "MOTA", "HOTA", "IDSW")
    for bench, g in e.groupby("benchmark", sort=False):
        r = runs[runs["benchmark"] == bench]
        n_seq = r["sequence"].nunique()
        seeds = sorted(int(x) for x in r["seed"].unique() if int(x) >= 0)
        what = (f"{n_seq} real camera motions x scene seeds {', '.join(map(str, seeds))}" if seeds else
                f"{n_seq} sequences, the packaged model's detections")
        out += [f"*{bench}* ({what}; {int(g['n'].max())} runs):", "",
                "| part switched off | " + " | ".join(metrics) + " |", "|---|" + "---:|" * len(metrics)]
        for part, gp in g.groupby("effect_of", sort=False):
            by = gp.set_index("metric")
            cells = []
            for m in metrics:
                x = by.loc[m]
                f = (lambda v: f"{v:+.2f}") if m != "IDSW" else (lambda v: f"{v:+.1f}")
                txt = (f"{f(x['effect'])} [{f(x['ci_low'])}, {f(x['ci_high'])}] p {x['p_holm']:.2g}, "
                       f"{int(x['ahead'])}/{int(x['behind'])}")
                cells.append(f"**{txt}**" if bool(x["finding"]) else txt)
            out.append(f"| {part} | " + " | ".join(cells) + " |")
        found = [f"{p_} ({m})" for (p_, m), f_ in zip(zip(g["effect_of"], g["metric"]), g["finding"]) if f_]
        out += ["", f"Findings on *{bench}*: " + (", ".join(found) if found else "none") + ".", ""]
    return "\n".join(out)


def answers_block(sources: dict[str, Path]) -> str:
    """The README's short answers, one line per study, from the same CSVs as the pages (sources ``errors``: an
    ``analyze --errors`` folder, ``ablation``: an ablation folder, ``parts``: the ChainingX parts folder,
    ``sweeps``: the collected sweeps)."""
    import pandas as pd

    from mttjdt.studies.sweep.stats import confounds, level_tests, ranked_factors

    need = {"errors", "ablation", "parts", "sweeps"}
    if set(sources) != need:
        raise InputError(f"the answers generator takes {sorted(need)}, got {sorted(sources)}")
    out = []
    meta = json.loads((sources["errors"] / "errors.json").read_text())
    rep = _read_csv(sources["errors"] / "repairs.csv")
    r = rep[rep["scope"] == "all"]
    fam = r[~r["repair"].isin(["interaction", "all"])].sort_values("dMOTA", ascending=False)
    inter = r[r["repair"] == "interaction"]["dMOTA"].iloc[0]
    out.append(f"- **Why trackers fail here** (the default model, `{sources['errors'].name}`, MOTA "
               f"{100 * meta['base']['MOTA']:.1f}%): of the {_pp(1 - meta['base']['MOTA'], False)} points to 100, "
               + ", ".join(f"{x.repair} {_pp(x.dMOTA)}" for x in fam.head(3).itertuples(index=False))
               + f"; what the repairs do not explain: {_pp(inter)} ([docs/errors.md](docs/errors.md)).")
    e = _read_csv(sources["ablation"] / "effects.csv")
    found = e[e["finding"].astype(bool) & e["metric"].isin(["MOTA", "IDF1", "IDSW", "FP"])]
    runs = _read_csv(sources["ablation"] / "runs.csv")
    def cited(x, name: str) -> str:
        """A finding with its 95% interval and Holm-corrected p (counts without decimals)."""
        f = (lambda v: f"{v:+,.0f}") if x.metric in ("IDSW", "FP") else (lambda v: f"{v:+.1f}")
        return f"{name} {x.metric} {f(x.effect)} [{f(x.ci_low)}, {f(x.ci_high)}], p_holm {x.p_holm:.2g}"

    out.append(f"- **Which module buys what** (Table 2, {runs['seed'].nunique()} training seeds, Holm-corrected): "
               + ("; ".join(cited(x, x.module) for x in found.itertuples(index=False)) if len(found)
                  else "no finding")
               + ("; every MOTA and IDF1 effect unresolved at this budget"
                  if not found["metric"].isin(["MOTA", "IDF1"]).any() else "")
               + " ([docs/ablation/](docs/ablation/README.md)).")
    pe = _read_csv(sources["parts"] / "effects.csv")
    cam = pe[(pe["benchmark"] == "camera") & (pe["metric"] == "IDF1")].sort_values("effect", ascending=False)
    out.append("- **What each part of ChainingX buys** (IDF1 points on the camera-motion benchmark, each part off "
               "alone, Holm-corrected): " + "; ".join(
                   cited(x, x.effect_of).replace(" IDF1 ", " ") + ("" if x.finding else " (not resolved)")
                   for x in cam.itertuples(index=False)) + ".")
    sw = pd.read_csv(sources["sweeps"] / "sweeps.csv", dtype={"level": str})
    tests = level_tests(sw)
    tr = sw["tracker"].iloc[0]
    ranked, tied = ranked_factors(tests, tr, "IDF1")
    conf = confounds(sw)
    out.append(f"- **What breaks tracking, one factor at a time** ({sw['seed'].nunique()} scene seeds): IDF1 ranks "
               + (" > ".join(ranked) if ranked else "no factor") + f", {len(tied)} factors tied (not resolved); "
               f"{int((~conf['within']).sum())} level x characteristic cells are confounds "
               "([docs/sweeps/](docs/sweeps/README.md)).")
    return "\n".join(out) + "\n"


_STAGE_COLUMNS = ("preprocess_ms", "backbone_ms", "head_ms", "decode_ms", "tracker_ms")


def engine_track_block(sources: dict[str, Path]) -> str:
    """``mttjdt track``'s speed and accuracy per model x engine x precision (one source, label ``runs``): per-frame
    stage medians from ``track_timings.csv`` (one row per run and sequence, averaged over the sequences; written by
    ``scripts/track_timings.py``), MOTA / IDF1 from ``<model>-<engine>-<precision>[-w<bits>|-nncf].json`` (``mttjdt
    eval --json``) and int8's tune-split record from ``<model>-w<bits>.model.json`` (``<model>-nncf.model.json``
    for NNCF's graphs)."""
    import math

    d = next(iter(sources.values()))
    t = _read_csv(d / "track_timings.csv")
    out = ["| model | engine, precision | ms a frame (preprocess + network + decode + tracker) | frames/s | "
           "MOTA / IDF1 | int8 on the tune split (MOTA fp32 -> int8) |", "|---|---|---:|---:|---|---|"]
    keys = ["model", "engine", "precision", "weight_bits", "quantizer"]
    t["weight_bits"] = t["weight_bits"].fillna(-1).astype(int)
    if "quantizer" not in t:  # older tables: every int8 graph came from ONNX Runtime's quantizer
        t["quantizer"] = ""
    t["quantizer"] = t["quantizer"].fillna("")
    for (model, engine, precision, bits, quantizer), g in t.groupby(keys, sort=False):
        nncf = quantizer == "nncf"
        ms = {c: float(g[c].mean()) if c in g and g[c].notna().any() else math.nan for c in _STAGE_COLUMNS}
        total = sum(v for v in ms.values() if v == v)
        if math.isnan(ms["preprocess_ms"]):  # older rows: the preprocessing is inside the backbone's time
            cell = f"{total:.1f}"
        else:
            net = ms["backbone_ms"] + ms["head_ms"]
            cell = f"{ms['preprocess_ms']:.1f} + {net:.1f} + {ms['decode_ms']:.1f} + {ms['tracker_ms']:.1f} = {total:.1f}"
        tag = f"{model}-{engine}-{precision}" + ("-nncf" if nncf else f"-w{bits}" if bits >= 0 else "")
        ev = d / f"{tag}.json"
        if not ev.is_file() and engine != "torch":
            ev = d / f"{model}-{engine}-{precision}-w8.json"  # fp32 graphs: the same in every export
        o = json.loads(ev.read_text())["OVERALL"] if ev.is_file() else None
        acc = ""
        rec = d / (f"{model}-nncf.model.json" if nncf else f"{model}-w{bits}.model.json")
        if precision == "int8" and rec.is_file():
            a = json.loads(rec.read_text())["variants"]["int8"].get("accuracy")
            if a:
                acc = f"{100 * a['mota_fp32']:.1f} -> {100 * a['mota_int8']:.1f}"
        what = f"{engine} {precision}" + (", NNCF" if nncf else f", {bits}-bit weights" if bits >= 0 else "")
        scores = f"{100 * o['MOTA']:.1f} / {100 * o['IDF1']:.1f}" if o else ""
        out.append(f"| {model} | {what} | {cell} | {1000 / total:.1f} | {scores} | {acc} |")
    return "\n".join(out) + "\n"


from mttjdt.studies.report_camera import camera_sources_block, camera_sources_row_block  # noqa: E402
from mttjdt.studies.report_effects import effects_block  # noqa: E402
from mttjdt.studies.report_finetune import finetune_block  # noqa: E402
from mttjdt.studies.report_int8 import int8_auto_block, int8_rule_block  # noqa: E402
from mttjdt.studies.report_tiny import tiny_scale_block  # noqa: E402
from mttjdt.studies.report_costs import study_costs_block  # noqa: E402
from mttjdt.studies.report_table2 import ablation_table_block  # noqa: E402
from mttjdt.studies.report_training import training_stages_block  # noqa: E402
from mttjdt.studies.report_tuning import tracker_tuning_block  # noqa: E402
from mttjdt.studies.report_curve import learning_curve_block  # noqa: E402

#: Generators by the name a page's marker gives.
GENERATORS: dict[str, Callable[[dict[str, Path]], str]] = {"errors": errors_block, "ablation": ablation_block,
                                                           "sweeps": sweeps_block,
                                                           "tracker_parts": tracker_parts_block,
                                                           "answers": answers_block,
                                                           "engine_track": engine_track_block,
                                                           "int8_rule": int8_rule_block,
                                                           "int8_auto": int8_auto_block,
                                                           "finetune": finetune_block,
                                                           "tiny_scale": tiny_scale_block,
                                                           "camera_sources": camera_sources_block,
                                                           "camera_sources_row": camera_sources_row_block,
                                                           "effects": effects_block,
                                                           "study_costs": study_costs_block,
                                                           "ablation_table": ablation_table_block,
                                                           "training_stages": training_stages_block,
                                                           "tracker_tuning": tracker_tuning_block,
                                                           "learning_curve": learning_curve_block}


def _blocks(text: str, page: Path):
    for i in (m.start() for m in re.finditer(re.escape(_MARKER), text)):
        if not _BEGIN.match(text, i):
            line = text.count("\n", 0, i) + 1
            raise InputError(f"a report block's first line must read '{_MARKER} GENERATOR label=folder ... -->', "
                             f"got {text[i:text.find(chr(10), i)]!r}", page, line)
    pos = 0
    while True:
        m = _BEGIN.search(text, pos)
        if m is None:
            return
        end = text.find(_END, m.end())
        if end < 0:
            line = text.count("\n", 0, m.start()) + 1
            raise InputError(f"a report block is not closed by '{_END}'", page, line)
        yield m, end
        pos = end + len(_END)


def render_page(page) -> str:
    """The page with every report block rewritten from its CSVs (the text outside the blocks unchanged)."""
    page = Path(page)
    if not page.is_file():
        raise InputError("page not found", page)
    text = page.read_text()
    out, pos = [], 0
    for m, end in _blocks(text, page):
        gen = GENERATORS.get(m["gen"])
        line = text.count("\n", 0, m.start()) + 1
        if gen is None:
            raise InputError(f"unknown report generator {m['gen']!r}: expected one of {sorted(GENERATORS)}", page,
                             line)
        sources = {}
        for arg in m["args"].split():
            lab, _, rel = arg.partition("=")
            sources[lab] = page.parent / rel
        if not sources:
            raise InputError("a report block names no input folder (label=folder)", page, line)
        out += [text[pos:m.end()], "\n", gen(sources)]
        pos = end
    out.append(text[pos:])
    return "".join(out)


def check_page(page) -> list[str]:
    """The lines that differ between the page and what its CSVs give (empty: up to date)."""
    import difflib

    page = Path(page)
    now = page.read_text()
    want = render_page(page)
    return [] if now == want else list(difflib.unified_diff(now.splitlines(), want.splitlines(), str(page),
                                                             "from the CSVs", lineterm="", n=0))

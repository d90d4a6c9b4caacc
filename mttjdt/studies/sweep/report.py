"""Tables and plots of a sweep: the summary per level and tracker (mean and spread over seeds), its markdown, the
plot of MOTA / IDF1 / HOTA against the level, and the ranking of factors by their effect (:func:`rank_factors`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["summarize_sweep", "format_sweep_md", "write_sweep_plot", "rank_factors", "collect_sweeps", "PAPER_FIG7",
           "PLOT_METRICS", "RATE_METRICS"]

#: The metrics of the plot, one panel each.
PLOT_METRICS: tuple[str, ...] = ("MOTA", "IDF1", "HOTA")
#: Metrics reported as rates (shown in percent in the markdown).
RATE_METRICS: frozenset[str] = frozenset({"MOTA", "IDF1", "HOTA", "DetA", "AssA", "Rcll", "Prcn"})
_KEYS = ["factor", "level", "level_x", "tracker"]


def summarize_sweep(runs) -> Any:
    """Long table (one row per level x seed x tracker) -> one row per level x tracker: ``n`` seeds, and for every
    metric and characteristic its ``_mean``, ``_std`` (sample std over seeds; NaN with one seed), ``_min`` and
    ``_max``. Level and tracker order are kept as first seen."""
    import pandas as pd

    if len(runs) == 0:
        return pd.DataFrame(columns=_KEYS + ["n"])
    values = [c for c in runs.columns if c not in _KEYS + ["seed"]]
    order = {lv: i for i, lv in enumerate(dict.fromkeys(runs["level"]))}
    tracker_order = {t: i for i, t in enumerate(dict.fromkeys(runs["tracker"]))}
    out = []
    for (fac, level, x, tracker), g in runs.groupby(_KEYS, sort=False):
        row: dict[str, Any] = {"factor": fac, "level": level, "level_x": x, "tracker": tracker, "n": len(g)}
        for c in values:
            v = g[c].astype(float).to_numpy()
            row[f"{c}_mean"] = float(np.mean(v))
            row[f"{c}_std"] = float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")
            row[f"{c}_min"], row[f"{c}_max"] = float(np.min(v)), float(np.max(v))
        out.append(row)
    table = pd.DataFrame(out)
    table["_t"], table["_o"] = table["tracker"].map(tracker_order), table["level"].map(order)
    return table.sort_values(["_t", "_o"], kind="stable").drop(columns=["_t", "_o"]).reset_index(drop=True)


def _cell(row, metric: str) -> str:
    m, s = row[f"{metric}_mean"], row[f"{metric}_std"]
    if metric in RATE_METRICS:
        m, s = 100 * m, 100 * s
        return f"{m:.1f} ± {s:.1f}" if np.isfinite(s) else f"{m:.1f}"
    return f"{m:.0f} ± {s:.0f}" if np.isfinite(s) else f"{m:.0f}"


def format_sweep_md(summary, cfg, fac, weights_name: str, engine_line: str) -> str:
    """The sweep's ``sweep.md``: what was varied and held, then per tracker one row per level (metrics mean ± std
    over seeds, in percent for rates) with the level's measured characteristics."""
    metrics = ("MOTA", "IDF1", "HOTA", "DetA", "AssA", "Rcll", "Prcn", "IDSW")
    lines = [
        f"# Sweep: {fac.name} ({fac.description})",
        "",
        f"Model `{weights_name}`; {engine_line}. {cfg.seeds} scene seed(s) from {cfg.seed} x {cfg.sequences} "
        f"sequence(s) x {cfg.frames} frames at {cfg.width}x{cfg.height} per level; protocol {cfg.protocol}, classes "
        f"{cfg.classes}. Every level has the same seeds and split name, so only `{fac.name}` differs. Mean ± sample "
        "std over seeds; rates in percent.",
        "",
    ]
    chars = [("chr_size", "box area px²", "{:.0f}"), ("chr_density", "objects/frame", "{:.1f}"),
             ("chr_center_move", "centre move px", "{:.2f}"), ("chr_brightness", "brightness", "{:.0f}"),
             ("chr_occluded_share", "occluded", "{:.1%}"), ("chr_camera_shift_px", "camera px/frame", "{:.2f}")]
    for tracker, g in summary.groupby("tracker", sort=False):
        lines += [f"## tracker `{tracker}`", "",
                  "| level | " + " | ".join(metrics) + " | " + " | ".join(c[1] for c in chars) + " |",
                  "|---" * (1 + len(metrics) + len(chars)) + "|"]
        for _, r in g.iterrows():
            cells = [_cell(r, m) for m in metrics]
            cvals = [fmt.format(r[f"{c}_mean"]) if np.isfinite(r[f"{c}_mean"]) else "" for c, _, fmt in chars]
            lines.append(f"| {r['level']} | " + " | ".join(cells) + " | " + " | ".join(cvals) + " |")
        lines.append("")
    return "\n".join(lines)


def write_sweep_plot(summary, fac, path: str | Path) -> Path:
    """MOTA, IDF1 and HOTA (mean, error bar = min..max over seeds) against the level, one line per tracker."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mttjdt.fileio import atomic_write_bytes

    path = Path(path)
    fig, axes = plt.subplots(1, len(PLOT_METRICS), figsize=(4.2 * len(PLOT_METRICS), 3.4), squeeze=False)
    for ax, metric in zip(axes[0], PLOT_METRICS):
        for tracker, g in summary.groupby("tracker", sort=False):
            x = np.arange(len(g)) if fac.categorical else g["level_x"].to_numpy(float)
            mean = 100 * g[f"{metric}_mean"].to_numpy(float)
            lo = mean - 100 * g[f"{metric}_min"].to_numpy(float)
            hi = 100 * g[f"{metric}_max"].to_numpy(float) - mean
            ax.errorbar(x, mean, yerr=[lo, hi], marker="o", capsize=3, label=tracker)
        first = summary[summary["tracker"] == summary["tracker"].iloc[0]]
        if fac.categorical:
            ax.set_xticks(np.arange(len(first)))
            ax.set_xticklabels(first["level"], rotation=30, ha="right")
        ax.set_xlabel(fac.axis)
        ax.set_ylabel(f"{metric} (%)")
        ax.grid(alpha=0.3)
    axes[0][0].legend()
    fig.suptitle(f"one factor at a time: {fac.name} (mean; bars: min-max over seeds)")
    fig.tight_layout()
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, buf.getvalue())
    return path


def rank_factors(summaries, tracker: str = "mttjdt", metrics: tuple[str, ...] = ("MOTA", "IDF1")):
    """Rank factors by effect: for each factor's summary (as :func:`summarize_sweep` returns), the range
    (max - min over its levels) of each metric's mean for ``tracker``, the levels where it is best and worst, and the
    largest seed std among its levels (an effect below ~2x that is within the scene-to-scene spread). Sorted by the
    MOTA range, largest first."""
    import pandas as pd

    rows = []
    for s in summaries:
        g = s[s["tracker"] == tracker]
        if len(g) == 0:
            continue
        row: dict[str, Any] = {"factor": g["factor"].iloc[0], "levels": len(g)}
        for m in metrics:
            mean = g[f"{m}_mean"].to_numpy(float)
            row[f"{m}_range"] = float(np.nanmax(mean) - np.nanmin(mean))
            row[f"{m}_best"] = str(g["level"].iloc[int(np.nanargmax(mean))])
            row[f"{m}_worst"] = str(g["level"].iloc[int(np.nanargmin(mean))])
            row[f"{m}_max_std"] = float(np.nanmax(g[f"{m}_std"].to_numpy(float))) if g[f"{m}_std"].notna().any() \
                else float("nan")
        rows.append(row)
    table = pd.DataFrame(rows)
    if len(table):
        table = table.sort_values(f"{metrics[0]}_range", ascending=False).reset_index(drop=True)
    return table


#: The paper's Section V-A / Fig. 7 reading of each factor, for the ranking page (its words summarised; real
#: VisDrone2019 test-dev, 17 sequences, correlations across confounded sequences, not one factor at a time).
PAPER_FIG7: dict[str, str] = {
    "size": "small objects considerably decrease MOTA and IDF1 (Fig. 7a); size has a significant impact (Fig. 8)",
    "density": "high density considerably decreases MOTA and IDF1 (Fig. 7a)",
    "light": "very dark (night) or extremely bright scenes decrease tracking performance; light intensity has a "
             "significant impact (Fig. 8)",
    "camera": "high center_move (object movement in the image, camera motion included) considerably decreases MOTA "
              "and IDF1 (Fig. 7a)",
    "occlusion": "occlusion is measured (Table 3) but not discussed as a main factor; SCDB leaves it out",
    "stride": "not studied (all sequences at their native frame rate); a lower frame rate raises center_move",
}


def collect_sweeps(sweep_dirs, out_dir, tracker: str = "mttjdt"):
    """Gather finished sweeps (folders written by :func:`~mttjdt.studies.sweep.run.run_sweep`) into ``out_dir``:
    ``sweeps.csv`` (every factor's long table, one CSV), ``summary.csv``, ``ranking.csv`` / ``ranking.md``
    (:func:`rank_factors` for ``tracker``, by range alone, beside the paper's reading of each factor), ``tests.csv``
    and ``confounds.csv`` (:mod:`mttjdt.studies.sweep.stats`: which factors change the metric beyond the spread,
    Holm-corrected, and which levels change more than their factor) and ``plots/<factor>.png``.
    Returns the ranking."""
    import shutil

    import pandas as pd

    from mttjdt.errors import InputError
    from mttjdt.fileio import atomic_write, atomic_write_text

    out = Path(out_dir)
    runs, summaries = [], []
    for d in map(Path, sweep_dirs):
        if not (d / "sweep.csv").is_file():
            raise InputError("not a finished sweep (no sweep.csv)", d)
        r = pd.read_csv(d / "sweep.csv", dtype={"level": str})
        runs.append(r)
        summaries.append(summarize_sweep(r))
        for png in (d / "plots").glob("*.png"):
            (out / "plots").mkdir(parents=True, exist_ok=True)
            shutil.copyfile(png, out / "plots" / png.name)
    if not runs:
        raise InputError("no sweep folders given")
    out.mkdir(parents=True, exist_ok=True)
    all_runs, all_summary = pd.concat(runs, ignore_index=True), pd.concat(summaries, ignore_index=True)
    ranking = rank_factors(summaries, tracker=tracker)
    from mttjdt.studies.sweep.stats import confounds, level_tests

    for name, df in (("sweeps.csv", all_runs), ("summary.csv", all_summary), ("ranking.csv", ranking),
                     ("tests.csv", level_tests(all_runs)), ("confounds.csv", confounds(all_runs))):
        with atomic_write(out / name) as fh:
            df.to_csv(fh, index=False, float_format="%.6g")
    lines = ["| rank | factor | MOTA range (pp) | best → worst level | IDF1 range (pp) | best → worst level | "
             "largest seed std MOTA / IDF1 (pp) | the paper (Section V-A, Fig. 7) |", "|---" * 8 + "|"]
    for i, r in ranking.iterrows():
        lines.append(f"| {i + 1} | {r['factor']} | {100 * r['MOTA_range']:.1f} | {r['MOTA_best']} → {r['MOTA_worst']} | "
                     f"{100 * r['IDF1_range']:.1f} | {r['IDF1_best']} → {r['IDF1_worst']} | "
                     f"{100 * r['MOTA_max_std']:.1f} / {100 * r['IDF1_max_std']:.1f} | "
                     f"{PAPER_FIG7.get(r['factor'], '')} |")
    atomic_write_text(out / "ranking.md", "\n".join(lines) + "\n")
    return ranking

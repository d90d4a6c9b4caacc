"""The ablation's PNG plots: one per metric over the configurations, one for the tracker-level ablation."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd

from mttjdt.studies.ablate.tables import METRICS, arrow
from mttjdt.studies.paper_tables import RATE_METRICS, paper_table2
from mttjdt.fileio import atomic_write

__all__ = ["write_plots", "write_tracker_plot"]


def write_plots(table: pd.DataFrame, folder: Path, runs: pd.DataFrame | None = None,
                metrics: Sequence[str] = METRICS) -> list[Path]:
    """One PNG per metric: a bar per configuration (mean, std error bar, each run as a dot); for rates the
    paper's Table 2 value is drawn as a hollow marker labelled as the paper's."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    paper = paper_table2()
    written = []
    names = list(table.index)
    x = np.arange(len(names))
    for m in metrics:
        if m not in table:
            continue
        fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(names) + 1.5), 3.6))
        mean = table[m].to_numpy(dtype=float)
        std = table.get(f"{m}_std", pd.Series(np.nan, index=table.index)).to_numpy(dtype=float)
        ax.bar(x, np.nan_to_num(mean), yerr=np.where(np.isfinite(std), std, 0.0) if np.isfinite(std).any() else None,
               capsize=4, color="#4c72b0",
               label="this run" if (runs is None or table["repeats"].max() <= 1) else "this run (mean ± std)")
        if runs is not None and m in runs and table["repeats"].max() > 1:
            scale = 100.0 if m in RATE_METRICS else 1.0
            for i, name in enumerate(names):
                v = runs.loc[runs["config"] == name, m].to_numpy(dtype=float) * scale
                ax.plot(np.full(len(v), i), v, "k.", ms=4)
        if m in RATE_METRICS and m in paper:
            pv = [paper[m].get(n, np.nan) for n in names]
            if np.isfinite(pv).any():
                ax.plot(x, pv, "o", mfc="none", mec="#dd8452", ms=9, mew=2,
                        label="paper, VisDrone2019 val (not ours)")
        ax.set_xticks(x, names, rotation=20, ha="right")
        ax.set_ylabel(f"{m} (%)" if m in RATE_METRICS else m)
        ax.set_title(f"{m} {arrow(m)} per configuration")
        ax.legend(fontsize=7, loc="best")
        fig.tight_layout()
        path = folder / f"{m}.png"
        with atomic_write(path, "wb") as fh:
            fig.savefig(fh, format="png", dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def write_tracker_plot(table: pd.DataFrame, path: Path, metrics: Sequence[str] = ("MOTA", "IDF1", "IDSW")) -> Path:
    """One PNG with a horizontal bar per tracker variant for each of ``metrics`` (std as error bars)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = list(table.index)
    y = np.arange(len(names))
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.2 * len(metrics) + 2.5, 0.32 * len(names) + 1.4),
                             sharey=True)
    for ax, m in zip(np.atleast_1d(axes), metrics):
        std = table.get(f"{m}_std", pd.Series(np.nan, index=table.index)).to_numpy(dtype=float)
        ax.barh(y, np.nan_to_num(table[m].to_numpy(dtype=float)),
                xerr=np.where(np.isfinite(std), std, 0.0) if np.isfinite(std).any() else None,
                color="#55a868", capsize=2)
        ax.set_title(f"{m} {arrow(m)}" + (" (%)" if m in RATE_METRICS else ""), fontsize=9)
        ax.tick_params(labelsize=7)
    axes[0].set_yticks(y, names)
    axes[0].invert_yaxis()
    fig.suptitle("Tracker-level ablation at fixed detections", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
    return path

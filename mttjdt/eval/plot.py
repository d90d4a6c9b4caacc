"""The per-class bars of ``mttjdt eval --plot FILE.png``: MOTA and IDF1 of every scored class side by side, with the
overall values as lines, so a reader sees at once which classes carry or sink the totals. matplotlib (the
``[plots]`` extra), imported on call; the figure is written atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["per_class_bars"]


def per_class_bars(per_class: dict[str, dict], overall: dict, path: str | Path, title: str = "") -> Path:
    """Write ``path`` (PNG): one group of bars per class (``per_class``: class name -> metrics with ``MOTA``,
    ``IDF1`` as fractions and ``GT`` counts), MOTA and IDF1 in percent, the overall values dashed. Returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mttjdt.fileio import atomic_write

    names = list(per_class)
    mota = np.array([100.0 * float(per_class[n].get("MOTA", np.nan)) for n in names])
    idf1 = np.array([100.0 * float(per_class[n].get("IDF1", np.nan)) for n in names])
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.75 * len(names) + 2), 4.2), dpi=110)
    ax.bar(x - 0.2, mota, 0.4, label="MOTA", color="#3b6fb6")
    ax.bar(x + 0.2, idf1, 0.4, label="IDF1", color="#e08a2c")
    for v, c in ((overall.get("MOTA"), "#3b6fb6"), (overall.get("IDF1"), "#e08a2c")):
        if v is not None and np.isfinite(v):
            ax.axhline(100.0 * float(v), color=c, ls="--", lw=1)
    gt = [per_class[n].get("GT") for n in names]
    labels = [f"{n}\n({int(g)} GT)" if g is not None and np.isfinite(g) else n for n, g in zip(names, gt)]
    ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("%")
    ax.axhline(0, color="black", lw=0.6)
    ax.set_title(title or "per class (dashed: all classes)", fontsize=10)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    path = Path(path)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png")
    plt.close(fig)
    return path

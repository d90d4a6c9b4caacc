"""The learning-per-CPU-second study table (docs/model-study.md) from the runs' scores.json files.

    python scripts/study_table.py runs/study

Expects RUNS/<variant>/seed<k>/eval_model_raw/scores.json (raw weights) and eval_model/scores.json (EMA weights).
Rows: each variant's raw weights, + EMA, + EMA + per-class thresholds (F1 and MOTA objectives); mean ± spread (half the range over the
seeds, i.e. the distance from the mean to either run with two seeds) and the steps reached.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

CLASSES = ("pedestrian", "people", "bicycle", "car", "van", "truck", "tricycle", "awning-tricycle", "bus", "motor")


def row_values(scores: dict, thresholds: str) -> dict:
    det = scores["detection"]
    trk = scores[{"": "tracking", "f1": "tracking_with_thresholds", "mota": "tracking_with_thresholds_mota"}[thresholds]]
    ap = det["ap50_per_class"]
    out = {"steps": scores["step"], "mAP50": det["ap50"], "AP50 agnostic": det["ap50_agnostic"],
           "MOTA": 100 * trk["MOTA"], "IDF1": 100 * trk["IDF1"], "HOTA": 100 * trk["HOTA"],
           "Rcll": 100 * trk["Rcll"], "Prcn": 100 * trk["Prcn"], "FP": trk["FP"]}
    for i, name in enumerate(CLASSES, start=1):
        out[f"AP50 {name}"] = float(ap.get(str(i), ap.get(i, 0.0)))
    return out


def fmt(vals, key):
    v = np.asarray(vals, dtype=float)
    m, spread = v.mean(), (v.max() - v.min()) / 2 if len(v) > 1 else float("nan")
    if key in ("steps", "FP"):
        return f"{m:,.0f}" if len(v) < 2 or spread == 0 else f"{m:,.0f} ± {spread:,.0f}"
    digits = 3 if key.startswith(("mAP", "AP")) else 1
    return f"{m:.{digits}f} ± {spread:.{digits}f}" if len(v) > 1 else f"{m:.{digits}f}"


def main(root: Path) -> int:
    rows = []
    for variant in sorted(p for p in root.iterdir() if p.is_dir()):
        for label, model, thr in (("raw weights", "model_raw", ""), ("EMA", "model", ""),
                                  ("EMA + per-class thresholds (F1)", "model", "f1"),
                                  ("EMA + per-class thresholds (MOTA)", "model", "mota")):
            runs = [json.loads(p.read_text()) for p in sorted(variant.glob(f"seed*/eval_{model}/scores.json"))]
            if runs:
                vals = [row_values(r, thr) for r in runs]
                rows.append((f"{variant.name}: {label}", len(runs), {k: [v[k] for v in vals] for k in vals[0]}))
    main_cols = ["steps", "mAP50", "AP50 agnostic", "AP50 car", "AP50 pedestrian", "MOTA", "IDF1", "HOTA", "Rcll",
                 "Prcn", "FP"]
    lines = ["| variant | seeds | " + " | ".join(main_cols) + " |", "|" + "---|" * (len(main_cols) + 2)]
    for name, n, vals in rows:
        lines.append(f"| {name} | {n} | " + " | ".join(fmt(vals[k], k) for k in main_cols) + " |")
    cls_cols = [f"AP50 {c}" for c in CLASSES]
    lines += ["", "| variant | " + " | ".join(c.replace("AP50 ", "") for c in cls_cols) + " |",
              "|" + "---|" * (len(cls_cols) + 1)]
    for name, n, vals in rows:
        lines.append(f"| {name} | " + " | ".join(fmt(vals[k], k) for k in cls_cols) + " |")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/study")))

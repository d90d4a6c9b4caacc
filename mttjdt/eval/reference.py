"""Optional references for tests and the benchmark: TrackEval's MOTChallenge evaluation of a folder.

``trackeval`` is not a dependency (``pip install --no-deps trackeval``); it is imported only here, on call.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

__all__ = ["trackeval_mot"]


def trackeval_mot(gt_folder: str | Path, tracker_folder: str | Path, seq_lengths: dict[str, int],
                  benchmark: str = "MOT15", metrics=("HOTA", "CLEAR", "Identity")) -> dict:
    """Run TrackEval's ``MotChallenge2DBox`` on ``<gt_folder>/<seq>/gt/gt.txt`` and ``<tracker_folder>/<seq>.txt``.

    Returns ``{seq or "COMBINED_SEQ": {"HOTA": .., "DetA": .., "AssA": .., "LocA": .., "MOTA": .., "IDF1": ..}}``
    (means over TrackEval's alphas, fractions).
    """
    import numpy as np

    with contextlib.redirect_stdout(io.StringIO()):  # it prints about optional sub-packages it cannot import
        import trackeval

    tracker_folder = Path(tracker_folder)
    eval_cfg = trackeval.Evaluator.get_default_eval_config()
    eval_cfg.update({"USE_PARALLEL": False, "PRINT_RESULTS": False, "PRINT_CONFIG": False,
                     "TIME_PROGRESS": False, "OUTPUT_SUMMARY": False, "OUTPUT_DETAILED": False,
                     "PLOT_CURVES": False, "DISPLAY_LESS_PROGRESS": True, "OUTPUT_EMPTY_CLASSES": False})
    ds_cfg = trackeval.datasets.MotChallenge2DBox.get_default_dataset_config()
    ds_cfg.update({"GT_FOLDER": str(gt_folder), "TRACKERS_FOLDER": str(tracker_folder.parent),
                   "TRACKERS_TO_EVAL": [tracker_folder.name], "TRACKER_SUB_FOLDER": "", "BENCHMARK": benchmark,
                   "SKIP_SPLIT_FOL": True, "SEQ_INFO": dict(seq_lengths), "PRINT_CONFIG": False,
                   "GT_LOC_FORMAT": "{gt_folder}/{seq}/gt/gt.txt", "OUTPUT_FOLDER": None})
    evaluator = trackeval.Evaluator(eval_cfg)
    names = {"HOTA": trackeval.metrics.HOTA, "CLEAR": trackeval.metrics.CLEAR, "Identity": trackeval.metrics.Identity}
    mets = [names[m]({"PRINT_CONFIG": False, "THRESHOLD": 0.5}) if m != "HOTA" else names[m]() for m in metrics]
    with contextlib.redirect_stdout(io.StringIO()):
        res, _ = evaluator.evaluate([trackeval.datasets.MotChallenge2DBox(ds_cfg)], mets)
    per = res["MotChallenge2DBox"][tracker_folder.name]
    out = {}
    for seq, by_cls in per.items():
        r = by_cls["pedestrian"]
        d = {}
        if "HOTA" in r:
            for k in ("HOTA", "DetA", "AssA", "LocA"):
                d[k] = float(np.mean(r["HOTA"][k]))
        if "CLEAR" in r:
            d["MOTA"] = float(r["CLEAR"]["MOTA"])
        if "Identity" in r:
            d["IDF1"] = float(r["Identity"]["IDF1"])
        out[seq] = d
    return out

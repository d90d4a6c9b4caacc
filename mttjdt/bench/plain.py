"""ChainingX on plain detections, as any other detector gives them: ``mttjdt bench tracker --camera-motion DIR --plain``.

The sequences of :mod:`mttjdt.bench.camera` (one per real UAV camera-motion file, per scene seed) are tracked by
ChainingX four ways on the same detections:

``chain``     with the detections' paired boxes (the joint detector's output; the chain reads the motion);
``boxes``     the paired boxes dropped, the camera motion estimated from the boxes alone (``detection_motion``,
              :mod:`mttjdt.tracking.box_motion`) -- what a user of another detector gets by default;
``none``      the paired boxes dropped and no estimate: no compensation at all;
``true``      the paired boxes dropped, the true camera motion given.

Each ``boxes`` run also measures its estimate against the true motion: per frame, the distance between where the
estimate and the truth put the image centre (``est_err_median_px``, ``est_err_p95_px``) and the share of frames with
no estimate (``est_missing``). The rows have the peers benchmark's layout (``seed, sequence, frames, tracker, family,
cmc, IDF1, HOTA, AssA, MOTA, IDSW, ms_per_frame``), so :func:`plain_summary` sets them beside the peers' rows of
``bench tracker --peers`` (the committed ``docs/peers/camera_motion_rows.csv``): the peers never use paired boxes,
so their rows are on exactly these detections.

numpy, motmetrics and the evaluator; no torch.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

__all__ = ["PLAIN_MODES", "plain_rows", "plain_summary"]

#: The ChainingX runs of the benchmark: mode -> (tracker name, whether paired boxes are used, camera motion).
PLAIN_MODES: dict[str, tuple[str, bool, str]] = {
    "chain": ("mttjdt/ChainingX", True, "chain"),
    "boxes": ("mttjdt/ChainingX-plain", False, "boxes"),
    "none": ("mttjdt/ChainingX-plain", False, "none"),
    "true": ("mttjdt/ChainingX-plain+truecmc", False, "true"),
}


def _run(seq, cfg, use_pairs: bool, affines, true_affines=None):
    """Track ``seq``; ``(result rows (R, 10), update times (s), estimate errors (px) or None)``."""
    from mttjdt.tracking.chainingx import ChainingXTracker

    tr = ChainingXTracker(cfg, frame_rate=30, record_events=False)
    out, times, errs = [], [], []
    centre = np.array([seq.width / 2.0, seq.height / 2.0])
    for t, f in enumerate(seq.frames, start=1):
        t0 = time.perf_counter()
        o = tr.update(f.boxes_xyxy, f.scores, f.classes, f.prev_boxes_xyxy if use_pairs else None,
                      camera_affine=None if affines is None else affines[t - 1])
        times.append(time.perf_counter() - t0)
        if true_affines is not None and t > 1:
            est, true = tr.last_camera_motion, true_affines[t - 1]
            errs.append(np.nan if est is None else float(np.hypot(*(
                (est[:, :2] @ centre + est[:, 2]) - (true[:, :2] @ centre + true[:, 2])))))
        b = o.boxes_xyxy
        out.append(np.column_stack([np.full(len(o), t), o.ids, b[:, :2], b[:, 2:] - b[:, :2], o.scores,
                                    np.maximum(o.classes, 1), -np.ones((len(o), 2))]))
    res = np.concatenate(out) if out else np.zeros((0, 10))
    return res, times, (np.array(errs) if true_affines is not None else None)


def plain_rows(gmc_dir: str | Path, scene_seeds=(0, 1), names: list[str] | None = None, ours=None, cfg=None,
               modes=tuple(PLAIN_MODES), progress=None) -> list[dict]:
    """One row per (scene seed, sequence, mode of :data:`PLAIN_MODES`); ``ours``: the tracker settings (default
    the ``mttjdt`` preset; ``none`` turns its ``detection_motion`` off)."""
    from mttjdt.bench.camera import CameraBenchConfig, camera_files, gt_rows, make_sequence
    from mttjdt.bench.peers import score_rows
    from mttjdt.data.camera_motion import read_gmc_file
    from mttjdt.tracking.config import preset

    ours = ours if ours is not None else preset("mttjdt")
    cfg = cfg or CameraBenchConfig()
    rows = []
    for seed in scene_seeds:
        c = dataclasses.replace(cfg, seed=int(seed))
        for f in camera_files(gmc_dir, names):
            name = f.name[4:-4]
            affines = read_gmc_file(f)
            seq = make_sequence(name, affines, c)
            gt = gt_rows(seq)
            for mode in modes:
                tracker, pairs, cmc = PLAIN_MODES[mode]
                tcfg = dataclasses.replace(ours, detection_motion=False) if mode == "none" else ours
                res, times, errs = _run(seq, tcfg, pairs, affines if mode == "true" else None,
                                        affines if mode == "boxes" else None)
                row = {"seed": int(seed), "sequence": name, "frames": len(seq), "tracker": tracker,
                       "family": tracker.split("+")[0], "cmc": cmc, **score_rows(gt, res),
                       "ms_per_frame": 1e3 * float(np.median(times)) if times else 0.0}
                if errs is not None:
                    ok = errs[np.isfinite(errs)]
                    row.update(est_err_median_px=float(np.median(ok)) if len(ok) else float("nan"),
                               est_err_p95_px=float(np.percentile(ok, 95)) if len(ok) else float("nan"),
                               est_missing=float(np.mean(~np.isfinite(errs))) if len(errs) else 0.0)
                rows.append(row)
                if progress is not None:
                    progress(row)
    return rows


def plain_summary(ours_rows, peer_rows=None):
    """Per (seed, sequence): ChainingX from plain boxes (``boxes``) beside its other modes, the true-motion BoT-SORT
    of the peers' rows (:data:`~mttjdt.bench.peers.ORACLE_FAMILIES`: best grid point and library, as
    :func:`~mttjdt.bench.peers.summarize` picks it) and the best peer; ``gain_vs_oracle`` = boxes - oracle IDF1. A
    pandas DataFrame; the oracle columns are NaN without ``peer_rows``."""
    import pandas as pd

    from mttjdt.bench.peers import ORACLE_FAMILIES

    ours = pd.DataFrame(ours_rows)
    peers = None
    if peer_rows is not None:
        peers = pd.DataFrame(peer_rows)
        peers = peers[~peers["tracker"].str.startswith("mttjdt/")]
        if "error" in peers:
            peers = peers[~peers["error"].apply(lambda e: isinstance(e, str))]
    out = []
    for (seed, seq), g in ours.groupby(["seed", "sequence"], sort=False):
        by = {r["cmc"]: r for _, r in g.iterrows()}
        b = by["boxes"]
        row = {"seed": int(seed), "sequence": seq, "frames": int(b["frames"]),
               "chainingx_plain_IDF1": b["IDF1"], "chainingx_plain_MOTA": b["MOTA"],
               "chainingx_plain_nocmc_IDF1": by["none"]["IDF1"] if "none" in by else np.nan,
               "chainingx_plain_truecmc_IDF1": by["true"]["IDF1"] if "true" in by else np.nan,
               "chainingx_paired_IDF1": by["chain"]["IDF1"] if "chain" in by else np.nan,
               "est_err_median_px": b.get("est_err_median_px", np.nan), "est_err_p95_px": b.get("est_err_p95_px",
                                                                                                   np.nan),
               "est_missing": b.get("est_missing", np.nan), "ms_per_frame": b["ms_per_frame"]}
        orc_name, orc, best_name, best = "", np.nan, "", np.nan
        if peers is not None:
            p = peers[(peers["seed"] == seed) & (peers["sequence"] == seq)]
            o = p[p["family"].isin(ORACLE_FAMILIES)]
            if len(o):
                k = o["IDF1"].idxmax()
                orc_name, orc = o.loc[k, "tracker"], float(o.loc[k, "IDF1"])
            if len(p):
                k = p["IDF1"].idxmax()
                best_name, best = p.loc[k, "tracker"], float(p.loc[k, "IDF1"])
        row.update(oracle=orc_name, oracle_IDF1=orc, gain_vs_oracle=b["IDF1"] - orc, best_peer=best_name,
                   best_peer_IDF1=best, gain_vs_best_peer=b["IDF1"] - best)
        out.append(row)
    return pd.DataFrame(out)

"""Evaluate one trained model for the learning-per-CPU-second study (docs/model-study.md).

    python scripts/study_eval.py --weights RUN/model.pt --val data/demo/val --tune data/tune --out OUT [--threads 1]
        [--input-scale S]

Runs the network over the held-out split (``--val``) frame by frame (torch, precision auto, detection caches kept; a
second run reuses them), re-tracks the cached detections with the current ``mttjdt`` tracker preset, scores it under the
official VisDrone protocol (all 10 classes), computes per-class AP50 / mAP50 from the same detections (every
frame pair), then chooses per-class thresholds on ``--tune`` (a validation split made from other seeds, never the
reported one) with each objective ("f1", the default, and "mota"), re-tracks the cached held-out detections with
them and scores again. Finished tracking is reused (rerun to re-score). Writes OUT/scores.json (with the
validation split's own detection scores under ``tune_detection``: what an input scale may be chosen on).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

KEYS = ("MOTA", "IDF1", "HOTA", "Rcll", "Prcn", "FP", "FN", "IDSW", "MT", "ML")


def track_split(model, model_cfg, split_dir: Path, out_dir: Path, post_cfg, threads: int) -> None:
    """Run the network over the split once (detection caches in ``out_dir``); skipped when every sequence's
    cache is there, so re-scoring with another tracker costs no network pass."""
    from mttjdt.data.visdrone import open_split

    if all((out_dir / f"{s.name}.dets.npz").is_file() for s in open_split(split_dir).sequences):
        return
    from mttjdt.infer.stream import OnlineTracker, TorchBackend, config_fingerprint, track_sources
    from mttjdt.infer.sources import from_sequence
    from mttjdt.tracking import preset

    backend = TorchBackend(model, model_cfg, precision="auto", threads=threads)
    tracker_cfg = preset("mttjdt")
    online = OnlineTracker(backend, post_cfg, tracker_cfg)
    fp = config_fingerprint(model_cfg, post_cfg, tracker_cfg, extra={"precision": backend.choice.precision})
    track_sources([from_sequence(s) for s in open_split(split_dir).sequences], online, out_dir, fp, progress=False)


def retrack_with_thresholds(val_dir: Path, det_dir: Path, out_dir: Path, thresholds) -> None:
    import numpy as np

    from mttjdt.data.visdrone import open_split, write_results
    from mttjdt.infer.stream import CachedDetections, load_detection_cache, retrack_cache
    from mttjdt.tracking import preset

    thr = np.asarray(thresholds, dtype=float)
    out_dir.mkdir(parents=True, exist_ok=True)
    for seq in open_split(val_dir).sequences:
        cache = []
        for t, d in load_detection_cache(det_dir / f"{seq.name}.dets.npz"):
            keep = d.scores >= thr[d.classes - 1]
            cache.append((t, CachedDetections(d.boxes_xyxy[keep], d.scores[keep], d.classes[keep], d.id_scores[keep])))
        rows, _ = retrack_cache(cache, preset("mttjdt"))
        write_results(out_dir / f"{seq.name}.txt", rows[:, 0], rows[:, 1], rows[:, 2:6], rows[:, 6], rows[:, 7])


def overall(val_dir: Path, res_dir: Path) -> dict:
    from mttjdt.eval import evaluate

    o = evaluate(val_dir, res_dir, protocol="visdrone", classes="all").overall
    return {k: float(o[k]) for k in KEYS}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", required=True)
    ap.add_argument("--val", required=True, type=Path)
    ap.add_argument("--tune", required=True, type=Path)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--input-scale", type=float, default=None,
                    help="run the network at this ModelConfig.input_scale (default: the checkpoint's)")
    args = ap.parse_args()

    from mttjdt.train.detection_eval import match_cached_detections, summarize_matches
    from mttjdt.train.thresholds import ThresholdConfig, choose_class_thresholds
    from mttjdt.fileio import atomic_write_text
    from mttjdt.model import load_checkpoint, postprocess_config_for

    t0 = time.perf_counter()
    model, model_cfg, extra = load_checkpoint(args.weights)
    if args.input_scale is not None:
        model_cfg = dataclasses.replace(model_cfg, input_scale=args.input_scale)
    post = dataclasses.replace(postprocess_config_for(model_cfg), class_score_thresholds=())
    track_split(model, model_cfg, args.val, args.out / "val", post, args.threads)
    track_split(model, model_cfg, args.tune, args.out / "tune", post, args.threads)
    det = summarize_matches(match_cached_detections(args.val, args.out / "val"))
    # every score below re-tracks the cached detections with the current tracker preset (rows stay comparable)
    retrack_with_thresholds(args.val, args.out / "val", args.out / "val_plain", [0.0] * model_cfg.num_classes)
    plain = overall(args.val, args.out / "val_plain")
    tune_matches = match_cached_detections(args.tune, args.out / "tune")
    tune_det = summarize_matches(tune_matches)  # what a choice of input scale may look at (never ``det``)
    by_objective = {}
    for objective in ("f1", "mota"):
        thresholds, report = choose_class_thresholds(tune_matches, model_cfg.num_classes,
                                                     ThresholdConfig(objective=objective))
        retrack_with_thresholds(args.val, args.out / "val", args.out / f"val_thr_{objective}", thresholds)
        by_objective[objective] = (list(thresholds), report, overall(args.val, args.out / f"val_thr_{objective}"))
    thresholds, report, tuned = by_objective["f1"]
    scores = {"weights": str(args.weights), "step": extra.get("step"), "ema": extra.get("ema", False),
              "input_scale": model_cfg.input_scale,
              "detection": det, "tune_detection": tune_det, "tracking": plain, "thresholds": thresholds, "threshold_report": report,
              "tracking_with_thresholds": tuned,
              "thresholds_mota": by_objective["mota"][0], "tracking_with_thresholds_mota": by_objective["mota"][2],
              "eval_s": round(time.perf_counter() - t0, 1)}
    atomic_write_text(args.out / "scores.json", json.dumps(scores, indent=2, default=float) + "\n")
    print(json.dumps({"mAP50": det["ap50"], "MOTA": plain["MOTA"], "IDF1": plain["IDF1"],
                      "MOTA_thr": tuned["MOTA"], "IDF1_thr": tuned["IDF1"]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

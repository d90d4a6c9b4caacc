"""ChainingX ablation on synthetic UAV-like sequences: plain ByteTrack vs chaining only vs the combinations.

Not a test (pytest does not collect it): a script for the closing note. Run from the repository root:

    .venv/bin/python tests/tracking/compare_chain_modes.py [--seeds 6] [--frames 150] [--objects 40]

Every variant tracks the same detections. Ground truth: the visible objects of each frame. Metrics with
motmetrics (MOTA, IDF1, ID switches), fed with our own IoU distances (motmetrics' iou_matrix is broken on numpy 2):
a ground-truth box and a track box can match when IoU >= 0.5.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from mttjdt.geometry import iou_matrix
from mttjdt.tracking import ChainingXTracker, preset
from mttjdt.data.synth_detections import synth_sequence


def variants():
    mt = preset("mttjdt", track_buffer=10, chain_mode="max")  # the paper's thresholds and buffer
    return [
        ("ByteTrack preset (reference thresholds)", preset("bytetrack"), False, False),
        ("mttjdt thresholds, chain_mode=none (plain ByteTrack)", dataclasses.replace(mt, chain_mode="none"), False, False),
        ("chaining only, CTracker-like (no low stage, no buffer)",
         dataclasses.replace(mt, chain_mode="chain_only", low_score_thresh=mt.high_score_thresh, track_buffer=0),
         True, False),
        ("chain_mode=chain_only (in the byte association)", dataclasses.replace(mt, chain_mode="chain_only"), True, False),
        ("chain_mode=max", dataclasses.replace(mt, chain_mode="max"), True, False),
        ("chain_mode=mean", dataclasses.replace(mt, chain_mode="mean"), True, False),
        ("chain_mode=product", dataclasses.replace(mt, chain_mode="product"), True, False),
        ("chain_mode=weighted, w=0.7", dataclasses.replace(mt, chain_mode="weighted", chain_weight=0.7), True, False),
        ("chain_mode=none + camera-motion compensation", dataclasses.replace(mt, chain_mode="none"), False, True),
        ("chain_mode=max + camera-motion compensation", dataclasses.replace(mt, chain_mode="max"), True, True),
        ("chain_mode=motion (motion read off the chain)", dataclasses.replace(mt, chain_mode="motion"), True, False),
        ("mttjdt preset (motion, buffer 30)", preset("mttjdt"), True, False),
    ]


def evaluate(seqs, cfg, use_pairs, use_cmc):
    import motmetrics as mm

    accs = []
    t_total, n_frames = 0.0, 0
    for seq in seqs:
        acc = mm.MOTAccumulator(auto_id=True)
        tr = ChainingXTracker(cfg, frame_rate=30)
        for f in seq.frames:
            t0 = time.perf_counter()
            out = tr.update(f.boxes_xyxy, f.scores, f.classes, f.prev_boxes_xyxy if use_pairs else None,
                            camera_affine=f.camera_affine if use_cmc else None)
            t_total += time.perf_counter() - t0
            n_frames += 1
            g = f.gt_boxes_xyxy
            inside = f.gt_visible & (g[:, 2] > 0) & (g[:, 0] < seq.width) & (g[:, 3] > 0) & (g[:, 1] < seq.height)
            gt_ids, gt_boxes = f.gt_ids[inside], g[inside]
            iou = iou_matrix(gt_boxes, out.boxes_xyxy)  # (G, K)
            dist = np.where(iou >= 0.5, 1.0 - iou, np.nan)
            acc.update(gt_ids.tolist(), out.ids.tolist(), dist)
        accs.append(acc)
    mh = mm.metrics.create()
    summary = mh.compute_many(accs, metrics=["mota", "idf1", "num_switches", "mostly_tracked", "num_false_positives",
                                             "num_misses"], generate_overall=True)
    row = summary.loc["OVERALL"]
    return row, 1e3 * t_total / max(n_frames, 1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--objects", type=int, default=40)
    ap.add_argument("--pair-noise", type=float, default=0.06, help="paired-box corner noise, relative to size")
    args = ap.parse_args()
    seqs = [synth_sequence(num_frames=args.frames, num_objects=args.objects, seed=100 + s, size_range=(12.0, 40.0),
                           speed=2.5, p_low=0.15, crossing_pairs=6, p_camera_jerk=0.03, camera_jerk=30.0,
                           camera_jitter=1.0, pair_noise=args.pair_noise, box_noise=0.04, fp_per_frame=2.0)
            for s in range(args.seeds)]
    n_det = sum(s.num_detections for s in seqs)
    print(f"{args.seeds} synthetic sequences x {args.frames} frames, {args.objects} objects alive, 6 crossing pairs "
          f"each, camera jerks of 30 px (p=0.03/frame), paired-box noise {args.pair_noise}; {n_det} detections")
    print(f"| {'variant':<56} | {'MOTA':>6} | {'IDF1':>6} | {'IDSW':>5} | {'MT':>4} | {'FP':>5} | {'FN':>6} | ms/frame |")
    print(f"|{'-' * 58}|{'-' * 8}|{'-' * 8}|{'-' * 7}|{'-' * 6}|{'-' * 7}|{'-' * 8}|{'-' * 10}|")
    for name, cfg, pairs, cmc in variants():
        r, ms = evaluate(seqs, cfg, pairs, cmc)
        print(f"| {name:<56} | {100 * r['mota']:6.1f} | {100 * r['idf1']:6.1f} | {int(r['num_switches']):5d} | "
              f"{int(r['mostly_tracked']):4d} | {int(r['num_false_positives']):5d} | {int(r['num_misses']):6d} | "
              f"{ms:8.2f} |", flush=True)


if __name__ == "__main__":
    main()

"""Why ChainingX loses to the true-motion BoT-SORT where it does (issue 24, deliverable 2): ChainingX given the
true camera motion, with and without its own chain correction on top, on the camera-motion benchmark.

    python scripts/peers_loss_probe.py --sequences uav0000370_00001_v,uav0000120_04775_v,uav0000249_00001_v \
        --seeds 0,1 --out docs/peers/loss_probe.md

Rows per (sequence, seed): IDF1 / MOTA of the ``mttjdt`` preset as shipped (the chain reads the camera motion off
the paired boxes and corrects the Kalman predictions: ``chain_mode="motion"``), of the same tracker given the true
camera motion and no chain correction (``chain_mode="none"``: a BoT-SORT-like use of a perfect motion), and given
the true motion with the chain correction applied on top; plus the median error (px, image centre) of the camera
motion the chain reads (``FrameTracks.camera_affine``) against the true one.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from mttjdt.bench.camera import CameraBenchConfig, gt_rows, make_sequence
from mttjdt.bench.peers import score_rows
from mttjdt.data.camera_motion import read_gmc_file
from mttjdt.fileio import atomic_write_text
from mttjdt.tracking import ChainingXTracker, preset

GMC = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "visdrone-camera-motion"


def track(seq, cfg, true_motion: bool):
    tr = ChainingXTracker(cfg, frame_rate=30, record_events=False)
    rows, errs = [], []
    centre = np.array([seq.width / 2, seq.height / 2])
    for t, f in enumerate(seq.frames, start=1):
        given = f.camera_affine if true_motion and t > 1 else None
        o = tr.update(f.boxes_xyxy, f.scores, f.classes, f.prev_boxes_xyxy, camera_affine=given)
        if not true_motion and t > 1 and o.camera_affine is not None:
            a, g = o.camera_affine, f.camera_affine
            errs.append(float(np.hypot(*((a[:, :2] @ centre + a[:, 2]) - (g[:, :2] @ centre + g[:, 2])))))
        b = o.boxes_xyxy
        rows.append(np.column_stack([np.full(len(o), t), o.ids, b[:, :2], b[:, 2:] - b[:, :2], o.scores,
                                     np.maximum(o.classes, 1), -np.ones((len(o), 2))]))
    return np.concatenate(rows), (float(np.median(errs)) if errs else float("nan"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sequences", default="uav0000370_00001_v,uav0000120_04775_v,uav0000249_00001_v")
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--gmc", type=Path, default=GMC)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    lines = ["| sequence | seed | objects/frame | shipped (chain reads the motion) | true motion, no chain correction "
             "| true motion + chain correction | chain motion error (px, median) |", "|---|---:|---:|---|---|---|---:|"]
    for name in a.sequences.split(","):
        affines = read_gmc_file(a.gmc / f"GMC-{name}.txt")
        for seed in (int(s) for s in a.seeds.split(",")):
            seq = make_sequence(name, affines, dataclasses.replace(CameraBenchConfig(), seed=seed))
            gt = gt_rows(seq)
            shipped, err = track(seq, preset("mttjdt"), False)
            none, _ = track(seq, preset("mttjdt", chain_mode="none"), True)
            both, _ = track(seq, preset("mttjdt"), True)
            cells = [score_rows(gt, r) for r in (shipped, none, both)]
            density = len(gt) / len(seq)
            lines.append(f"| {name} | {seed} | {density:.0f} | " + " | ".join(
                f"{c['IDF1']:.4f} / {c['MOTA']:.4f}" for c in cells) + f" | {err:.2f} |")
            print(lines[-1], flush=True)
    text = "IDF1 / MOTA (py-motmetrics at IoU 0.5; MOT protocol)\n\n" + "\n".join(lines) + "\n"
    if a.out:
        atomic_write_text(a.out, text)
    print(text)


if __name__ == "__main__":
    main()

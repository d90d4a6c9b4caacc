#!/usr/bin/env python
"""Where the camera motion comes from, on the packaged model's own detections of synthetic splits (issue 34).

The splits have frames and their true camera motion, so every source of ``track-dets --camera-motion`` can be
measured on the same detections: the paired boxes (the joint detector's chain), the boxes alone, the frames (sparse
optical flow), the true motion file, and none. Each is run as a user would: the detection caches of ``mttjdt
track`` written out as plain (8-column) and paired (12-column) ``mttjdt`` detection files, ``mttjdt track-dets``
on them, ``mttjdt.eval.evaluate`` under the official VisDrone protocol (all classes). Also the cost of the frames'
estimate per frame (median over every frame of the splits, the frames already decoded), and of the boxes' estimate
in the tracker speed benchmark's whole process (``--cost-runs``).

    python scripts/camera_sources_study.py --split runs/data/demo_val --dets runs/errors/track_demo_val \\
        --split runs/data/eval3000 --dets runs/errors/track_eval3000 --out docs/peers/synthetic_sources.csv

``--dets`` folders: ``mttjdt track --data SPLIT --out DIR`` (its ``<seq>.dets.npz``).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def write_dets(cache_path: Path, plain: Path, paired: Path) -> None:
    from mttjdt.infer.stream import load_detection_cache

    lines_plain, lines_paired = [], []
    for t, d in load_detection_cache(cache_path):
        b = np.asarray(d.boxes_xyxy).reshape(-1, 2, 4)  # (N, 2, 4): t-1, t
        for (p, c), s, k in zip(b, d.scores, d.classes):
            row = f"{t},-1,{c[0]:.2f},{c[1]:.2f},{c[2] - c[0]:.2f},{c[3] - c[1]:.2f},{s:.5f},{int(k)}"
            lines_plain.append(row)
            lines_paired.append(row + f",{p[0]:.2f},{p[1]:.2f},{p[2] - p[0]:.2f},{p[3] - p[1]:.2f}")
    plain.write_text("\n".join(lines_plain) + "\n")
    paired.write_text("\n".join(lines_paired) + "\n")


def flow_cost(split: Path) -> list[float]:
    import cv2

    from mttjdt.data.visdrone import list_images
    from mttjdt.tracking.frame_motion import SparseFlowMotion

    times = []
    for seq in sorted((split / "sequences").iterdir()):
        est = SparseFlowMotion()
        for p in list_images(seq):
            img = cv2.imread(str(p))
            t0 = time.perf_counter()
            est(img)
            times.append(time.perf_counter() - t0)
    return times


def estimate_cost(runs: int) -> dict:
    """The whole-process cost of the estimate: ``track-dets --preset bytetrack`` with and without ``--set
    detection_motion=true`` on the tracker speed benchmark's det.txt (300 frames x ~408 detections), fresh
    processes, interleaved; medians of wall and CPU (user + sys) seconds."""
    import os
    import resource
    import subprocess
    import sys

    from mttjdt.cli.bench_tracker import _frames, _write_det_file

    with tempfile.TemporaryDirectory(prefix="mttjdt-cost-") as tmp:
        det = Path(tmp) / "det.txt"
        frames = _frames(400, 300, 7 * 400)  # the whole-process run of `mttjdt bench tracker` (seed 0)
        _write_det_file(det, frames)
        base = [sys.executable, "-m", "mttjdt", "track-dets", "--dets", str(det), "--out-format", "mot",
                "--preset", "bytetrack"]
        out = {"with": ([], []), "without": ([], [])}
        for _ in range(runs):
            for key, extra in (("without", []), ("with", ["--set", "detection_motion=true"])):
                r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                t0 = time.perf_counter()
                subprocess.run(base + ["--out", str(Path(tmp) / f"{key}.txt")] + extra, check=True,
                               capture_output=True, env=dict(os.environ))
                wall = time.perf_counter() - t0
                r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                out[key][0].append(wall)
                out[key][1].append((r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime))
    return {"camera_motion": "estimate cost: bench tracker whole process", "frames": 300,
            "dets_per_frame": sum(len(f.scores) for f in frames) / 300, "runs": runs,
            "wall_without_s": statistics.median(out["without"][0]), "wall_with_s": statistics.median(out["with"][0]),
            "cpu_without_s": statistics.median(out["without"][1]), "cpu_with_s": statistics.median(out["with"][1])}


def main() -> int:
    import pandas as pd

    from mttjdt.cli import main as cli
    from mttjdt.eval import evaluate

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--split", action="append", required=True, type=Path)
    ap.add_argument("--dets", action="append", required=True, type=Path)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--cost-runs", type=int, default=7, help="interleaved runs of the estimate's cost (0: skip)")
    args = ap.parse_args()
    rows = []
    if args.cost_runs:
        rows.append(estimate_cost(args.cost_runs))
        print(rows[-1], flush=True)
    for split, dets in zip(args.split, args.dets):
        with tempfile.TemporaryDirectory(prefix="mttjdt-sources-") as tmp:
            tmp = Path(tmp)
            for kind in ("plain", "paired"):
                (tmp / kind).mkdir()
            for cache in sorted(dets.glob("*.dets.npz")):
                name = cache.name[: -len(".dets.npz")]
                write_dets(cache, tmp / "plain" / f"{name}.txt", tmp / "paired" / f"{name}.txt")
            modes = {"paired boxes (chain)": ("paired", []),
                     "boxes alone": ("plain", ["--camera-motion", "detections"]),
                     "frames (sparse optical flow)": ("plain", ["--camera-motion", "frames", "--frames",
                                                                 str(split / "sequences")]),
                     "true motion file": ("plain", ["--camera-motion", str(split / "camera_motion")]),
                     "none": ("plain", ["--camera-motion", "none"])}
            for mode, (kind, extra) in modes.items():
                out = tmp / "out" / mode.split()[0]
                out.mkdir(parents=True)
                t0 = time.perf_counter()
                rc = cli(["track-dets", "--dets", str(tmp / kind), "--out", str(out)] + extra)
                wall = time.perf_counter() - t0
                if rc != 0:
                    raise SystemExit(f"track-dets failed for {mode}")
                m = evaluate(split, out).overall
                rows.append({"split": split.name, "camera_motion": mode, "detections": kind,
                             "MOTA": m["MOTA"], "IDF1": m["IDF1"], "HOTA": m["HOTA"], "IDSW": m["IDSW"],
                             "FP": m["FP"], "FN": m["FN"], "track_dets_s": wall})
                print(rows[-1], flush=True)
        times = flow_cost(split)
        rows.append({"split": split.name, "camera_motion": "frames: estimate per frame (ms, median)",
                     "flow_ms_median": 1e3 * statistics.median(times),
                     "flow_ms_p90": 1e3 * float(np.percentile(times, 90)), "frames": len(times)})
    pd.DataFrame(rows).to_csv(args.out, index=False, float_format="%.6g")
    print(f"written: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

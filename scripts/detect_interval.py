"""Detect on every k-th frame only, carry the tracks through the frames between (issue 23: what a detection interval
buys in speed and costs in accuracy).

    python scripts/detect_interval.py --weights mttjdt-synth-w16-fast-v1 --data data/demo/val --out runs/interval \
        --every 1,2,3 --carry camera,velocity,hold [--threads 2]

Per sequence, the network runs on frames 1, 1+k, 1+2k, ... (the head pairs each with the previous *detected* frame,
k frames back: inside the training pairs' gap, ``pairs.max_frame_gap`` = 3), ChainingX (``mttjdt`` preset) tracks
those frames as a video at 30/k fps (its lost-track buffer keeps its length in seconds), and on the j-th frame
after a detected one (j = 1..k-1) the tracks the tracker reported there are carried forward by the fraction j/k
of one tracker step, one of three ways (``--carry``):

- ``hold``: the boxes stay where they were;
- ``velocity``: each box moves by j/k of its Kalman velocity (centre, aspect, height);
- ``camera``: as ``velocity``, then moved by j/k of the camera motion the chain read on the detected frame
  (``ChainingXTracker.last_correction``: the part of the frame's motion the Kalman prediction missed; the affine
  interpolated linearly from the identity).

Every frame is scored (VisDrone protocol, all 10 classes), as ``mttjdt eval``; the ``detected frames`` columns score
the detected frames alone (ground truth and results of the other frames left out: the same video at 30/k fps), so
the two columns split the loss between detecting at a k-frame gap and carrying the tracks between. The time column is the mean frame
time over the whole sequence (a skipped frame costs the carry, ~0.1 ms): what a stream of k-frame groups averages;
a detected frame still takes the full network time, so the latency of such a frame does not change.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CARRY = ("hold", "velocity", "camera")


def carry_tracks(tracker, report, fraction: float, how: str) -> np.ndarray:
    """Boxes ``(K, 4)`` xyxy of the tracks in ``report`` (the tracker's last output) moved ``fraction`` of a step."""
    from mttjdt.tracking.chainingx import _state_to_xyxy

    k = len(report.ids)
    if how == "hold" or k == 0:
        return np.asarray(report.boxes_xyxy, dtype=np.float64).reshape(k, 4)  # (K, 4)
    live = tracker._t  # the tracker's arrays (a study script: the product has no carry mode)
    row = {int(i): n for n, i in enumerate(live.ids)}
    mean = live.mean[[row[int(i)] for i in report.ids]].copy()  # (K, 8) xyah + velocities, after the update
    mean[:, :4] += fraction * mean[:, 4:8]
    if how == "camera" and tracker.last_correction is not None:
        ident = np.hstack([np.eye(2), np.zeros((2, 1))])  # (2, 3)
        a = (1.0 - fraction) * ident + fraction * tracker.last_correction  # (2, 3)
        mean, _ = tracker.kalman.warp(mean, np.repeat(np.eye(8)[None], k, axis=0), a)
    return _state_to_xyxy(mean)


def run_sequence(seq, backend, post_cfg, every: int, how: str) -> tuple[np.ndarray, float]:
    """Result rows ``(M, 8)`` (frame, id, x1, y1, x2, y2, score, class) and the mean ms a frame."""
    from mttjdt.infer.sources import from_sequence
    from mttjdt.infer.stream import OnlineTracker
    from mttjdt.tracking import preset

    online = OnlineTracker(backend, post_cfg, preset("mttjdt"), frame_rate=30.0 / every)
    online.reset()
    rows, times, report = [], [], None
    for f, (_, image) in enumerate(from_sequence(seq), start=1):
        t0 = time.perf_counter()
        j = (f - 1) % every
        if j == 0:  # the network, paired with the detected frame k back (the feature cache), and the tracker
            report = online.step(image).tracks
            boxes = np.asarray(report.boxes_xyxy, dtype=np.float64).reshape(len(report.ids), 4)  # (K, 4)
        else:
            boxes = carry_tracks(online.tracker, report, j / every, how)
        times.append((time.perf_counter() - t0) * 1e3)
        k = len(report.ids)
        r = np.empty((k, 8))  # (K, 8)
        r[:, 0], r[:, 1], r[:, 2:6] = f, report.ids, boxes
        r[:, 6], r[:, 7] = report.scores, report.classes
        rows.append(r)
    return (np.concatenate(rows) if rows else np.zeros((0, 8))), float(np.mean(times))


def write_detected_frames_only(split_dir: Path, rows_by_seq: dict[str, np.ndarray], every: int,
                               tmp: Path) -> tuple[Path, Path]:
    """The split and the results at 30/k fps (frames 1, 1+k, ... renumbered 1, 2, ...): ``(gt_dir, results_dir)``
    under ``tmp``; the split through the frame-stride sweep's :func:`strided_split`."""
    from mttjdt.data.visdrone import write_results
    from mttjdt.studies.sweep import strided_split

    gt = strided_split(split_dir, tmp / "gt", every)
    res = tmp / "res"
    for name, rows in rows_by_seq.items():
        frames = rows[:, 0].astype(np.int64)
        kept = rows[(frames - 1) % every == 0].copy()  # (M', 8)
        kept[:, 0] = (kept[:, 0].astype(np.int64) - 1) // every + 1
        write_results(res / f"{name}.txt", kept[:, 0], kept[:, 1], kept[:, 2:6], kept[:, 6], kept[:, 7])
    return gt, res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--weights", default="mttjdt-synth-w16-fast-v1")
    ap.add_argument("--data", type=Path, required=True, help="a VisDrone split with annotations")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--every", default="1,2,3", help="detection intervals k (comma-separated)")
    ap.add_argument("--carry", default="camera,velocity,hold", help=f"how skipped frames get boxes: {CARRY}")
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()

    from mttjdt.data.visdrone import open_split, write_results
    from mttjdt.eval import evaluate
    from mttjdt.infer.stream import TorchBackend
    from mttjdt.model import load_checkpoint, postprocess_config_for
    from mttjdt.model.zoo import resolve_weights

    model, model_cfg, extra = load_checkpoint(resolve_weights(a.weights))
    backend = TorchBackend(model, model_cfg, threads=a.threads, tuned_postprocess=extra.get("postprocess"))
    post_cfg = postprocess_config_for(model_cfg, tuned=backend.tuned_postprocess)
    print(backend.choice.line(), flush=True)
    split = open_split(a.data)
    table = []
    for every in [int(s) for s in a.every.split(",")]:
        for how in a.carry.split(",") if every > 1 else ["-"]:
            if how != "-" and how not in CARRY:
                raise SystemExit(f"--carry: expected some of {CARRY}, got {how!r}")
            out = a.out / f"every{every}_{how}"
            ms, rows_by_seq = [], {}
            for seq in split.sequences:
                rows, mean_ms = run_sequence(seq, backend, post_cfg, every, how)
                ms.append(mean_ms)
                rows_by_seq[seq.name] = rows
                write_results(out / f"{seq.name}.txt", rows[:, 0], rows[:, 1], rows[:, 2:6], rows[:, 6], rows[:, 7])
            s = evaluate(a.data, out, protocol="visdrone", classes="all").overall
            with tempfile.TemporaryDirectory() as tmp:
                d = evaluate(*write_detected_frames_only(a.data, rows_by_seq, every, Path(tmp)),
                             protocol="visdrone").overall
            table.append((every, how, s["MOTA"] * 100, s["IDF1"] * 100, s["HOTA"] * 100, int(s["IDSW"]),
                          d["MOTA"] * 100, d["IDF1"] * 100, float(np.mean(ms))))
            print(table[-1], flush=True)
    print(f"\n{a.weights} on {a.data}, {a.threads} threads, {backend.choice.label}")
    print("| detect every | carry | MOTA | IDF1 | HOTA | IDSW | detected frames MOTA / IDF1 | mean ms a frame |\n"
          "|---:|---|---:|---:|---:|---:|---|---:|")
    for e, h, mota, idf1, hota, idsw, dmota, didf1, ms in table:
        print(f"| {e} | {h} | {mota:.1f} | {idf1:.1f} | {hota:.1f} | {idsw} | {dmota:.1f} / {didf1:.1f} | {ms:.1f} |")


if __name__ == "__main__":
    main()

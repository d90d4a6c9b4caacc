"""ChainingX against ByteTrack under real UAV camera motion: ``mttjdt bench tracker --camera-motion DIR``.

For every ``GMC-<sequence>.txt`` in DIR (the real per-frame camera motion of the 17 VisDrone2019-MOT test-dev
sequences, ``../shared/data/visdrone-camera-motion``) one synthetic sequence is made with
:func:`mttjdt.tracking.synth.synth_sequence`: as many frames as the file has, that sequence's real object density
and mean track length (Table 3 of the paper: GT boxes / frames and boxes / tracks), objects of 10-50 px moving at a
few pixels per frame, some pairs crossing, occlusions, missed and low-score detections, false positives, and each
detection's *paired box* (its box in the previous frame, with noise, as the joint detector predicts it). Every
position is moved by the real camera motion frame by frame. Neither tracker is given the camera motion.

Trackers: the ``mttjdt`` preset (paired boxes used) against the reference ByteTrack -- our ``bytetrack`` preset,
equal to it frame by frame (tests/tracking/test_reference_equality.py) -- at its best of ``track_thresh`` {0.3,
0.5} x ``track_buffer`` {10, 30}, chosen per sequence (the most favourable reading for ByteTrack). Score: IDF1 at
IoU 0.5 as py-motmetrics computes it (``mttjdt.eval``'s ``mot`` protocol), against the visible objects.

numpy/scipy only (no torch); motmetrics through ``mttjdt.eval``.
"""

from __future__ import annotations

import dataclasses
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mttjdt.tracking.chainingx import ChainingXTracker
from mttjdt.tracking.config import TrackerConfig, preset
from mttjdt.tracking.synth import SynthSequence, synth_sequence

__all__ = ["CameraBenchConfig", "TABLE3_STATS", "make_sequence", "run_tracker", "idf1", "bytetrack_grid",
           "benchmark", "run_cli"]

#: Per test-dev sequence: (GT tracks, GT boxes) from Table 3 of the paper (../paper/); with the frame count (the
#: GMC file's lines) this gives the real density (boxes / frames) and mean track length (boxes / tracks).
TABLE3_STATS: dict[str, tuple[int, int]] = {
    "uav0000120_04775_v": (329, 42665), "uav0000188_00000_v": (132, 19211), "uav0000201_00000_v": (88, 20478),
    "uav0000077_00720_v": (90, 19244), "uav0000088_00290_v": (119, 21928), "uav0000249_00001_v": (173, 8504),
    "uav0000073_04464_v": (161, 34344), "uav0000161_00000_v": (193, 31691), "uav0000009_03358_v": (118, 12531),
    "uav0000119_02301_v": (51, 5915), "uav0000370_00001_v": (25, 2475), "uav0000073_00600_v": (103, 14312),
    "uav0000306_00230_v": (124, 14666), "uav0000249_02688_v": (168, 7322), "uav0000297_00000_v": (175, 8903),
    "uav0000355_00001_v": (76, 14238), "uav0000297_02761_v": (168, 29372),
}


@dataclass(frozen=True)
class CameraBenchConfig:
    """The simulated scene and detector of the benchmark (pixel amounts at 1344x756, VisDrone's common size)."""

    width: int = 1344
    """Image width (px): the real camera-motion files are at about this size."""
    height: int = 756
    """Image height (px)."""
    size_range: tuple[float, float] = (10.0, 50.0)
    """Object width and height drawn uniformly in this range (px); VisDrone's median object is about 22 px."""
    speed: float = 1.5
    """Standard deviation (px/frame) of each object's own velocity per axis; raising it makes objects faster."""
    default_density: float = 40.0
    """Objects per frame for a sequence not in :data:`TABLE3_STATS`."""
    p_detect: float = 0.9
    """Probability that a visible object is detected in a frame; lowering it makes more gaps."""
    p_low: float = 0.15
    """Share of detections with a low score (0.15-0.5: blur, partial occlusion)."""
    box_noise: float = 0.05
    """Standard deviation of the detection corners, relative to the object's size."""
    pair_noise: float = 0.08
    """Standard deviation of the paired-box corners, relative to the object's size (the joint detector's error)."""
    fp_per_frame: float = 2.0
    """Mean false positives per frame."""
    p_occlusion_start: float = 0.01
    """Probability per frame that an object becomes occluded (for 1..max_occlusion frames)."""
    max_occlusion: int = 15
    """Longest occlusion (frames)."""
    crossing_pairs: int = 4
    """Pairs of objects that start side by side and move through each other."""
    num_classes: int = 4
    """Object classes drawn (the trackers here are class-agnostic; the mttjdt preset votes a class per track)."""
    seed: int = 0
    """Added to each sequence's own seed (a CRC of its name): the same seed gives the same sequences."""


def make_sequence(name: str, affines: np.ndarray, cfg: CameraBenchConfig = CameraBenchConfig()) -> SynthSequence:
    """The synthetic sequence of one real camera-motion file (``affines`` (F, 2, 3), row 0 = frame 1)."""
    n = len(affines)
    tracks, boxes = TABLE3_STATS.get(name, (None, None))
    density = boxes / n if boxes else cfg.default_density
    lifetime = boxes / tracks if tracks else None
    return synth_sequence(
        num_frames=n, num_objects=max(1, round(density)), seed=cfg.seed + zlib.crc32(name.encode()) % 100_000,
        width=cfg.width, height=cfg.height, size_range=cfg.size_range, speed=cfg.speed, p_detect=cfg.p_detect,
        p_low=cfg.p_low, p_occlusion_start=cfg.p_occlusion_start, max_occlusion=cfg.max_occlusion,
        fp_per_frame=cfg.fp_per_frame, box_noise=cfg.box_noise, pair_noise=cfg.pair_noise,
        crossing_pairs=cfg.crossing_pairs, camera_jitter=0.0, p_camera_jerk=0.0, num_classes=cfg.num_classes,
        camera_affines=affines, mean_lifetime=lifetime)


def run_tracker(seq: SynthSequence, cfg: TrackerConfig, use_pairs: bool) -> np.ndarray:
    """Track a sequence; result rows ``(R, 10)`` ``frame,id,x,y,w,h,score,category,-1,-1`` (xywh)."""
    tr = ChainingXTracker(cfg, frame_rate=30, record_events=False)
    out = []
    for t, f in enumerate(seq.frames, start=1):
        o = tr.update(f.boxes_xyxy, f.scores, f.classes, f.prev_boxes_xyxy if use_pairs else None)
        b = o.boxes_xyxy
        out.append(np.column_stack([np.full(len(o), t), o.ids, b[:, :2], b[:, 2:] - b[:, :2], o.scores,
                                    np.maximum(o.classes, 1), -np.ones((len(o), 2))]))
    return np.concatenate(out) if out else np.zeros((0, 10))


def gt_rows(seq: SynthSequence) -> np.ndarray:
    """MOTChallenge-style GT rows ``(G, 10)`` of the visible objects that overlap the image."""
    out = []
    for t, f in enumerate(seq.frames, start=1):
        b = f.gt_boxes_xyxy
        inside = (b[:, 2] > 0) & (b[:, 0] < seq.width) & (b[:, 3] > 0) & (b[:, 1] < seq.height)
        k = f.gt_visible & inside
        g = len(np.flatnonzero(k))
        out.append(np.column_stack([np.full(g, t), f.gt_ids[k], b[k, :2], b[k, 2:] - b[k, :2], np.ones(g),
                                    -np.ones((g, 3))]))
    return np.concatenate(out) if out else np.zeros((0, 10))


def idf1(gt: np.ndarray, res: np.ndarray) -> float:
    """IDF1 at IoU 0.5, as py-motmetrics computes it (``mttjdt.eval``, ``mot`` protocol, MOT15-style GT)."""
    from mttjdt.eval import evaluate_sequence

    r = evaluate_sequence(gt, res, None, None, protocol="mot", gt_format="motchallenge")
    return float(r.metrics["IDF1"])


def bytetrack_grid() -> dict[str, TrackerConfig]:
    """The reference ByteTrack at track_thresh {0.3, 0.5} x track_buffer {10, 30} (new tracks at thresh + 0.1)."""
    out = {}
    for thresh in (0.3, 0.5):
        for buffer in (10, 30):
            out[f"t{thresh:g}/b{buffer}"] = preset("bytetrack", high_score_thresh=thresh,
                                                   new_track_thresh=thresh + 0.1, track_buffer=buffer)
    return out


def benchmark(gmc_dir: str | Path, names: list[str] | None = None, ours: TrackerConfig | None = None,
              cfg: CameraBenchConfig = CameraBenchConfig(), progress=None) -> list[dict]:
    """One row per sequence: ``name, frames, objects, mean camera shift, ours IDF1, ByteTrack best IDF1 and
    setting, gain`` (and each ByteTrack setting's IDF1)."""
    from mttjdt.data.camera_motion import read_gmc_file
    from mttjdt.errors import InputError

    gmc_dir = Path(gmc_dir)
    files = sorted(gmc_dir.glob("GMC-*.txt"))
    if not files:
        raise InputError("no camera-motion files (GMC-<sequence>.txt) in this folder", gmc_dir)
    if names:
        known = {f.name[4:-4]: f for f in files}
        missing = [n for n in names if n not in known]
        if missing:
            raise InputError(f"no GMC file for {missing}; the folder has {sorted(known)}", gmc_dir)
        files = [known[n] for n in names]
    ours = ours if ours is not None else preset("mttjdt")
    rows = []
    for f in files:
        name = f.name[4:-4]
        affines = read_gmc_file(f)
        seq = make_sequence(name, affines, cfg)
        gt = gt_rows(seq)
        row = {"sequence": name, "frames": len(seq), "objects_per_frame": len(gt) / max(len(seq), 1),
               "camera_px_per_frame": float(np.median(np.hypot(affines[1:, 0, 2], affines[1:, 1, 2])))
               if len(affines) > 1 else 0.0}
        row["mttjdt"] = idf1(gt, run_tracker(seq, ours, use_pairs=True))
        for key, c in bytetrack_grid().items():
            row[f"bytetrack {key}"] = idf1(gt, run_tracker(seq, c, use_pairs=False))
        best = max(bytetrack_grid(), key=lambda k: row[f"bytetrack {k}"])
        row["bytetrack_best"] = row[f"bytetrack {best}"]
        row["bytetrack_best_setting"] = best
        row["gain"] = row["mttjdt"] - row["bytetrack_best"]
        rows.append(row)
        if progress is not None:
            progress(row)
    return rows


def _print_row(row: dict) -> None:
    print(f"{row['sequence']:20} {row['frames']:6d} {row['objects_per_frame']:6.1f} {row['camera_px_per_frame']:7.2f}"
          f" {row['mttjdt']:8.4f} {row['bytetrack_best']:9.4f} {row['bytetrack_best_setting']:>9}"
          f" {row['gain']:+8.4f}", flush=True)


def run_cli(args) -> int:
    """``mttjdt bench tracker --camera-motion DIR [--sequences a,b] [--csv FILE] [--seed S]``."""
    from mttjdt.fileio import atomic_write_text

    names = [s.strip() for s in args.sequences.split(",") if s.strip()] if args.sequences else None
    cfg = dataclasses.replace(CameraBenchConfig(), seed=int(args.seed))
    print("ChainingX (mttjdt preset, paired boxes) vs ByteTrack (best of track_thresh 0.3/0.5 x buffer 10/30 per "
          "sequence) under real camera motion, no compensation given; IDF1 at IoU 0.5 (motmetrics)")
    print(f"{'sequence':20} {'frames':>6} {'obj/f':>6} {'cam px':>7} {'mttjdt':>8} {'ByteTrack':>9} {'setting':>9}"
          f" {'gain':>8}")
    rows = benchmark(args.camera_motion, names, cfg=cfg, progress=_print_row)
    gains = np.array([r["gain"] for r in rows])
    ours = np.array([r["mttjdt"] for r in rows])
    bt = np.array([r["bytetrack_best"] for r in rows])
    print(f"{'mean':20} {'':6} {'':6} {'':7} {ours.mean():8.4f} {bt.mean():9.4f} {'':>9} {gains.mean():+8.4f}")
    print(f"sequences: {len(rows)}, worse than ByteTrack on {int((gains < 0).sum())}, smallest gain "
          f"{gains.min():+.4f}")
    if args.csv:
        keys = list(rows[0])
        lines = [",".join(keys)] + [",".join(f"{r[k]:.6f}" if isinstance(r[k], float) else str(r[k]) for k in keys)
                                    for r in rows]
        atomic_write_text(args.csv, "\n".join(lines) + "\n")
    return 0

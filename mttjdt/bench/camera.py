"""ChainingX against ByteTrack under real UAV camera motion: ``mttjdt bench tracker --camera-motion DIR``.

For every ``GMC-<sequence>.txt`` in DIR (the real per-frame camera motion of the 17 VisDrone2019-MOT test-dev
sequences, ``../shared/data/visdrone-camera-motion``) one synthetic sequence is made with
:func:`mttjdt.data.synth_detections.synth_sequence`: as many frames as the file has, that sequence's real object density
and mean track length (Table 3 of the paper: GT boxes / frames and boxes / tracks), objects of 10-50 px moving at a
few pixels per frame, some pairs crossing, occlusions, missed and low-score detections, false positives, and each
detection's *paired box* (its box in the previous frame, with noise, as the joint detector predicts it). Every
position is moved by the real camera motion frame by frame. Neither tracker is given the camera motion.

Trackers: the ``mttjdt`` preset (paired boxes used) against the reference ByteTrack -- our ``bytetrack`` preset,
equal to it frame by frame (tests/tracking/test_reference_equality.py) -- at its best of ``track_thresh`` {0.3,
0.5} x ``track_buffer`` {10, 30}, chosen per sequence (the most favourable reading for ByteTrack). Score: IDF1 at
IoU 0.5 as py-motmetrics computes it (the same number as ``mttjdt eval --protocol mot``), against the visible
objects.

numpy/scipy and motmetrics (no torch; the live reference, which imports torch, is loaded by the caller).
"""

from __future__ import annotations

import dataclasses
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mttjdt.tracking.chainingx import ChainingXTracker
from mttjdt.tracking.config import TrackerConfig, preset
from mttjdt.data.synth_detections import SynthSequence, synth_sequence

__all__ = ["CameraBenchConfig", "TABLE3_STATS", "GRID", "camera_files", "make_sequence", "run_tracker", "run_reference", "gt_rows",
           "idf1", "bytetrack_grid", "benchmark", "run_cli"]

#: Per test-dev sequence: (GT tracks, GT boxes, frames) -- tracks and boxes from Table 3 of the paper (../paper/),
#: frames from ../shared/data/visdrone-sequences.json -- giving the real density (boxes / frames) and mean track
#: length (boxes / tracks), whatever part of the camera-motion file is used.
TABLE3_STATS: dict[str, tuple[int, int, int]] = {
    "uav0000120_04775_v": (329, 42665, 1000), "uav0000188_00000_v": (132, 19211, 260),
    "uav0000201_00000_v": (88, 20478, 677), "uav0000077_00720_v": (90, 19244, 780),
    "uav0000088_00290_v": (119, 21928, 296), "uav0000249_00001_v": (173, 8504, 360),
    "uav0000073_04464_v": (161, 34344, 312), "uav0000161_00000_v": (193, 31691, 308),
    "uav0000009_03358_v": (118, 12531, 219), "uav0000119_02301_v": (51, 5915, 179),
    "uav0000370_00001_v": (25, 2475, 265), "uav0000073_00600_v": (103, 14312, 328),
    "uav0000306_00230_v": (124, 14666, 420), "uav0000249_02688_v": (168, 7322, 244),
    "uav0000297_00000_v": (175, 8903, 146), "uav0000355_00001_v": (76, 14238, 468),
    "uav0000297_02761_v": (168, 29372, 373),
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
    tracks, boxes, frames = TABLE3_STATS.get(name, (None, None, None))
    density = boxes / frames if boxes else cfg.default_density
    lifetime = boxes / tracks if tracks else None
    return synth_sequence(
        num_frames=n, num_objects=max(1, round(density)), seed=cfg.seed + zlib.crc32(name.encode()) % 100_000,
        width=cfg.width, height=cfg.height, size_range=cfg.size_range, speed=cfg.speed, p_detect=cfg.p_detect,
        p_low=cfg.p_low, p_occlusion_start=cfg.p_occlusion_start, max_occlusion=cfg.max_occlusion,
        fp_per_frame=cfg.fp_per_frame, box_noise=cfg.box_noise, pair_noise=cfg.pair_noise,
        crossing_pairs=cfg.crossing_pairs, camera_jitter=0.0, p_camera_jerk=0.0, num_classes=cfg.num_classes,
        camera_affines=affines, mean_lifetime=lifetime)


def run_tracker(seq: SynthSequence, cfg: TrackerConfig, use_pairs: bool, times: list | None = None) -> np.ndarray:
    """Track a sequence; result rows ``(R, 10)`` ``frame,id,x,y,w,h,score,category,-1,-1`` (xywh). ``times``: a
    list that receives each frame's ``update`` time (seconds)."""
    tr = ChainingXTracker(cfg, frame_rate=30, record_events=False)
    out = []
    for t, f in enumerate(seq.frames, start=1):
        t0 = time.perf_counter()
        o = tr.update(f.boxes_xyxy, f.scores, f.classes, f.prev_boxes_xyxy if use_pairs else None)
        if times is not None:
            times.append(time.perf_counter() - t0)
        b = o.boxes_xyxy
        out.append(np.column_stack([np.full(len(o), t), o.ids, b[:, :2], b[:, 2:] - b[:, :2], o.scores,
                                    np.maximum(o.classes, 1), -np.ones((len(o), 2))]))
    return np.concatenate(out) if out else np.zeros((0, 10))


def run_reference(seq: SynthSequence, reference, thresh: float, buffer: int) -> np.ndarray:
    """Track a sequence with the live reference ByteTrack (``reference`` = its ``(BYTETracker, BaseTrack)``, loaded
    by the caller: it imports torch, which this package never does); result rows as :func:`run_tracker`."""
    import types

    BYTETracker, BaseTrack = reference
    BaseTrack._count = 0
    tr = BYTETracker(types.SimpleNamespace(track_thresh=thresh, track_buffer=buffer, match_thresh=0.8, mot20=False),
                     frame_rate=30)
    out = []
    for t, f in enumerate(seq.frames, start=1):
        online = tr.update(np.concatenate([f.boxes_xyxy, f.scores[:, None]], axis=1), (seq.height, seq.width),
                           (seq.height, seq.width))
        b = np.array([s.tlbr for s in online], dtype=np.float64).reshape(-1, 4)  # (K, 4)
        k = len(online)
        out.append(np.column_stack([np.full(k, t), [s.track_id for s in online], b[:, :2], b[:, 2:] - b[:, :2],
                                    [s.score for s in online], np.ones(k), -np.ones((k, 2))]).reshape(-1, 10))
    return np.concatenate(out) if out else np.zeros((0, 10))


def _same_tracks(a: np.ndarray, b: np.ndarray) -> bool:
    """Same (frame, id) rows and boxes within 1e-6."""
    if a.shape != b.shape:
        return False
    a = a[np.lexsort((a[:, 1], a[:, 0]))]
    b = b[np.lexsort((b[:, 1], b[:, 0]))]
    return bool(np.array_equal(a[:, :2], b[:, :2]) and np.allclose(a[:, 2:6], b[:, 2:6], atol=1e-6, rtol=0))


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


def idf1(gt: np.ndarray, res: np.ndarray, iou_threshold: float = 0.5) -> float:
    """IDF1 as py-motmetrics computes it: its ``MOTAccumulator`` fed frame by frame with ``1 - IoU`` distances (NaN
    below ``iou_threshold``; motmetrics' own ``iou_matrix`` is broken on numpy 2), then its ``idf1``. Rows
    ``frame,id,x,y,w,h,...`` (xywh) both. Equals ``mttjdt eval --protocol mot`` on MOT15-style GT (a test checks)."""
    import motmetrics as mm

    from mttjdt.geometry import iou_matrix

    acc = mm.MOTAccumulator(auto_id=True)
    n = int(max(gt[:, 0].max() if len(gt) else 0, res[:, 0].max() if len(res) else 0))
    go = np.argsort(gt[:, 0], kind="stable")
    ro = np.argsort(res[:, 0], kind="stable")
    gb = np.searchsorted(gt[go, 0], np.arange(1, n + 2))
    rb = np.searchsorted(res[ro, 0], np.arange(1, n + 2))
    for t in range(1, n + 1):
        g, r = gt[go[gb[t - 1]:gb[t]]], res[ro[rb[t - 1]:rb[t]]]
        iou = iou_matrix(np.concatenate([g[:, 2:4], g[:, 2:4] + g[:, 4:6]], axis=1),
                         np.concatenate([r[:, 2:4], r[:, 2:4] + r[:, 4:6]], axis=1))  # (G, R)
        acc.update(g[:, 1].astype(np.int64).tolist(), r[:, 1].astype(np.int64).tolist(),
                   np.where(iou >= iou_threshold, 1.0 - iou, np.nan))
    return float(mm.metrics.create().compute(acc, metrics=["idf1"], return_dataframe=False)["idf1"])


GRID = ((0.3, 10), (0.3, 30), (0.5, 10), (0.5, 30))  # ByteTrack's (track_thresh, track_buffer) settings


def bytetrack_grid() -> dict[str, TrackerConfig]:
    """The reference ByteTrack at track_thresh {0.3, 0.5} x track_buffer {10, 30} (new tracks at thresh + 0.1, as
    the reference computes it)."""
    return {f"t{thresh:g}/b{buffer}": preset("bytetrack", high_score_thresh=thresh, new_track_thresh=thresh + 0.1,
                                             track_buffer=buffer) for thresh, buffer in GRID}


def camera_files(gmc_dir: str | Path, names: list[str] | None = None) -> list[Path]:
    """The ``GMC-<sequence>.txt`` files of a folder (only ``names`` when given, in that order); InputError when
    there are none or a name has no file."""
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
    return files


def benchmark(gmc_dir: str | Path, names: list[str] | None = None, ours: TrackerConfig | None = None,
              cfg: CameraBenchConfig = CameraBenchConfig(), progress=None, reference=None) -> list[dict]:
    """One row per sequence: ``name, frames, objects, median camera shift, ours IDF1, ByteTrack best IDF1 and
    setting, gain`` (and each ByteTrack setting's IDF1). With ``reference`` (the live reference's classes) the
    ByteTrack columns come from the reference itself, and ``reference_equal`` says whether our ``bytetrack``
    preset gave the same tracks at all four settings."""
    from mttjdt.data.camera_motion import read_gmc_file

    files = camera_files(gmc_dir, names)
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
        same = True
        for (key, c), (thresh, buffer) in zip(bytetrack_grid().items(), GRID):
            res = run_tracker(seq, c, use_pairs=False)
            if reference is not None:
                live = run_reference(seq, reference, thresh, buffer)
                same = same and _same_tracks(res, live)
                res = live
            row[f"bytetrack {key}"] = idf1(gt, res)
        if reference is not None:
            row["reference_equal"] = same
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
    reference = getattr(args, "reference_classes", None)
    print("ChainingX (mttjdt preset, paired boxes) vs ByteTrack (best of track_thresh 0.3/0.5 x buffer 10/30 per "
          "sequence) under real camera motion, no compensation given; IDF1 at IoU 0.5 (motmetrics)")
    print("ByteTrack: " + ("the live reference" if reference is not None else
                           "our bytetrack preset (equal to the reference frame by frame; --reference runs it live)"))
    print(f"{'sequence':20} {'frames':>6} {'obj/f':>6} {'cam px':>7} {'mttjdt':>8} {'ByteTrack':>9} {'setting':>9}"
          f" {'gain':>8}")
    rows = benchmark(args.camera_motion, names, cfg=cfg, progress=_print_row, reference=reference)
    gains = np.array([r["gain"] for r in rows])
    ours = np.array([r["mttjdt"] for r in rows])
    bt = np.array([r["bytetrack_best"] for r in rows])
    print(f"{'mean':20} {'':6} {'':6} {'':7} {ours.mean():8.4f} {bt.mean():9.4f} {'':>9} {gains.mean():+8.4f}")
    print(f"sequences: {len(rows)}, worse than ByteTrack on {int((gains < 0).sum())}, smallest gain "
          f"{gains.min():+.4f}")
    if reference is not None:
        print(f"our bytetrack preset gave the reference's tracks on {sum(r['reference_equal'] for r in rows)} of "
              f"{len(rows)} sequences (all four settings)")
    if args.csv:
        keys = list(rows[0])
        lines = [",".join(keys)] + [",".join(f"{r[k]:.6f}" if isinstance(r[k], float) else str(r[k]) for k in keys)
                                    for r in rows]
        atomic_write_text(args.csv, "\n".join(lines) + "\n")
    return 0

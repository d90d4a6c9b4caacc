"""scripts/tune_tracker.py on a constructed case: the ground truth cached as detections at score 0.45 plus one
stray box a frame at 0.35, apart from every object. The ``mttjdt`` preset (high 0.3, new track 0.3) starts a track on
the stray box, so it counts false positives; a birth threshold above 0.35 (or a first-association threshold above
it) removes that track's rows and costs no
true box, which the search must find on the tune split and the held-out table must
show."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mttjdt.data.synth import SynthConfig, generate_split
from mttjdt.data.visdrone import open_split
from mttjdt.infer.stream import CachedDetections, save_detection_cache

ROOT = Path(__file__).resolve().parents[2]
FRAMES = 12


def _iou_any(box, boxes):
    x1 = np.maximum(box[0], boxes[:, 0])
    y1 = np.maximum(box[1], boxes[:, 1])
    x2 = np.minimum(box[2], boxes[:, 2])
    y2 = np.minimum(box[3], boxes[:, 3])
    return bool(((x2 > x1) & (y2 > y1)).any())


def _cached_split(root: Path, seed: int) -> tuple[Path, Path]:
    data = root / f"data{seed}"
    generate_split(data, SynthConfig(num_sequences=1, num_frames=FRAMES, width=320, height=192, split_name="val",
                                     pixels_per_metre=(9.0, 11.0)), seed=seed, progress=False)
    caches = root / f"caches{seed}"
    caches.mkdir()
    for seq in open_split(data).sequences:
        rows = seq.annotations().rows  # (M, 10): frame, id, x, y, w, h, flag, category, trunc, occl
        allxyxy = np.c_[rows[:, 2:4], rows[:, 2:4] + rows[:, 4:6]]  # every box, ignored regions included
        stray = next(b for b in ([4, 4, 20, 20], [300, 4, 316, 20], [4, 172, 20, 188], [300, 172, 316, 188])
                     if not _iou_any(b, allxyxy))
        objs = rows[(rows[:, 7] >= 1) & (rows[:, 7] <= 10) & (rows[:, 6] == 1)]
        dets = []
        for f in range(1, FRAMES + 1):
            r = objs[objs[:, 0] == f]
            xyxy = np.c_[r[:, 2:4], r[:, 2:4] + r[:, 4:6]]  # (n, 4)
            prev = {int(i): b for i, b in zip(objs[objs[:, 0] == f - 1][:, 1],
                                             np.c_[objs[objs[:, 0] == f - 1][:, 2:4],
                                                   objs[objs[:, 0] == f - 1][:, 2:4]
                                                   + objs[objs[:, 0] == f - 1][:, 4:6]])}
            paired = np.stack([np.stack([prev.get(int(i), b), b]) for i, b in zip(r[:, 1], xyxy)] +
                              [np.array([stray, stray], float)])  # (n + 1, 2, 4): t-1, t
            scores = np.r_[np.full(len(r), 0.45), 0.35]
            classes = np.r_[r[:, 7], 4].astype(np.int64)  # VisDrone categories 1..10
            dets.append(CachedDetections(paired, scores, classes, np.ones(len(scores))))
        save_detection_cache(caches / f"{seq.name}.dets.npz", list(range(1, FRAMES + 1)), dets)
    return data, caches


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    root = tmp_path_factory.mktemp("tune_tracker")
    tune_data, tune_caches = _cached_split(root, 11)
    held_data, held_caches = _cached_split(root, 12)
    out = root / "out"
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / "tune_tracker.py"), "--out", str(out),
                        "--tune", str(tune_caches), str(tune_data),
                        "--heldout", "held", str(held_caches), str(held_data)],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    return out


def test_the_search_removes_the_stray_births(tuned):
    rec = json.loads((tuned / "chosen.json").read_text())
    grid = pd.read_csv(tuned / "grid.csv")
    first = grid.iloc[0]
    assert first["high_score_thresh"] == 0.3 and first["new_track_thresh"] == 0.3  # the preset, tried first
    assert first["FP"] >= FRAMES - 2  # the stray track, reported from its confirmation on
    c = {**rec["preset_values"], **rec["chosen"]}
    assert c["new_track_thresh"] > 0.35 or c["high_score_thresh"] >= 0.35
    # the stray track's rows go, nothing else moves
    assert rec["tune_chosen"]["FP"] <= rec["tune_preset"]["FP"] - (FRAMES - 2)
    assert rec["tune_chosen"]["FN"] == rec["tune_preset"]["FN"]
    assert rec["tune_chosen"]["MOTA"] > rec["tune_preset"]["MOTA"]
    assert rec["tune_chosen"]["MOTA"] == pytest.approx(grid["MOTA"].max(), abs=1e-5)
    # every score-threshold setting of the grid with low < high, plus the limits tried one at a time
    assert rec["settings_tried"] == len(grid) > 50


def test_the_heldout_gain_is_paired_by_sequence(tuned):
    h = pd.read_csv(tuned / "heldout.csv")
    assert list(h["split"]) == ["held"]
    assert h["FP_chosen"].iloc[0] <= h["FP_preset"].iloc[0] - (FRAMES - 2)
    assert h["FN_chosen"].iloc[0] == h["FN_preset"].iloc[0]
    assert h["MOTA_chosen"].iloc[0] > h["MOTA_preset"].iloc[0]


def test_missing_caches_are_an_error_not_a_traceback(tmp_path):
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / "tune_tracker.py"), "--out", str(tmp_path / "o"),
                        "--tune", str(tmp_path), str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 2 and "no detection caches" in p.stderr and "Traceback" not in p.stderr

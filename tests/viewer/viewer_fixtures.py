"""Helpers of the viewer tests: a hand-made 3-sequence VisDrone split (frames drawn with cv2), result rows and event tables for the viewer tests.

Nothing here depends on the synthetic benchmark, the tracker or the evaluator: every table is written by hand so
the expected counts are known exactly.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from mttjdt.data.visdrone import open_split, write_annotations, write_results

WIDTH, HEIGHT = 320, 192
NUM_FRAMES = 6
SEQUENCES = ("seq_a", "seq_b", "seq_c")
#: Objects of seq_a: id -> (category, x0, y0, vx, vy, w, h); object 3 is absent in frames 3-4.
OBJECTS = {1: (4, 20, 30, 12, 2, 24, 14), 2: (1, 200, 120, 8, -3, 8, 16), 3: (5, 100, 60, -5, 4, 30, 18)}
ABSENT = {3: (3, 4)}
IGNORED = (250, 10, 60, 40)  # x, y, w, h of an ignored region in every frame


def object_box(obj: int, t: int) -> tuple[float, float, float, float]:
    cat, x0, y0, vx, vy, w, h = OBJECTS[obj]
    return x0 + vx * (t - 1), y0 + vy * (t - 1), w, h


def gt_rows() -> np.ndarray:
    rows = []
    for t in range(1, NUM_FRAMES + 1):
        for obj, (cat, *_rest) in OBJECTS.items():
            if obj in ABSENT and ABSENT[obj][0] <= t <= ABSENT[obj][1]:
                continue
            rows.append([t, obj, *object_box(obj, t), 1, cat, 0, 0])
        rows.append([t, -1, *IGNORED, 0, 0, 0, 0])
    return np.asarray(rows, dtype=np.float64)


def draw_frame(t: int) -> np.ndarray:
    img = np.full((HEIGHT, WIDTH, 3), (70, 90, 60), dtype=np.uint8)
    cv2.line(img, (0, HEIGHT // 2), (WIDTH, HEIGHT // 2 + 10), (120, 120, 120), 6)
    for obj, (cat, *_rest) in OBJECTS.items():
        x, y, w, h = object_box(obj, t)
        colour = (40 * cat % 255, 200, 255 - 20 * cat)
        cv2.rectangle(img, (int(x), int(y)), (int(x + w), int(y + h)), colour, -1)
    return img


@pytest.fixture(scope="session")
def fake_split(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("split")
    for name in SEQUENCES:
        folder = root / "sequences" / name
        folder.mkdir(parents=True)
        for t in range(1, NUM_FRAMES + 1):
            cv2.imwrite(str(folder / f"{t:07d}.jpg"), draw_frame(t))
        (root / "annotations").mkdir(exist_ok=True)
        write_annotations(root / "annotations" / f"{name}.txt", gt_rows())
    return root


@pytest.fixture(scope="session")
def split(fake_split):
    return open_split(fake_split)


def result_rows() -> np.ndarray:
    """Tracker output for seq_a: GT objects 1 and 2 tracked with ids 11 and 12 (id 12 switches to 14 at
    frame 4), object 3 tracked as 13 when visible, plus a false positive (id 99) in frames 2 and 5."""
    rows = []
    for t in range(1, NUM_FRAMES + 1):
        for obj, (cat, *_rest) in OBJECTS.items():
            if obj in ABSENT and ABSENT[obj][0] <= t <= ABSENT[obj][1]:
                continue
            tid = {1: 11, 2: 12 if t < 4 else 14, 3: 13}[obj]
            rows.append([t, tid, *object_box(obj, t), 0.9, cat, -1, -1])
        if t in (2, 5):
            rows.append([t, 99, 150, 150, 20, 20, 0.4, 4, -1, -1])
    return np.asarray(rows, dtype=np.float64)


@pytest.fixture
def results_dir(tmp_path) -> Path:
    rows = result_rows()
    out = tmp_path / "pred"
    out.mkdir()
    boxes = rows[:, 2:6].copy()
    boxes[:, 2:] += boxes[:, :2]
    write_results(out / "seq_a.txt", rows[:, 0], rows[:, 1], boxes, rows[:, 6], rows[:, 7])
    tracker_events().to_csv(out / "seq_a.events.csv", index=False)
    return out


def _xyxy(obj: int, t: int) -> list[float]:
    x, y, w, h = object_box(obj, t)
    return [x, y, x + w, y + h]


def tracker_events() -> pd.DataFrame:
    """As ``mttjdt.tracking.events_to_frame`` gives them: births at frame 1, a low-score recovery of 11 at
    frames 3 and 5, a chain link, 13 lost at 3 and re-found at 5, a removal without a box."""
    rows = [
        (1, 11, "born", 0.9, *_xyxy(1, 1), ""),
        (1, 12, "born", 0.85, *_xyxy(2, 1), ""),
        (1, 13, "born", 0.8, *_xyxy(3, 1), ""),
        (2, 11, "matched", 0.9, *_xyxy(1, 2), "stage 1"),
        (3, 11, "recovered_low", 0.21, *_xyxy(1, 3), "stage 2"),
        (3, 12, "chain_linked", 0.7, *_xyxy(2, 3), ""),
        (3, 13, "lost", float("nan"), *_xyxy(3, 2), ""),
        (4, 14, "born", 0.88, *_xyxy(2, 4), ""),
        (5, 11, "recovered_low", 0.18, *_xyxy(1, 5), "stage 2"),
        (5, 13, "refound", 0.77, *_xyxy(3, 5), ""),
        (6, 12, "removed", float("nan"), float("nan"), float("nan"), float("nan"), float("nan"), ""),
    ]
    return pd.DataFrame(rows, columns=["frame", "track_id", "kind", "score", "x1", "y1", "x2", "y2", "detail"])


def eval_events() -> pd.DataFrame:
    """As ``mttjdt.eval.event_log`` gives them for :func:`result_rows` on seq_a's GT."""
    rows = []
    for t in range(1, NUM_FRAMES + 1):
        for obj in OBJECTS:
            if obj in ABSENT and ABSENT[obj][0] <= t <= ABSENT[obj][1]:
                continue
            tid = {1: 11, 2: 12 if t < 4 else 14, 3: 13}[obj]
            kind = "idsw" if (obj == 2 and t == 4) else "match"
            prev = 12 if kind == "idsw" else np.nan
            rows.append((t, kind, obj, tid, prev, OBJECTS[obj][0], *_xyxy(obj, t), 1.0))
        if t in (2, 5):
            rows.append((t, "fp", np.nan, 99, np.nan, 4, 150, 150, 170, 170, np.nan))
    rows.append((6, "miss", 3, np.nan, np.nan, 5, *_xyxy(3, 6), np.nan))
    return pd.DataFrame(
        rows, columns=["frame", "kind", "gt_id", "track_id", "prev_track_id", "category", "x1", "y1", "x2", "y2", "iou"]
    )


def paired_dets() -> dict:
    """Per-frame paired detections (t-1, t) for seq_a: every visible object, with its box one frame earlier."""
    from types import SimpleNamespace

    out = {}
    for t in range(1, NUM_FRAMES + 1):
        boxes, classes = [], []
        for obj, (cat, *_rest) in OBJECTS.items():
            if obj in ABSENT and ABSENT[obj][0] <= t <= ABSENT[obj][1]:
                continue
            boxes.append([_xyxy(obj, max(1, t - 1)), _xyxy(obj, t)])
            classes.append(cat)
        n = len(boxes)
        out[t] = SimpleNamespace(boxes_xyxy=np.asarray(boxes), scores=np.linspace(0.9, 0.2, n),
                                 classes=np.asarray(classes), id_scores=np.ones(n))
    return out

"""Dataset characteristics on a hand-made sequence with hand-computed values, and the CLI."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from mttjdt.cli import main
from mttjdt.data.characteristics import characteristics_from_rows, characterize, image_brightness

# frame,id,x,y,w,h,score,category,truncation,occlusion -- written out of order on purpose
ANN = """3,1,6,8,10,20,1,4,0,0
1,1,0,0,10,20,1,4,0,0
1,2,50,50,4,10,1,1,0,1
2,1,3,4,10,20,1,4,0,2
2,2,50,50,4,10,1,1,0,1
1,0,100,100,30,30,0,0,0,0
3,9,70,70,5,5,1,11,0,0
"""
# Objects (categories 1..10): id 1 (car) in frames 1-3, id 2 (pedestrian) in frames 1-2 -> 5 rows.
SIZE = (3 * 10 * 20 + 2 * 4 * 10) / 5  # 136
CENTER_MOVE = (5 + 5 + 0) / 3  # id 1 moves (3, 4) twice, id 2 stays
DENSITY = 5 / 3
BRIGHTNESS = (40 + 80 + 120) / 3  # grey frames
PEOPLE = 100 * 2 / 5
OCCLUSION = (0 + 2 + 0 + 1 + 1) / 5


def _make(root, name="seq"):
    seq_dir = root / "sequences" / name
    seq_dir.mkdir(parents=True)
    for t, v in enumerate((40, 80, 120), start=1):
        Image.fromarray(np.full((100, 160, 3), v, np.uint8)).save(seq_dir / f"{t:07d}.png")
    (root / "annotations").mkdir(exist_ok=True)
    (root / "annotations" / f"{name}.txt").write_text(ANN)
    return root


def test_hand_computed_values(tmp_path):
    df = characterize(_make(tmp_path / "split"), progress=False)
    r = df.loc["seq"]
    assert (r["frames"], r["objects"], r["tracks"]) == (3, 5, 2)
    assert r["size"] == pytest.approx(SIZE)
    assert r["center_move"] == pytest.approx(CENTER_MOVE)
    assert r["density"] == pytest.approx(DENSITY)
    assert r["brightness"] == pytest.approx(BRIGHTNESS)
    assert r["people"] == pytest.approx(PEOPLE) and r["vehicles"] == pytest.approx(100 - PEOPLE)
    assert r["occlusion"] == pytest.approx(OCCLUSION)
    assert r["SCDB"] == pytest.approx(SIZE * CENTER_MOVE * DENSITY * BRIGHTNESS)


def test_brightness_is_pillow_luma(tmp_path):
    p = tmp_path / "c.png"
    Image.fromarray(np.full((4, 4, 3), (200, 100, 0), np.uint8)).save(p)
    assert image_brightness(p) == pytest.approx(round((299 * 200 + 587 * 100) / 1000), abs=0.5)


def test_gaps_do_not_count_as_moves_and_empty_sequence():
    rows = np.array([[1, 7, 0, 0, 2, 2, 1, 4, 0, 0], [3, 7, 30, 40, 2, 2, 1, 4, 0, 0]], float)
    out = characteristics_from_rows(rows, 3, 50.0)
    assert math.isnan(out["center_move"]) and out["density"] == pytest.approx(2 / 3)
    empty = characteristics_from_rows(np.zeros((0, 10)), 4, 10.0)
    assert empty["objects"] == 0 and empty["density"] == 0 and math.isnan(empty["size"])


def test_folder_of_splits_and_cli_csv(tmp_path, capsys):
    root = tmp_path / "bench"
    _make(root / "train", "a")
    _make(root / "val", "b")
    df = characterize(root, progress=False)
    assert list(df["split"]) == ["train", "val"] and list(df.index) == ["a", "b"]
    csv = tmp_path / "out.csv"
    assert main(["characterize", str(root / "train"), "--csv", str(csv), "--no-progress"]) == 0
    assert "center_move" in capsys.readouterr().out
    back = pd.read_csv(csv, index_col="sequence")
    assert back.loc["a", "density"] == pytest.approx(DENSITY, rel=1e-5)


def test_cli_bad_input_is_one_line_error(tmp_path, capsys):
    assert main(["characterize", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "found neither" in err and "Traceback" not in err
    root = _make(tmp_path / "s")
    (root / "annotations" / "seq.txt").write_text("1,1,0,0,5\n")
    assert main(["characterize", str(root), "--no-progress"]) == 2
    assert "seq.txt:1: expected 10 comma-separated columns, got 5" in capsys.readouterr().err

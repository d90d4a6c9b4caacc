"""Detection files as published: MOTChallenge det.txt, VisDrone results, the project's 7/8/12-column form; the format
told by content; every bad line named with file and line in every format."""

from __future__ import annotations

import numpy as np
import pytest

from mttjdt.data.detections import detect_format, read_detections
from mttjdt.errors import InputError

# One good line of each format, and how to turn it into each kind of defect (column index, replacement).
GOOD = {
    "mttjdt": "1,-1,10.5,20,5,6,0.9",
    "mot": "1,-1,10.5,20,5,6,0.9,-1,-1,-1",
    "visdrone": "1,-1,10.5,20,5,6,0.9,4,-1,-1",
}
DEFECTS = {  # name: (function of the good line's fields, message)
    "nan": (lambda f: f[:3] + ["nan"] + f[4:], "expected finite numbers"),
    "inf": (lambda f: f[:6] + ["inf"] + f[7:], "expected finite numbers"),
    "text": (lambda f: f[:2] + ["ten"] + f[3:], "expected numbers, got 'ten'"),
    "w<=0": (lambda f: f[:4] + ["0"] + f[5:], "expected width and height > 0"),
    "w<0": (lambda f: f[:4] + ["-3"] + f[5:], "expected width and height > 0"),
    "h<=0": (lambda f: f[:5] + ["0"] + f[6:], "expected width and height > 0"),
    "frame<1": (lambda f: ["0"] + f[1:], "expected an integer frame number >= 1"),
    "frame not an integer": (lambda f: ["2.5"] + f[1:], "expected an integer frame number >= 1"),
    "too few columns": (lambda f: f[:6], "comma-separated columns"),
    "too many columns": (lambda f: f + ["1"] * (13 - len(f)), "comma-separated columns"),
}


def _write(path, lines):
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("fmt", list(GOOD))
@pytest.mark.parametrize("defect", list(DEFECTS))
@pytest.mark.parametrize("given", ["explicit", "auto"])
def test_every_defect_is_named_with_file_and_line_in_every_format(tmp_path, fmt, defect, given):
    make, message = DEFECTS[defect]
    bad = ",".join(make(GOOD[fmt].split(",")))
    p = _write(tmp_path / "d.txt", [GOOD[fmt], GOOD[fmt].replace("1,", "2,", 1), "", bad, GOOD[fmt]])
    with pytest.raises(InputError) as exc:
        read_detections(p, fmt if given == "explicit" else "auto")
    assert str(exc.value).startswith(f"{p}:4: "), str(exc.value)
    assert message in str(exc.value)
    assert exc.value.line == 4 and exc.value.path == p


@pytest.mark.parametrize("fmt, line, message", [
    ("mttjdt", "1,-1,1,2,3,4,0.9,12", "category"),
    ("mttjdt", "1,-1,1,2,3,4,0.9,1,5,5,0,5", "paired-box width and height"),
    ("mttjdt", "1,-1,1,2,3,4,0.9,1,5,5,5,-1", "paired-box width and height"),
    ("mttjdt", "1,-1,1,2,3,4,0.9,1,5", "expected 7, 8 or 12 comma-separated columns"),
    ("visdrone", "1,-1,1,2,3,4,0.9,-1,-1,-1", "expected a category id 0..11"),
    ("visdrone", "1,-1,1,2,3,4,0.9", "expected 8 to 10 comma-separated columns"),
])
def test_format_specific_defects(tmp_path, fmt, line, message):
    p = _write(tmp_path / "d.txt", [GOOD[fmt], line])
    with pytest.raises(InputError) as exc:
        read_detections(p, fmt)
    assert str(exc.value).startswith(f"{p}:2: ") and message in str(exc.value)


def test_format_by_content(tmp_path):
    cases = {
        "mttjdt": ["1,-1,1,2,3,4,0.9", "1,-1,1,2,3,4,0.9,3", "2,-1,1,2,3,4,0.9,3,1,2,3,4"],
        "mot": ["1,-1,1,2,3,4,0.9,-1,-1,-1"] * 2,
        "visdrone": ["1,-1,1,2,3,4,0.9,4,-1,-1", "2,7,1,2,3,4,0.9,1,0,1"],
    }
    for fmt, lines in cases.items():
        assert detect_format(_write(tmp_path / f"{fmt}.txt", lines)) == fmt
        assert read_detections(tmp_path / f"{fmt}.txt").format == fmt
    assert detect_format(_write(tmp_path / "empty.txt", [])) == "mttjdt"


@pytest.mark.parametrize("lines, where, says", [
    (["1,-1,1,2,3,4,0.9,2.5,-1,-1"], 1, "column 8 = '2.5'"),   # neither -1 nor a category
    (["1,-1,1,2,3,4,0.9,17,-1,-1"], 1, "column 8 = '17'"),
    (["1,-1,1,2,3,4,0.9,-1,-1,-1", "2,-1,1,2,3,4,0.9,-1,-1,-1", "3,-1,1,2,3,4,0.9,4,-1,-1"], 3, "on line 1"),  # mixed
])
def test_an_ambiguous_file_asks_for_format_in_one_line(tmp_path, lines, where, says):
    p = _write(tmp_path / "d.txt", lines)
    with pytest.raises(InputError) as exc:
        read_detections(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}:{where}: cannot tell the format") and "--format" in msg and says in msg
    assert "\n" not in msg
    read_detections(p, "mot")  # told, it reads: MOTChallenge ignores columns 8-10


def test_the_three_formats_give_the_same_detections(tmp_path):
    rng = np.random.default_rng(5)
    n = 200
    frames = rng.integers(1, 40, n)
    xywh = np.column_stack([rng.uniform(0, 900, (n, 2)), rng.uniform(3, 60, (n, 2))])
    scores = rng.uniform(0.05, 1, n)
    cats = rng.integers(1, 11, n)
    frames, cats, xywh, scores = frames.tolist(), cats.tolist(), xywh.tolist(), scores.tolist()  # Python floats
    seven = [f"{f},-1,{x!r},{y!r},{w!r},{h!r},{s!r}" for f, (x, y, w, h), s in zip(frames, xywh, scores)]
    mot = [line + ",-1,-1,-1" for line in seven]
    vis = [f"{f},{k},{x!r},{y!r},{w!r},{h!r},{s!r},{c},-1,-1"
           for k, (f, (x, y, w, h), s, c) in enumerate(zip(frames, xywh, scores, cats))]
    a = read_detections(_write(tmp_path / "a.txt", seven))
    b = read_detections(_write(tmp_path / "b.txt", mot))
    c = read_detections(_write(tmp_path / "c.txt", vis))
    assert (a.format, b.format, c.format) == ("mttjdt", "mot", "visdrone")
    xywh = np.asarray(xywh)
    want = np.column_stack([xywh[:, :2], xywh[:, :2] + xywh[:, 2:]])
    for d in (a, b, c):
        np.testing.assert_array_equal(d.frames, frames)
        np.testing.assert_array_equal(d.boxes_xyxy, want)
        np.testing.assert_array_equal(d.scores, scores)
        assert not d.has_pairs
    assert not a.has_category and not b.has_category
    np.testing.assert_array_equal(c.classes, cats)


def test_visdrone_ignored_regions_and_others_are_not_detections(tmp_path):
    p = _write(tmp_path / "v.txt", ["1,1,1,2,3,4,0.9,4,-1,-1", "1,0,1,2,30,40,0,0,-1,-1", "2,2,1,2,3,4,0.5,11,-1,-1",
                                    "3,3,5,5,3,4,0.7,1,-1,-1"])
    d = read_detections(p)
    assert d.classes.tolist() == [4, 1] and d.frames.tolist() == [1, 3]
    assert d.line_of(1) == 4  # a dropped row does not shift the line numbers


def test_paired_boxes_of_the_12_column_form(tmp_path):
    p = _write(tmp_path / "p.txt", ["1,-1,10,10,5,5,0.9,2", "2,-1,12,10,5,5,0.9,2,10,10,5,5"])
    d = read_detections(p)
    assert d.has_pairs and d.has_category
    assert np.isnan(d.prev_boxes_xyxy[0]).all()
    np.testing.assert_array_equal(d.prev_boxes_xyxy[1], [10, 10, 15, 15])

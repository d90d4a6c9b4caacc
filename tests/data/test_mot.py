"""MOTChallenge gt/det/seqinfo I/O: round trips, grouping in any order, and the bad-input messages."""

from __future__ import annotations

import numpy as np
import pytest

from mttjdt.data.mot import (
    SeqInfo,
    group_by_frame,
    read_det,
    read_gt,
    read_mot_results,
    read_seqinfo,
    visdrone_to_mot_gt,
    write_det,
    write_gt,
    write_mot_results,
    write_seqinfo,
)
from mttjdt.errors import InputError


def test_gt_round_trip_and_grouping(tmp_path):
    p = tmp_path / "gt.txt"
    boxes = np.array([[10, 20, 40, 60], [0, 0, 5.5, 6], [1, 1, 3, 3]])
    write_gt(p, frames=[2, 1, 1], ids=[4, 9, 3], boxes_xyxy=boxes, classes=[1, 3, 7],
             visibility=[0.5, 1.0, 0.25], considered=[1, 0, 1])
    assert p.read_text().splitlines() == ["1,3,1,1,2,2,1,7,0.25", "1,9,0,0,5.5,6,0,3,1", "2,4,10,20,30,40,1,1,0.5"]
    rows = read_gt(p)
    assert rows.shape == (3, 9)
    frames = group_by_frame(rows, num_frames=3)
    assert [f.frame for f in frames] == [1, 2, 3]
    assert frames[0].ids.tolist() == [3, 9] and frames[0].classes.tolist() == [7, 3]
    np.testing.assert_allclose(frames[0].boxes_xyxy, [[1, 1, 3, 3], [0, 0, 5.5, 6]])
    np.testing.assert_allclose(frames[1].visibility, [0.5])
    assert frames[2].boxes_xyxy.shape == (0, 4)


def test_mot15_style_gt_with_10_columns(tmp_path):
    p = tmp_path / "gt.txt"
    p.write_text("1,1,10,10,5,5,1,-1,-1,-1\n")
    assert read_gt(p)[0].tolist() == [1, 1, 10, 10, 5, 5, 1, -1, -1]


def test_det_round_trip_any_order(tmp_path):
    p = tmp_path / "det.txt"
    write_det(p, [3, 1], np.array([[0, 0, 10, 10], [5, 5, 7, 9]]), [0.25, 0.75])
    assert p.read_text().splitlines()[0] == "1,-1,5.00,5.00,2.00,4.00,0.7500,-1,-1,-1"
    rows = read_det(p)
    np.testing.assert_allclose(rows, [[1, -1, 5, 5, 2, 4, 0.75], [3, -1, 0, 0, 10, 10, 0.25]])
    frames = group_by_frame(rows)
    assert len(frames) == 3 and frames[1].boxes_xyxy.shape == (0, 4)
    np.testing.assert_allclose(frames[2].scores, [0.25])
    (tmp_path / "empty.txt").write_text("")
    assert read_det(tmp_path / "empty.txt").shape == (0, 7)


def test_results_round_trip(tmp_path):
    p = tmp_path / "res.txt"
    write_mot_results(p, [1, 1], [5, 2], np.array([[0, 0, 1, 1], [2, 2, 4, 4]]), [0.5, 0.6])
    rows = read_mot_results(p)
    assert rows[:, 1].tolist() == [2, 5]
    p.write_text("1,-1,0,0,1,1,0.5\n")
    with pytest.raises(InputError, match=r"res.txt:1: expected an integer track id >= 0, got -1"):
        read_mot_results(p)


@pytest.mark.parametrize(
    "line, message",
    [
        ("1,1,0,0,5", "expected 6 to 10 comma-separated columns, got 5"),
        ("1,x,0,0,5,5,1,1,1", "expected numbers, got 'x'"),
        ("1,1,0,0,5,inf,1,1,1", "expected finite numbers"),
        ("1,1,0,0,5,0,1,1,1", "expected width and height > 0"),
        ("0,1,0,0,5,5,1,1,1", "expected an integer frame number >= 1, got '0'"),
        ("1,-3,0,0,5,5,1,1,1", "expected an integer track id >= 0, got -3"),
        ("1,1,0,0,5,5,2,1,1", "expected the 'considered' flag 0 or 1, got 2"),
        ("1,1,0,0,5,5,1,1,1.5", "expected visibility in [0, 1], got 1.5"),
    ],
)
def test_bad_gt_lines(tmp_path, line, message):
    p = tmp_path / "gt.txt"
    p.write_text("1,1,0,0,5,5,1,1,1\n" + line + "\n")
    with pytest.raises(InputError) as exc:
        read_gt(p)
    assert str(exc.value).startswith(f"{p}:2: ") and message in str(exc.value)


def test_empty_gt_is_an_error(tmp_path):
    p = tmp_path / "gt.txt"
    p.write_text("")
    with pytest.raises(InputError, match="gt file is empty"):
        read_gt(p)
    assert read_gt(p, allow_empty=True).shape == (0, 9)


def test_seqinfo_round_trip_and_errors(tmp_path):
    p = tmp_path / "seqinfo.ini"
    info = SeqInfo(name="MOT17-02", frame_rate=30, seq_length=600, im_width=1920, im_height=1080)
    write_seqinfo(p, info)
    assert "frameRate=30\n" in p.read_text() and "imWidth=1920\n" in p.read_text()
    assert read_seqinfo(p) == info
    p.write_text("[Sequence]\nname=a\nframeRate=30\nseqLength=ten\nimWidth=4\nimHeight=4\n")
    with pytest.raises(InputError, match=r"seqinfo.ini: \[Sequence\] seqlength: expected an integer, got 'ten'"):
        read_seqinfo(p)
    p.write_text("[Sequence]\nname=a\nframeRate=30\nimWidth=4\nimHeight=4\n")
    with pytest.raises(InputError, match=r"\[Sequence\] has no 'seqlength'"):
        read_seqinfo(p)
    p.write_text("[Other]\nname=a\n")
    with pytest.raises(InputError, match=r"expected a \[Sequence\] section, got sections \['Other'\]"):
        read_seqinfo(p)
    p.write_text("no section header\n")
    with pytest.raises(InputError, match="not a valid ini file"):
        read_seqinfo(p)
    p.write_text("[Sequence]\nname=a\nframeRate=0\nseqLength=1\nimWidth=4\nimHeight=4\n")
    with pytest.raises(InputError, match="frame_rate must be > 0"):
        read_seqinfo(p)


def test_visdrone_to_mot_gt_drops_ignored_and_maps_occlusion():
    rows = np.array([
        [1, 0, 0, 0, 10, 10, 0, 0, 0, 0],   # ignored region: dropped
        [1, 5, 1, 2, 3, 4, 1, 4, 0, 0],
        [1, 6, 1, 2, 3, 4, 1, 1, 0, 1],
        [2, 6, 1, 2, 3, 4, 0, 1, 1, 2],
        [2, 7, 1, 2, 3, 4, 1, 11, 0, 0],   # others: dropped
    ])
    gt = visdrone_to_mot_gt(rows)
    assert gt[:, 1].tolist() == [5, 6, 6]
    assert gt[:, 8].tolist() == [1.0, 0.75, 0.25]
    assert gt[:, 7].tolist() == [4, 1, 1] and gt[:, 6].tolist() == [1, 1, 0]
    assert visdrone_to_mot_gt(np.zeros((0, 10))).shape == (0, 9)


def _mot_folder(root, n_images=3, seq_length=3):
    from PIL import Image

    from mttjdt.data.mot import SeqInfo, write_seqinfo

    (root / "img1").mkdir(parents=True)
    for t in range(1, n_images + 1):
        Image.new("RGB", (8, 8)).save(root / "img1" / f"{t:06d}.jpg")
    write_seqinfo(root / "seqinfo.ini", SeqInfo("s", 25, seq_length, 8, 8))
    return root


def test_open_mot_sequence(tmp_path):
    from mttjdt.data.mot import open_mot_sequence

    root = _mot_folder(tmp_path / "s")
    seq = open_mot_sequence(root)
    assert seq.info.frame_rate == 25 and len(seq.image_paths) == 3 and seq.gt is None and seq.det is None
    with pytest.raises(InputError, match="no ground truth"):
        open_mot_sequence(root, require_gt=True)
    (root / "gt").mkdir()
    write_gt(root / "gt" / "gt.txt", [1, 3], [1, 1], np.array([[0, 0, 2, 2], [1, 1, 3, 3]]))
    assert open_mot_sequence(root, require_gt=True).gt.shape == (2, 9)
    write_gt(root / "gt" / "gt.txt", [4], [1], np.array([[0, 0, 2, 2]]))
    with pytest.raises(InputError, match="gt rows reach frame 4, beyond seqLength=3"):
        open_mot_sequence(root)
    bad = _mot_folder(tmp_path / "b", n_images=2, seq_length=3)
    with pytest.raises(InputError, match="seqLength=3, but the folder has 2 .jpg images"):
        open_mot_sequence(bad)
    with pytest.raises(InputError, match="with a seqinfo.ini"):
        open_mot_sequence(tmp_path)

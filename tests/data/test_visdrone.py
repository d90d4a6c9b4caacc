"""VisDrone I/O: round trips, the real excerpt, any row order, and one clear error per kind of bad input."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from mttjdt.data.visdrone import (
    annotations_from_rows,
    load_annotations,
    open_split,
    read_annotation_rows,
    read_image,
    read_result_rows,
    write_annotations,
    write_results,
)
from mttjdt.errors import InputError


EXCERPT = Path("visdrone-annotation-excerpt") / "uav0000013_00000_v.excerpt.txt"

GOOD = "1,5,10,20,30,40,1,4,0,1\n1,0,100,100,50,50,0,0,0,0\n2,5,12,21,30,40,1,4,1,2\n1,7,0,0,5,6,1,11,0,0\n"


def test_real_excerpt_parses_in_file_order_and_groups_by_frame(real_data):
    excerpt = real_data / EXCERPT
    rows = read_annotation_rows(excerpt)
    assert rows.shape == (12, 10)
    assert rows[0].tolist() == [1, 0, 593, 43, 174, 190, 0, 0, 0, 0]  # first line as written
    ann = load_annotations(excerpt)
    assert ann.name == "uav0000013_00000_v.excerpt"
    assert ann.num_frames == 269
    f1 = ann.frame(1)
    # frame 1 has only the two ignored regions (ids 0 and 1), no objects
    assert f1.num_objects == 0
    np.testing.assert_allclose(f1.ignored_xyxy, [[593, 43, 767, 233], [489, 307, 530, 369]])
    f102 = ann.frame(102)
    assert f102.ids.tolist() == [25] and f102.classes.tolist() == [1] and f102.occlusion.tolist() == [1]
    np.testing.assert_allclose(f102.boxes_xyxy, [[579, 240, 599, 290]])
    assert ann.frame(50).num_objects == 0 and len(ann.frame(50).ignored_xyxy) == 0


def test_any_row_order_gives_same_grouping(tmp_path):
    lines = GOOD.splitlines()
    a = tmp_path / "a.txt"
    b = tmp_path / "b.txt"
    a.write_text("\n".join(lines) + "\n")
    b.write_text("\n".join(reversed(lines)) + "\n")
    fa, fb = load_annotations(a), load_annotations(b)
    for t in (1, 2):
        np.testing.assert_array_equal(fa.frame(t).boxes_xyxy, fb.frame(t).boxes_xyxy)
        np.testing.assert_array_equal(fa.frame(t).ids, fb.frame(t).ids)
    f1 = fa.frame(1)
    np.testing.assert_allclose(f1.boxes_xyxy, [[10, 20, 40, 60]])
    np.testing.assert_allclose(f1.others_xyxy, [[0, 0, 5, 6]])  # category 11 kept apart
    np.testing.assert_allclose(f1.ignore_regions_xyxy, [[100, 100, 150, 150], [0, 0, 5, 6]])
    assert fa.frame(2).truncation.tolist() == [1] and fa.frame(2).occlusion.tolist() == [2]


def test_annotation_round_trip(tmp_path):
    rows = np.array([[3, 2, 10.5, 20.25, 30, 40, 1, 4, 0, 1], [1, 1, 0, 0, 8, 9, 0, 0, 0, 0]])
    p = tmp_path / "seq.txt"
    write_annotations(p, rows)
    np.testing.assert_array_equal(read_annotation_rows(p), rows)
    assert p.read_text().splitlines()[1] == "1,1,0,0,8,9,0,0,0,0"  # integers written without decimals


def test_result_round_trip(tmp_path):
    p = tmp_path / "res.txt"
    boxes = np.array([[10, 20, 40, 60], [0, 0, 1.5, 2.5]])
    write_results(p, [2, 1], [7, 3], boxes, [0.9, 0.5], [4, 1])
    assert p.read_text().splitlines() == ["1,3,0.00,0.00,1.50,2.50,0.5000,1,-1,-1",
                                          "2,7,10.00,20.00,30.00,40.00,0.9000,4,-1,-1"]
    rows = read_result_rows(p)
    np.testing.assert_allclose(rows[:, 2:6], [[0, 0, 1.5, 2.5], [10, 20, 30, 40]])
    empty = tmp_path / "empty.txt"
    write_results(empty, [], [], np.zeros((0, 4)), [], [])
    assert read_result_rows(empty).shape == (0, 10)


@pytest.mark.parametrize(
    "line, message",
    [
        ("1,5,10,20,30,40,1,4,0", "expected 10 comma-separated columns, got 9"),
        ("1,5,10,20,30,40,1,4,0,1,7", "expected 10 comma-separated columns, got 11"),
        ("1,5,ten,20,30,40,1,4,0,1", "expected numbers, got 'ten'"),
        ("1,5,10,nan,30,40,1,4,0,1", "expected finite numbers, got NaN or inf"),
        ("1,5,10,20,0,40,1,4,0,1", "expected width and height > 0, got w=0 h=40"),
        ("1,5,10,20,30,-2,1,4,0,1", "expected width and height > 0, got w=30 h=-2"),
        ("1,5,10,20,30,40,1,12,0,1", "expected a category id 0..11, got '12'"),
        ("0,5,10,20,30,40,1,4,0,1", "expected an integer frame number >= 1, got '0'"),
        ("1.5,5,10,20,30,40,1,4,0,1", "expected an integer frame number >= 1, got '1.5'"),
    ],
)
def test_malformed_line_names_file_line_and_expectation(tmp_path, line, message):
    p = tmp_path / "seq.txt"
    p.write_text("1,1,1,1,5,5,1,1,0,0\n\n" + line + "\n")
    with pytest.raises(InputError) as exc:
        read_annotation_rows(p)
    assert str(exc.value).startswith(f"{p}:3: ")  # blank line 2 counted, the bad line is 3
    assert message in str(exc.value)
    assert exc.value.line == 3 and exc.value.path == p


def test_empty_and_missing_and_binary_annotation_files(tmp_path):
    p = tmp_path / "empty.txt"
    p.write_text("\n")
    with pytest.raises(InputError, match="annotation file is empty"):
        read_annotation_rows(p)
    assert read_annotation_rows(p, allow_empty=True).shape == (0, 10)
    with pytest.raises(InputError, match="file not found"):
        read_annotation_rows(tmp_path / "nope.txt")
    b = tmp_path / "bin.txt"
    b.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(InputError, match="not a text file"):
        read_annotation_rows(b)


def test_result_file_accepts_8_columns_and_rejects_bad(tmp_path):
    p = tmp_path / "r.txt"
    p.write_text("1,3,0,0,5,5,0.5,4\n")
    assert read_result_rows(p)[0].tolist() == [1, 3, 0, 0, 5, 5, 0.5, 4, -1, -1]
    p.write_text("1,3,0,0,5,5,0.5\n")
    with pytest.raises(InputError, match=r"r.txt:1: expected 8 to 10 comma-separated columns, got 7"):
        read_result_rows(p)


def test_open_split_reads_sequences_and_sizes(make_split):
    root = make_split({"a": (3, (32, 16), GOOD), "b": (2, (20, 10), "1,1,0,0,4,4,1,1,0,0\n")})
    split = open_split(root)
    assert split.names == ["a", "b"] and len(split) == 2
    a = split["a"]
    assert (a.width, a.height, a.num_frames) == (32, 16, 3)
    assert a.image(2).shape == (16, 32, 3)
    assert a.annotations().frame(1).ids.tolist() == [5]
    with pytest.raises(KeyError):
        split["zzz"]


def test_sequence_without_annotations(make_split):
    root = make_split({"a": (2, (16, 16), None)})
    with pytest.raises(InputError, match=r"sequence a has no annotation file \(expected .*annotations/a.txt\)"):
        open_split(root)
    split = open_split(root, require_annotations=False)
    assert split["a"].annotation_path is None
    with pytest.raises(InputError, match="has no annotation file"):
        split["a"].annotations()


def test_frames_of_different_sizes(make_split):
    root = make_split({"a": (2, (16, 16), GOOD)})
    from PIL import Image

    Image.new("RGB", (17, 16)).save(root / "sequences" / "a" / "0000003.jpg")
    with pytest.raises(InputError, match=r"0000003.jpg: frame size 17x16 differs from the first frame's 16x16"):
        open_split(root)


def test_missing_and_unreadable_images(make_split, tmp_path):
    root = make_split({"a": (2, (16, 16), GOOD)})
    bad = root / "sequences" / "a" / "0000003.jpg"
    bad.write_bytes(b"not a jpeg")
    with pytest.raises(InputError, match=r"0000003.jpg: unreadable image"):
        open_split(root)
    with pytest.raises(InputError, match="unreadable image"):
        read_image(bad)
    with pytest.raises(InputError, match="image not found"):
        read_image(tmp_path / "missing.jpg")
    empty_seq = root / "sequences" / "b"
    empty_seq.mkdir()
    bad.unlink()
    with pytest.raises(InputError, match=r"sequences/b: no frame images"):
        open_split(root)


def test_not_a_split_and_stray_files(make_split, tmp_path):
    with pytest.raises(InputError, match="expected a VisDrone split folder with a 'sequences/' subfolder"):
        open_split(tmp_path)
    root = make_split({"a": (1, (8, 8), "1,1,0,0,4,4,1,1,0,0\n")})
    (root / "sequences" / "README").write_text("x")
    with pytest.warns(UserWarning, match="not a sequence folder, skipped"):
        assert open_split(root).names == ["a"]
    with pytest.raises(InputError, match=r"unknown sequence\(s\) \['q'\]"), pytest.warns(UserWarning):
        open_split(root, sequences=["q"])


def test_annotations_beyond_last_image_warn(make_split):
    root = make_split({"a": (2, (16, 16), "5,1,0,0,4,4,1,1,0,0\n")})
    seq = open_split(root)["a"]
    with pytest.warns(UserWarning, match="annotations reach frame 5 but the sequence has 2 images"):
        ann = seq.annotations()
    assert ann.num_frames == 5


def test_empty_rows_give_empty_frames():
    ann = annotations_from_rows("x", np.zeros((0, 10)), num_frames=3)
    assert ann.num_frames == 3 and len(ann.frames()) == 3
    f = ann.frame(2)
    assert f.boxes_xyxy.shape == (0, 4) and f.ignore_regions_xyxy.shape == (0, 4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ann.object_rows.shape == (0, 10)


def test_write_results_never_prints_negative_zero(tmp_path):
    import numpy as np

    from mttjdt.data.visdrone import write_results

    p = tmp_path / "r.txt"
    write_results(p, [1], [3], np.array([[-1e-7, 2.004, 10.0, 12.0]]), [0.5], [4])
    assert p.read_text() == "1,3,0.00,2.00,10.00,10.00,0.5000,4,-1,-1\n"

"""``mttjdt track-dets`` and ``mttjdt bench tracker`` as a user meets them."""

import numpy as np
import pytest

from mttjdt.cli import main
from mttjdt.data.visdrone import read_result_rows
from mttjdt.tracking import ChainingXTracker, preset


def write(path, lines):
    path.write_text("\n".join(lines) + "\n")
    return path


def walk_lines(n, x0=100, y=100, cat=None, paired=False, skip=()):
    out = []
    for t in range(1, n + 1):
        if t in skip:
            continue
        x = x0 + 3 * (t - 1)
        line = f"{t},-1,{x},{y},30,30,0.9"
        if cat is not None:
            line += f",{cat}"
            if paired and t > 1:
                line += f",{x - 3},{y},30,30"
        out.append(line)
    return out


def test_file_in_file_out(tmp_path, capsys):
    dets = write(tmp_path / "seq.txt", walk_lines(6, cat=4) + walk_lines(6, y=400, cat=1))
    out = tmp_path / "res" / "seq.txt"
    assert main(["track-dets", "--dets", str(dets), "--out", str(out)]) == 0
    rows = read_result_rows(out)
    assert rows.shape == (12, 10)
    assert sorted(set(rows[:, 1].astype(int))) == [1, 2]
    assert set(rows[rows[:, 3] == 100, 7].astype(int)) == {4}  # category carried through
    np.testing.assert_array_equal(rows[:, 8:], -1)
    assert "seq: 6 frames, 12 detections, 2 tracks" in capsys.readouterr().out


def test_output_equals_library_call(tmp_path):
    rng = np.random.default_rng(0)
    lines, per_frame = [], []
    for t in range(1, 16):
        n = 8
        xy = np.column_stack([np.arange(n) * 60.0 + 2 * t, np.full(n, 50.0)]) + rng.normal(0, 0.5, (n, 2))
        s = rng.uniform(0.2, 0.95, n)
        per_frame.append((xy, s))
        lines += [f"{t},-1,{x:.3f},{y:.3f},20,20,{sc:.3f}" for (x, y), sc in zip(xy, s)]
    dets = write(tmp_path / "a.txt", lines)
    out = tmp_path / "a_out.txt"
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--preset", "bytetrack",
                 "--set", "track_buffer=5"]) == 0
    rows = read_result_rows(out)
    tr = ChainingXTracker(preset("bytetrack", track_buffer=5))
    expect = 0
    for t, (xy, s) in enumerate(per_frame, start=1):
        xy, s = np.round(xy, 3), np.round(s, 3)
        o = tr.update(np.concatenate([xy, xy + 20], 1), s)
        got = rows[rows[:, 0] == t]
        assert sorted(got[:, 1].astype(int).tolist()) == sorted(o.ids.tolist())
        expect += len(o)
    assert len(rows) == expect


def test_empty_frames_advance_the_tracker(tmp_path):
    # frames 7..20 have no detection: with a 10-frame buffer the object at frame 21 gets a new id
    lines = walk_lines(6) + [f"21,-1,160,100,30,30,0.9", f"22,-1,163,100,30,30,0.9"]
    dets = write(tmp_path / "s.txt", lines)
    out = tmp_path / "o.txt"
    assert main(["track-dets", "--dets", str(dets), "--out", str(out)]) == 0
    rows = read_result_rows(out)
    assert set(rows[rows[:, 0] <= 6, 1].astype(int)) == {1}
    assert set(rows[rows[:, 0] >= 21, 1].astype(int)) == {2}


def test_num_frames_and_frame_rate(tmp_path):
    lines = walk_lines(6) + ["20,-1,157,100,30,30,0.9", "21,-1,160,100,30,30,0.9"]
    dets = write(tmp_path / "s.txt", lines)
    out = tmp_path / "o.txt"
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--frame-rate", "60",
                 "--num-frames", "30"]) == 0
    rows = read_result_rows(out)
    assert set(rows[:, 1].astype(int)) == {1}  # buffer 20 frames at 60 fps bridges the gap
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--num-frames", "10"]) == 2


def test_folder_in_folder_out_with_paired_boxes_and_events(tmp_path):
    d = tmp_path / "dets"
    d.mkdir()
    write(d / "uav1.txt", walk_lines(5, cat=2, paired=True))
    write(d / "uav2.txt", walk_lines(4, cat=3, paired=True, skip=(2,)))
    (d / "notes.md").write_text("not a sequence")
    out = tmp_path / "out"
    assert main(["track-dets", "--dets", str(d), "--out", str(out), "--events"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["uav1.events.csv", "uav1.txt", "uav2.events.csv", "uav2.txt"]
    assert len(read_result_rows(out / "uav1.txt")) == 5
    events = (out / "uav2.events.csv").read_text().splitlines()
    assert events[0] == "frame,track_id,kind,score,x1,y1,x2,y2,detail"
    assert any(",lost," in e for e in events) and any(",refound," in e for e in events)


def test_camera_motion_file(tmp_path):
    # the camera pans 40 px per frame: static object moves in the image; the GMC file lets the tracker follow
    lines = [f"{t},-1,{100 + 40 * (t - 1)},100,30,30,0.9" for t in range(1, 8)]
    dets = write(tmp_path / "pan.txt", lines)
    gmc = write(tmp_path / "GMC-pan.txt", [f"{i}\t1\t0\t{0 if i == 0 else 40}\t0\t1\t0" for i in range(7)])
    out = tmp_path / "o.txt"
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--set", "chain_mode=none"]) == 0
    assert read_result_rows(out)[:, 0].tolist() == [1]  # no overlap from frame to frame: nothing is tracked
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--set", "chain_mode=none",
                 "--gmc", str(gmc)]) == 0
    rows = read_result_rows(out)
    assert rows[:, 0].tolist() == list(range(1, 8)) and set(rows[:, 1].astype(int)) == {1}


@pytest.mark.parametrize("line, message", [
    ("1,-1,1,2,3", "expected 7, 8 or 12 comma-separated columns"),
    ("1,-1,1,2,3,4,0.9,1,5,5,5", "expected 7, 8 or 12 comma-separated columns"),
    ("1,-1,1,2,x,4,0.9", "expected numbers"),
    ("0,-1,1,2,3,4,0.9", "frame number"),
    ("1,-1,1,2,0,4,0.9", "width and height"),
    ("1,-1,1,2,3,4,0.9,12", "category"),
    ("1,-1,1,2,3,4,0.9,1,5,5,0,5", "paired-box width and height"),
])
def test_bad_lines_name_file_and_line(tmp_path, capsys, line, message):
    dets = write(tmp_path / "bad.txt", ["1,-1,10,10,5,5,0.9", "", line])
    assert main(["track-dets", "--dets", str(dets), "--out", str(tmp_path / "o.txt")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {dets}:3: ") and message in err
    assert not (tmp_path / "o.txt").exists()


def test_bad_arguments(tmp_path, capsys):
    dets = write(tmp_path / "s.txt", walk_lines(2))
    assert main(["track-dets", "--dets", str(tmp_path / "missing.txt"), "--out", str(tmp_path / "o")]) == 2
    assert main(["track-dets", "--dets", str(dets), "--out", str(tmp_path / "o"), "--set", "nope=1"]) == 2
    assert main(["track-dets", "--dets", str(dets), "--out", str(tmp_path / "o"), "--set", "chain_mode=x"]) == 2
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["track-dets", "--dets", str(empty), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all(e.startswith("error: ") for e in err)


def test_empty_detection_file(tmp_path):
    dets = write(tmp_path / "s.txt", [])
    out = tmp_path / "o.txt"
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--num-frames", "5"]) == 0
    assert out.read_text() == ""


def test_bench_tracker_prints_numbers(capsys):
    assert main(["bench", "tracker", "--sizes", "20,40", "--frames", "3", "--warmup", "1", "--repeat", "1",
                 "--no-reference"]) == 0
    out = capsys.readouterr().out
    assert "reference not available" in out
    rows = [line.split() for line in out.splitlines() if line.strip() and line.split()[0].isdigit()]
    assert len(rows) == 2 and all(float(r[1]) > 0 for r in rows)

"""``mttjdt track-dets`` and ``mttjdt bench tracker`` as a user meets them."""

import json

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
        got = rows[rows[:, 0] == t]  # (K, 8): frame, id, x, y, w, h, score, category
        got = got[np.argsort(got[:, 1])]
        order = np.argsort(o.ids)
        assert got[:, 1].astype(int).tolist() == np.asarray(o.ids)[order].tolist()
        # the written boxes (x, y, w, h at 2 decimals) and scores (4 decimals) are the library's
        b = np.asarray(o.boxes_xyxy)[order]  # (K, 4) xyxy
        np.testing.assert_allclose(got[:, 2:6], np.column_stack([b[:, :2], b[:, 2:] - b[:, :2]]), atol=0.0051)
        np.testing.assert_allclose(got[:, 6], np.asarray(o.scores)[order], atol=5.1e-5)
        expect += len(o)
    assert len(rows) == expect > 0


def test_empty_frames_advance_the_tracker(tmp_path):
    # frames 7..20 have no detection: with a 10-frame buffer the object at frame 21 gets a new id
    lines = walk_lines(6) + [f"21,-1,160,100,30,30,0.9", f"22,-1,163,100,30,30,0.9"]
    dets = write(tmp_path / "s.txt", lines)
    out = tmp_path / "o.txt"
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--set", "track_buffer=10"]) == 0
    rows = read_result_rows(out)
    assert set(rows[rows[:, 0] <= 6, 1].astype(int)) == {1}
    assert set(rows[rows[:, 0] >= 21, 1].astype(int)) == {2}


def test_num_frames_and_frame_rate(tmp_path):
    lines = walk_lines(6) + ["20,-1,157,100,30,30,0.9", "21,-1,160,100,30,30,0.9"]
    dets = write(tmp_path / "s.txt", lines)
    out = tmp_path / "o.txt"
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--frame-rate", "60",
                 "--num-frames", "30", "--set", "track_buffer=10"]) == 0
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
    assert sorted(p.name for p in out.iterdir()) == ["uav1.events.csv", "uav1.meta.json", "uav1.txt",
                                                     "uav2.events.csv", "uav2.meta.json", "uav2.txt"]
    meta = json.loads((out / "uav1.meta.json").read_text())
    assert meta["camera_motion"]["source"] == "paired" and meta["frames"] == 5
    assert len(read_result_rows(out / "uav1.txt")) == 5
    events = (out / "uav2.events.csv").read_text().splitlines()
    assert events[0] == "frame,track_id,kind,score,x1,y1,x2,y2,detail"
    assert any(",lost," in e for e in events) and any(",refound," in e for e in events)


def test_camera_motion_file(tmp_path, capsys):
    # the camera pans 40 px per frame: static object moves in the image; the GMC file lets the tracker follow
    lines = [f"{t},-1,{100 + 40 * (t - 1)},100,30,30,0.9" for t in range(1, 8)]
    dets = write(tmp_path / "pan.txt", lines)
    gmc = write(tmp_path / "motion.txt", [f"{i}\t1\t0\t{0 if i == 0 else 40}\t0\t1\t0" for i in range(7)])
    out = tmp_path / "o.txt"
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--set", "chain_mode=none"]) == 0
    rows = read_result_rows(out)
    # no overlap from frame to frame and one object (too few to estimate the motion from): nothing is tracked --
    # each frame's detection is a new track (reported in its first frame, the preset's report_new_min_score)
    assert rows[:, 0].tolist() == list(range(1, 8)) and len(set(rows[:, 1].astype(int))) == 7
    assert "camera motion: detections" in capsys.readouterr().out
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--set", "chain_mode=none",
                 "--camera-motion", str(gmc)]) == 0
    rows = read_result_rows(out)
    assert rows[:, 0].tolist() == list(range(1, 8)) and set(rows[:, 1].astype(int)) == {1}
    assert json.loads((tmp_path / "o.meta.json").read_text())["camera_motion"]["file"] == str(gmc)
    # the same file named GMC-<sequence>.txt beside the detections is found without being asked for
    (tmp_path / "GMC-pan.txt").write_text(gmc.read_text())
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--set", "chain_mode=none"]) == 0
    assert set(read_result_rows(out)[:, 1].astype(int)) == {1}
    assert f"camera motion: file, found {tmp_path / 'GMC-pan.txt'}" in capsys.readouterr().out
    # ... and --camera-motion none does without it (the old --gmc name still works)
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--camera-motion", "none"]) == 0
    assert len(set(read_result_rows(out)[:, 1].astype(int))) == 7
    assert main(["track-dets", "--dets", str(dets), "--out", str(out), "--camera-motion", "none",
                 "--gmc", str(gmc)]) == 0
    assert set(read_result_rows(out)[:, 1].astype(int)) == {1}


@pytest.mark.parametrize("lines, message", [
    (["0 1 0 0 0 1 0", "1 1 0 40"], "expected 7 values"),
    (["0 1 0 0 0 1 0", "1 1 0 x 0 1 0"], "expected numbers"),
    (["0 1 0 0 0 1 0", "1 1 0 40 0 1 0", "1 1 0 40 0 1 0"], "given twice"),
    (["0 1 0 0 0 1 0", "1 1 0 40 0 1 0", "2 1 0 40 0 1 0"], "no motion for frame index 3"),
])
def test_a_bad_camera_motion_file_is_one_error_naming_file_and_line_and_nothing_is_written(tmp_path, capsys, lines,
                                                                                           message):
    dets = write(tmp_path / "pan.txt", [f"{t},-1,{100 + 40 * (t - 1)},100,30,30,0.9" for t in range(1, 5)])
    gmc = write(tmp_path / "GMC-pan.txt", lines)
    out = tmp_path / "o.txt"
    assert main(["track-dets", "--dets", str(dets), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and str(gmc) in err and "Traceback" not in err
    if "values" in message or "numbers" in message or "twice" in message:
        assert f"{gmc}:{len(lines)}" in err  # the line
    assert not out.exists() and not (tmp_path / "o.meta.json").exists()


def test_a_motion_file_past_the_known_sequence_length_is_an_error(tmp_path, capsys):
    dets = write(tmp_path / "pan.txt", [f"{t},-1,100,100,30,30,0.9" for t in range(1, 4)])
    gmc = write(tmp_path / "m.txt", [f"{i} 1 0 0 0 1 0" for i in range(6)])
    assert main(["track-dets", "--dets", str(dets), "--out", str(tmp_path / "o.txt"), "--num-frames", "4",
                 "--camera-motion", str(gmc)]) == 2
    assert "past the sequence's 4 frames" in capsys.readouterr().err
    # without a known length the detections end early and the file's later frames are not needed
    assert main(["track-dets", "--dets", str(dets), "--out", str(tmp_path / "o.txt"), "--camera-motion",
                 str(gmc)]) == 0


def test_frames_give_the_camera_motion_and_missing_images_fall_back_to_the_boxes(tmp_path, capsys):
    """A textured picture panned 12 px a frame, one static object: from the frames the tracker follows it with one
    identity; with the last two images missing, that is said once and the boxes take over."""
    import cv2

    rng = np.random.default_rng(0)
    world = cv2.GaussianBlur((rng.random((400, 900)) * 255).astype(np.uint8), (0, 0), 2.0)
    frames = tmp_path / "frames" / "pan"
    frames.mkdir(parents=True)
    n = 8
    for t in range(1, n + 1):
        x0 = 300 - 12 * (t - 1)  # the view moves right: the scene moves 12 px left... of x0 to the right
        cv2.imwrite(str(frames / f"{t:07d}.png"), world[50:290, x0:x0 + 320])
    # the object is painted on the ground at world x = 420: in view at 420 - x0
    lines = [f"{t},-1,{420 - (300 - 12 * (t - 1))},100,10,10,0.9" for t in range(1, n + 1)]
    dets = write(tmp_path / "pan.txt", lines)
    out = tmp_path / "o.txt"
    base = ["track-dets", "--dets", str(dets), "--out", str(out), "--set", "chain_mode=none"]
    assert main(base + ["--camera-motion", "none"]) == 0
    assert len(set(read_result_rows(out)[:, 1].astype(int))) > 1  # 10 px boxes 12 px apart: lost without motion
    assert main(base + ["--frames", str(tmp_path / "frames")]) == 0
    assert "camera motion: frames" in capsys.readouterr().out
    assert set(read_result_rows(out)[:, 1].astype(int)) == {1}
    for t in (n - 1, n):
        (frames / f"{t:07d}.png").unlink()
    assert main(base + ["--camera-motion", "frames", "--frames", str(tmp_path / "frames")]) == 0
    printed = capsys.readouterr().out
    assert printed.count("has no image") == 1 and "frame 7 has no image" in printed
    meta = json.loads((tmp_path / "o.meta.json").read_text())["camera_motion"]
    assert meta["source"] == "frames" and meta["frames_without_image"] == 2
    assert main(base + ["--camera-motion", "frames"]) == 2  # frames asked without --frames
    assert "--frames" in capsys.readouterr().err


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
                 "--no-reference", "--whole-frames", "0"]) == 0
    out = capsys.readouterr().out
    assert "reference not available" in out
    rows = [line.split() for line in out.splitlines() if line.strip() and line.split()[0].isdigit()]
    assert len(rows) == 2 and all(float(r[1]) > 0 for r in rows)
    assert "whole process" not in out


def test_bench_tracker_whole_process(capsys):
    assert main(["bench", "tracker", "--no-per-frame", "--whole-frames", "12", "--whole-dets", "30", "--repeat", "1",
                 "--no-reference"]) == 0
    out = capsys.readouterr().out
    assert "whole process: 12 frames x" in out and "fresh process each" in out
    line = next(x for x in out.splitlines() if "mttjdt track-dets --preset bytetrack" in x)
    assert float(line.split(":")[1].split()[0]) > 0  # seconds
    assert "dets/frame" not in out  # --no-per-frame


# ------------------------------------------------------------------------ detection files as published (issue 13)
def _scene(seed=3, frames=25, objects=6):
    """Detections of objects walking on a grid, ``[(frame, x, y, w, h, score)]`` as Python floats."""
    rng = np.random.default_rng(seed)
    out = []
    for t in range(1, frames + 1):
        for k in range(objects):
            if rng.random() < 0.1:
                continue  # a miss
            x = 40.0 + 70 * k + 2.5 * t + rng.normal(0, 0.4)
            y = 60.0 + 15 * (k % 3) + rng.normal(0, 0.4)
            out.append((t, round(x, 2), round(y, 2), 24.0, 30.0, round(float(rng.uniform(0.2, 0.95)), 3)))
    return out


def _tracks(path, mot=False):
    """{(frame, id): (x, y, w, h, score)} of a result file (VisDrone or MOTChallenge columns)."""
    rows = np.loadtxt(path, delimiter=",", ndmin=2)
    return {(int(r[0]), int(r[1])): tuple(np.round(r[2:7], 4)) for r in rows}


@pytest.mark.parametrize("preset_name", ["mttjdt", "bytetrack"])
def test_mot_det_txt_and_visdrone_files_track_like_the_7_column_form(tmp_path, preset_name):
    dets = _scene()
    seven = write(tmp_path / "seven.txt", [f"{t},-1,{x},{y},{w},{h},{s}" for t, x, y, w, h, s in dets])
    mot = write(tmp_path / "mot.txt", [f"{t},-1,{x},{y},{w},{h},{s},-1,-1,-1" for t, x, y, w, h, s in dets])
    vis = write(tmp_path / "vis.txt", [f"{t},{k},{x},{y},{w},{h},{s},1,-1,-1" for k, (t, x, y, w, h, s) in
                                       enumerate(dets)])
    outs = {}
    runs = (("seven", "auto"), ("mot", "auto"), ("vis", "auto"), ("mot_told", "mot"), ("vis_told", "visdrone"))
    for name, fmt in runs:
        src = {"seven": seven, "mot": mot, "vis": vis, "mot_told": mot, "vis_told": vis}[name]
        out = tmp_path / "out" / f"{name}.txt"
        assert main(["track-dets", "--dets", str(src), "--out", str(out), "--preset", preset_name,
                     "--format", fmt]) == 0
        outs[name] = out
    want = _tracks(outs["seven"])
    assert len(want) > 50
    for name in ("mot", "vis", "mot_told", "vis_told"):
        assert _tracks(outs[name]) == want, name
    # MOTChallenge input gives MOTChallenge results (columns 8-10 = -1), VisDrone input VisDrone ones (category)
    assert outs["mot"].read_text().splitlines()[0].endswith(",-1,-1,-1")
    assert all(line.split(",")[7] == "1" for line in outs["vis"].read_text().splitlines())


def _mot_sequence(root, name, dets, frame_rate, seq_length, size=(1920, 1080)):
    seq = root / name
    (seq / "det").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text(f"[Sequence]\nname={name}\nimDir=img1\nframeRate={frame_rate}\n"
                                     f"seqLength={seq_length}\nimWidth={size[0]}\nimHeight={size[1]}\nimExt=.jpg\n")
    write(seq / "det" / "det.txt", [f"{t},-1,{x},{y},{w},{h},{s},-1,-1,-1" for t, x, y, w, h, s in dets])
    return seq


def test_motchallenge_sequence_folders_with_seqinfo(tmp_path, capsys):
    # one object, seen on frames 1-5 and 21-25: a 15-frame gap. At 60 fps (seqinfo) a buffer of 10 frames becomes 20
    # and bridges it; at 30 fps it does not.
    walk = [(t, 100.0 + 2 * t, 100.0, 30.0, 30.0, 0.9) for t in list(range(1, 6)) + list(range(21, 26))]
    root = tmp_path / "MOT"
    _mot_sequence(root, "SEQ-60", walk, 60, 40)
    _mot_sequence(root, "SEQ-30", walk, 30, 40)
    out = tmp_path / "res"
    ten = ["--set", "track_buffer=10"]
    assert main(["track-dets", "--dets", str(root), "--out", str(out)] + ten) == 0
    printed = capsys.readouterr().out
    assert "SEQ-60: 40 frames" in printed and "1920x1080 at 60 fps" in printed
    assert sorted(p.name for p in out.iterdir()) == ["SEQ-30.meta.json", "SEQ-30.txt", "SEQ-60.meta.json",
                                                     "SEQ-60.txt"]
    ids60 = {k[1] for k in _tracks(out / "SEQ-60.txt")}
    ids30 = {k[1] for k in _tracks(out / "SEQ-30.txt")}
    assert len(ids60) == 1 and len(ids30) == 2
    # one sequence folder, or its det.txt, work too; --frame-rate overrides seqinfo.ini
    assert main(["track-dets", "--dets", str(root / "SEQ-60"), "--out", str(tmp_path / "one.txt")] + ten) == 0
    assert _tracks(tmp_path / "one.txt") == _tracks(out / "SEQ-60.txt")
    assert main(["track-dets", "--dets", str(root / "SEQ-60" / "det" / "det.txt"), "--out", str(tmp_path / "two.txt"),
                 "--frame-rate", "30"] + ten) == 0
    assert len({k[1] for k in _tracks(tmp_path / "two.txt")}) == 2


def test_detection_beyond_seqlength_names_its_line(tmp_path, capsys):
    seq = _mot_sequence(tmp_path, "S", [(t, 10.0, 10.0, 5.0, 5.0, 0.9) for t in range(1, 8)], 30, 5)
    assert main(["track-dets", "--dets", str(seq), "--out", str(tmp_path / "o.txt")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {seq / 'det' / 'det.txt'}:6: frame 6 is beyond seqLength") and "seqinfo.ini" in err


@pytest.mark.parametrize("fmt, good, bad", [
    ("mot", "1,-1,10,10,5,5,0.9,-1,-1,-1", "1,-1,10,nan,5,5,0.9,-1,-1,-1"),
    ("mot", "1,-1,10,10,5,5,0.9,-1,-1,-1", "1,-1,10,10,5,5,0.9,-1,-1,-1,-1"),
    ("visdrone", "1,3,10,10,5,5,0.9,4,-1,-1", "1,3,10,10,5,-5,0.9,4,-1,-1"),
    ("visdrone", "1,3,10,10,5,5,0.9,4,-1,-1", "0,3,10,10,5,5,0.9,4,-1,-1"),
    ("mttjdt", "1,-1,10,10,5,5,0.9", "1,-1,10,10,five,5,0.9"),
])
def test_bad_lines_in_every_format_name_file_and_line(tmp_path, capsys, fmt, good, bad):
    dets = write(tmp_path / "bad.txt", [good, good, bad])
    for given in ("auto", fmt):
        assert main(["track-dets", "--dets", str(dets), "--out", str(tmp_path / "o.txt"), "--format", given]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: {dets}:3: ") and err.count("\n") == 1, err
    assert not (tmp_path / "o.txt").exists()


def test_ambiguous_file_asks_for_format(tmp_path, capsys):
    dets = write(tmp_path / "d.txt", ["1,-1,10,10,5,5,0.9,-1,-1,-1", "2,-1,10,10,5,5,0.9,3,-1,-1"])
    assert main(["track-dets", "--dets", str(dets), "--out", str(tmp_path / "o.txt")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {dets}:2: cannot tell the format") and "--format" in err
    assert main(["track-dets", "--dets", str(dets), "--out", str(tmp_path / "o.txt"), "--format", "mot"]) == 0


def test_track_dets_imports_neither_scipy_optimize_nor_pandas_nor_torch(tmp_path):
    """The start-up cost of a run is numpy and the tracker: scipy's solver is loaded on its own, pandas only for
    files whose lines differ in length, torch never."""
    import subprocess
    import sys

    dets = write(tmp_path / "d.txt", [f"{t},-1,{100 + 3 * t},{100 + k * 50},30,30,0.9,-1,-1,-1"
                                      for t in range(1, 30) for k in range(12)])
    code = ("import sys; from mttjdt.cli import main; "
            f"rc = main(['track-dets', '--dets', {str(dets)!r}, '--out', {str(tmp_path / 'o.txt')!r}]); "
            "print(sorted(m for m in ('scipy.optimize', 'pandas', 'torch', 'scipy.linalg') if m in sys.modules)); "
            "sys.exit(rc)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[]"
    assert "scipy.optimize._lsap" in subprocess.run(
        [sys.executable, "-c", "import sys; from mttjdt.tracking.assignment import _linear_sum_assignment as f; f(); "
                               "print(list(sys.modules))"], capture_output=True, text=True).stdout

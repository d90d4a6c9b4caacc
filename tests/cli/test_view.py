"""``mttjdt view``: recordings from a results folder, one-line errors, the web viewer on 127.0.0.1."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "viewer"))
from viewer_fixtures import NUM_FRAMES, fake_split, result_rows, results_dir, split  # noqa: E402,F401

from mttjdt.cli import main  # noqa: E402


def cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "mttjdt", "view", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=120)


def test_view_saves_a_recording_of_the_first_sequence_with_results(tmp_path, fake_split, results_dir, capsys):
    from viewer import entities as ent
    from viewer.readback import entity_paths, instance_counts

    out = tmp_path / "v.rrd"
    assert main(["view", "--data", str(fake_split), "--pred", str(results_dir), "--rrd", str(out), "--no-eval"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("seq_a: 6 frames") and str(out) in printed
    counts = instance_counts(out)
    tracks = counts[counts["entity"] == ent.TRACKS]
    rows = result_rows()
    assert dict(zip(tracks["frame"], tracks["instances"])) == {t: int((rows[:, 0] == t).sum()) for t in range(1, 7)}
    paths = entity_paths(out)
    assert ent.event_path("recovered_low") in paths  # <seq>.events.csv found beside the results
    assert ent.GT in paths and ent.error_path("idsw") not in paths  # --no-eval


def test_view_records_the_evaluators_id_switches(tmp_path, fake_split, results_dir):
    from viewer import entities as ent
    from viewer.readback import entity_values

    out = tmp_path / "e.rrd"
    assert main(["view", "--data", str(fake_split), "--pred", str(results_dir), "--seq", "seq_a", "--rrd", str(out)]) == 0
    idsw = entity_values(out, ent.error_path("idsw"), "labels")
    assert list(zip(idsw["frame"], idsw["value"])) == [(4, "gt#2 12->14")]
    fp = entity_values(out, ent.error_path("fp"), "labels")
    assert sorted(set(fp["frame"])) == [2, 5]


def test_view_options_reach_the_recording(tmp_path, fake_split, results_dir):
    from viewer import entities as ent
    from viewer.readback import instance_counts

    out = tmp_path / "o.rrd"
    code = main(["view", "--data", str(fake_split), "--pred", str(results_dir), "--seq", "seq_a", "--rrd", str(out),
                 "--no-eval", "--max-frames", "3", "--max-image-side", "100", "--jpeg-quality", "50"])
    assert code == 0
    counts = instance_counts(out)
    assert sorted(counts[counts["entity"] == ent.IMAGE]["frame"]) == [1, 2, 3]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--seq", "nope"], "no sequence 'nope'"),
        (["--seq", "seq_b"], "seq_b.txt: file not found"),
        (["--events", "missing.csv"], "tracker events file not found"),
        (["--jpeg-quality", "0"], "jpeg_quality"),
    ],
)
def test_view_bad_input_is_one_line(tmp_path, fake_split, results_dir, extra, message):
    res = cli("--data", fake_split, "--pred", results_dir, "--rrd", tmp_path / "x.rrd", "--no-eval", *extra)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], res.stderr
    assert "Traceback" not in res.stderr


def test_view_without_results_or_display_says_what_to_do(tmp_path, fake_split, results_dir):
    empty = tmp_path / "empty"
    empty.mkdir()
    res = cli("--data", fake_split, "--pred", empty, "--rrd", tmp_path / "x.rrd")
    assert res.returncode == 2 and "no result file" in res.stderr
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    res = cli("--data", fake_split, "--pred", results_dir, "--no-eval", env=env)
    assert res.returncode == 2 and "--rrd FILE" in res.stderr and "--web" in res.stderr


def _free_port() -> int:
    from viewer.screenshot import free_port

    return free_port()


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_view_web_serves_on_localhost_until_interrupted(tmp_path, fake_split, results_dir, sig):
    """Ctrl-C (also when the process was started with SIGINT ignored, as in a background job) or SIGTERM stops the
    server and its viewer process group."""
    web, grpc = _free_port(), _free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "mttjdt", "view", "--data", str(fake_split), "--pred", str(results_dir), "--no-eval",
         "--web", "--port", str(web), "--grpc-port", str(grpc), "--rrd", str(tmp_path / "w.rrd")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        lines = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if line.startswith("web viewer: "):
                break
        assert lines and lines[-1].startswith("web viewer: http://127.0.0.1:"), (lines, proc.stderr.read())
        with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as resp:
            assert resp.status == 200
        proc.send_signal(sig)
        try:
            code = proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
            pytest.fail(f"mttjdt view --web did not stop within 60 s of {sig!r}; stdout {out!r} stderr {err!r}")
        assert code == 0, proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    # the server is gone with it
    with pytest.raises(OSError):
        urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2)


def test_view_all_records_every_sequence_with_results_in_one_file(tmp_path, fake_split, results_dir, capsys):
    import shutil

    from viewer import entities as ent
    from viewer.readback import instance_counts, recordings

    shutil.copy(results_dir / "seq_a.txt", results_dir / "seq_c.txt")
    out = tmp_path / "all.rrd"
    assert main(["view", "--data", str(fake_split), "--pred", str(results_dir), "--all", "--rrd", str(out),
                 "--no-eval"]) == 0
    printed = capsys.readouterr().out
    assert "seq_a:" in printed and "seq_c:" in printed and "2 sequence(s)" in printed
    assert sorted(r.split("-")[0] for r in recordings(out)) == ["seq_a", "seq_c"]
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".rrd" or ".part" in p.name) == ["all.rrd"]
    rows = result_rows()
    for i in range(2):
        counts = instance_counts(out, recording=i)
        tracks = counts[counts["entity"] == ent.TRACKS]
        assert dict(zip(tracks["frame"], tracks["instances"])) == {t: int((rows[:, 0] == t).sum()) for t in range(1, 7)}
    res = cli("--data", fake_split, "--pred", results_dir, "--all", "--no-eval")
    assert res.returncode == 2 and "--all needs --rrd FILE or --web" in res.stderr


def test_view_draws_the_causes_of_analyze_errors(tmp_path, fake_split, results_dir, capsys):
    """analyze --errors then view --causes: the recording has an entity per cause, the ID switch among them."""
    import pandas as pd

    from viewer import entities as ent
    from viewer.readback import entity_paths, entity_values

    assert main(["analyze", "--errors", "--data", str(fake_split), "--pred", str(results_dir),
                 "--out", str(tmp_path / "err")]) == 0
    errors = pd.read_csv(tmp_path / "err" / "errors.csv")
    out = tmp_path / "c.rrd"
    assert main(["view", "--data", str(fake_split), "--pred", str(results_dir), "--seq", "seq_a", "--rrd", str(out),
                 "--causes", str(tmp_path / "err" / "errors.csv")]) == 0
    mine = errors[errors["sequence"] == "seq_a"]
    paths = entity_paths(out)
    for kind, cause in set(zip(mine["kind"], mine["cause"])):
        assert ent.cause_path(kind, cause) in paths
    (sw,) = mine[mine["kind"] == "IDSW"].itertuples()
    labels = entity_values(out, ent.cause_path("IDSW", sw.cause), "labels")
    assert list(labels["frame"]) == [4]
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    assert main(["view", "--data", str(fake_split), "--pred", str(results_dir), "--rrd", str(tmp_path / "x.rrd"),
                 "--causes", str(bad)]) == 2
    assert "errors.csv" in capsys.readouterr().err


def test_view_records_a_run_made_from_a_video(tmp_path, fake_split, results_dir, capsys):
    """A video made from the sequence's frames and the run's results named after it (as `track --source` writes
    them): recorded frame by frame, tracks and events, no ground truth."""
    import cv2

    from viewer import entities as ent
    from viewer.readback import entity_paths, instance_counts

    frames = sorted((fake_split / "sequences" / "seq_a").iterdir())
    first = cv2.imread(str(frames[0]))
    clip = tmp_path / "seq_a.mp4"
    w = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (first.shape[1], first.shape[0]))
    for p in frames:
        w.write(cv2.imread(str(p)))
    w.release()
    out = tmp_path / "video.rrd"
    assert main(["view", "--source", str(clip), "--pred", str(results_dir), "--rrd", str(out)]) == 0
    assert capsys.readouterr().out.startswith(f"seq_a: {len(frames)} frames")
    counts = instance_counts(out)
    tracks = counts[counts["entity"] == ent.TRACKS]
    rows = result_rows()
    assert dict(zip(tracks["frame"], tracks["instances"])) == {t: int((rows[:, 0] == t).sum())
                                                               for t in range(1, len(frames) + 1)}
    paths = entity_paths(out)
    assert ent.GT not in paths and ent.event_path("recovered_low") in paths
    assert main(["view", "--source", str(tmp_path / "other.mp4"), "--pred", str(results_dir), "--rrd",
                 str(out)]) == 2

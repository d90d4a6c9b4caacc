"""Sources a user points ``mttjdt track`` at: a video's own frame rate, a stream URL passed to OpenCV unchanged (a
short clip served over HTTP from 127.0.0.1), a camera index, and a missing input failing before the model loads."""

from __future__ import annotations

import functools
import http.server
import threading
from pathlib import Path

import numpy as np
import pytest

from mttjdt.cli import main
from mttjdt.errors import InputError
from mttjdt.infer.sources import is_stream, open_source


def _write_clip(path: Path, n: int, fps: float, size=(160, 96)) -> Path:
    import cv2

    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
    assert w.isOpened()
    for t in range(n):
        img = np.full((size[1], size[0], 3), 40, np.uint8)
        cv2.rectangle(img, (10 + 4 * t, 30), (30 + 4 * t, 50), (255, 255, 255), -1)
        w.write(img)
    w.release()
    return path


def test_a_video_carries_its_frame_rate(tmp_path):
    src = open_source(_write_clip(tmp_path / "c.mp4", 12, 12.5))
    assert src.kind == "video" and src.frame_rate == pytest.approx(12.5) and src.num_frames == 12
    assert [t for t, _ in src] == list(range(1, 13))


def test_urls_and_camera_indices_are_streams_and_paths_are_not(tmp_path):
    assert is_stream("rtsp://10.0.0.5:554/live") and is_stream("http://127.0.0.1:8000/a.mp4") and is_stream("0")
    assert is_stream(2) and not is_stream("clips/flight.mp4") and not is_stream(str(tmp_path))
    with pytest.raises(InputError, match="cannot open this stream"):
        open_source("rtsp://127.0.0.1:9/nothing-here")


@pytest.fixture()
def served_clip(tmp_path):
    _write_clip(tmp_path / "clip.mp4", 15, 15.0)
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(tmp_path))
    handler.log_message = lambda *a, **k: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/clip.mp4"
    finally:
        server.shutdown()
        server.server_close()


def test_a_clip_served_over_http_is_read_as_a_stream(served_clip):
    src = open_source(served_clip)
    assert src.kind == "stream" and src.path == served_clip  # the URL as given, not made into a path
    assert src.frame_rate == pytest.approx(15.0)
    frames = [img for _, img in src]
    assert len(frames) == 15 and frames[0].shape == (96, 160, 3)


def test_track_checks_its_input_before_loading_the_model(tmp_path, capsys, monkeypatch):
    import mttjdt.cli.track as track

    def no_model(*a, **k):
        raise AssertionError("the model was loaded before the input was checked")

    monkeypatch.setattr(track, "build_backend", no_model)
    assert main(["track", "--source", str(tmp_path / "missing.mp4"), "--out", str(tmp_path / "o")]) == 2
    assert "no such file or folder" in capsys.readouterr().err
    assert main(["track", "--source", str(tmp_path), "--out", str(tmp_path / "o"), "--frame-rate", "0"]) == 2
    assert "--frame-rate" in capsys.readouterr().err


def test_track_uses_the_videos_frame_rate_and_records_it(tmp_path, capsys):
    import json

    clip = _write_clip(tmp_path / "c.mp4", 6, 10.0, size=(320, 192))
    out = tmp_path / "o"
    assert main(["track", "--source", str(clip), "--out", str(out), "--no-progress", "--threads", "1"]) == 0
    assert "c: 10 frames per second (the video's)" in capsys.readouterr().out
    done = json.loads((out / "manifest.json").read_text())["done"]["c"]
    assert done["frame_rate"] == pytest.approx(10.0) and done["frame_rate_from"] == "the video"
    assert main(["track", "--source", str(clip), "--out", str(out), "--no-progress", "--threads", "1",
                 "--frame-rate", "25", "--overwrite"]) == 0
    done = json.loads((out / "manifest.json").read_text())["done"]["c"]
    assert done["frame_rate"] == 25.0 and done["frame_rate_from"] == "asked"


def test_video_out_decodes_to_every_frame_with_boxes_drawn_where_the_tracks_are(tmp_path, capsys):
    import cv2

    from mttjdt.data.visdrone import read_result_rows

    from mttjdt.data.synth import SynthConfig, generate_split
    from mttjdt.data.visdrone import list_images

    # footage the packaged model knows: a synthetic sequence (large objects) made into a 10 fps video
    split = tmp_path / "split"
    generate_split(split, SynthConfig(num_sequences=1, num_frames=8, width=640, height=384,
                                      pixels_per_metre=(11.0, 13.0)), seed=1, progress=False)
    (seq,) = sorted((split / "sequences").iterdir())
    clip = tmp_path / "c.mp4"
    w = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (640, 384))
    for p in list_images(seq):
        w.write(cv2.imread(str(p)))
    w.release()
    out, video = tmp_path / "o", tmp_path / "v" / "annotated.mp4"
    assert main(["track", "--source", str(clip), "--out", str(out), "--no-progress", "--threads", "1",
                 "--video-out", str(video)]) == 0
    assert f"video: {video} (8 frames at 10 fps)" in capsys.readouterr().out
    cap = cv2.VideoCapture(str(video))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    assert len(frames) == 8 and frames[0].shape == (384, 640, 3)
    plain = []
    cap = cv2.VideoCapture(str(clip))
    while True:
        ok, img = cap.read()
        if not ok:
            break
        plain.append(img.astype(int))
    rows = read_result_rows(out / "c.txt")  # frame, id, x, y, w, h, ...
    assert len(rows) >= 8, "the tracker reported too little to draw"
    checked = 0
    for f, tid, x, y, w, h in rows[:, :6]:
        if w < 12 or h < 12 or x < 0 or y < 2 or x + w > 640 or y + h > 384:
            continue
        a, b = frames[int(f) - 1].astype(int), plain[int(f) - 1]
        x0, y0, x1, y1 = (int(round(v)) for v in (x, y, x + w, y + h))
        changed = np.abs(a - b).sum(axis=2)  # (H, W) how much the annotation changed each pixel
        edge = changed[y0, x0 + 3:x1 - 3].mean()  # the box's top edge, where the outline is drawn
        assert edge > 60, (f, tid, edge)
        assert np.median(changed) < 15  # the outlines and trails, not a change of the whole picture
        checked += 1
    assert checked >= 5
    assert not list(video.parent.glob(".*"))  # no temporary file left


def test_video_out_needs_one_source(tmp_path, capsys):
    from mttjdt.data.synth import SynthConfig, generate_split

    split = tmp_path / "split"
    generate_split(split, SynthConfig(num_sequences=2, num_frames=2, width=160, height=96), seed=0, progress=False)
    assert main(["track", "--data", str(split), "--out", str(tmp_path / "o"), "--video-out",
                 str(tmp_path / "v.mp4")]) == 2
    assert "choose one with --seq" in capsys.readouterr().err
    assert main(["track", "--source", str(tmp_path), "--out", str(tmp_path / "o"), "--video-out",
                 str(tmp_path / "v.txt")]) == 2


def test_track_camera_motion_sources(tmp_path, capsys):
    """auto on a synthetic split keeps the paired boxes (its files are the true motion, used only when asked); the
    file, the frames and none are each used when asked, recorded in the manifest, and a bad file fails first."""
    import json

    from mttjdt.data.synth import SynthConfig, generate_split

    split = tmp_path / "split"
    generate_split(split, SynthConfig(num_sequences=1, num_frames=4, width=320, height=192), seed=0, progress=False)
    (seq,) = [p.name for p in (split / "sequences").iterdir()]
    base = ["track", "--data", str(split), "--no-progress", "--threads", "1"]
    for choice, label in (("auto", "paired boxes"), ("frames", "frames (sparse optical flow)"), ("none", "none"),
                          (str(split / "camera_motion"), f"file {split / 'camera_motion' / f'GMC-{seq}.txt'}")):
        out = tmp_path / f"o_{len(label)}"
        assert main(base + ["--out", str(out), "--camera-motion", choice]) == 0
        printed = capsys.readouterr().out
        assert f"camera motion: {label}" in printed, printed
        assert json.loads((out / "manifest.json").read_text())["done"][seq]["camera_motion"] == label.split(" (")[0]
    bad = tmp_path / "bad.txt"
    bad.write_text("0 1 0 0 0 1 0\n")
    assert main(base + ["--out", str(tmp_path / "b"), "--camera-motion", str(bad)]) == 2
    assert "no motion for frame index 1" in capsys.readouterr().err

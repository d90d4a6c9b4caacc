"""Recordings read back with Rerun's own reader: entity paths, per-frame counts, labels, colours, image size."""

from __future__ import annotations

import subprocess
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pandas as pd
import pytest
import rerun as rr

import viewer
from mttjdt.data.categories import CATEGORY_NAMES
from mttjdt.data.visdrone import read_result_rows
from viewer import entities as ent
from viewer.colors import id_color
from viewer.readback import entity_paths, entity_values, instance_counts, recordings
from viewer.web import rerun_executable

from viewer_fixtures import HEIGHT, NUM_FRAMES, WIDTH, eval_events, paired_dets, tracker_events


def counts_of(counts: pd.DataFrame, entity: str) -> dict[int, int]:
    sel = counts[counts["entity"] == entity]
    return dict(zip(sel["frame"].astype(int), sel["instances"].astype(int)))


@pytest.fixture
def full_recording(tmp_path, split, results_dir) -> Path:
    rows = read_result_rows(results_dir / "seq_a.txt")
    return viewer.record_sequence(
        tmp_path / "seq_a.rrd", split["seq_a"], rows,
        events_df=pd.read_csv(results_dir / "seq_a.events.csv"), eval_events_df=eval_events(), dets=paired_dets(),
    )


def test_rrd_verifies_with_rerun_and_has_every_documented_entity(full_recording):
    out = subprocess.run([rerun_executable(), "rrd", "verify", str(full_recording)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    paths = entity_paths(full_recording)
    expected = {
        ent.ROOT, ent.IMAGE, ent.IGNORED, ent.GT, ent.DETECTIONS, ent.DETECTIONS_PREV, ent.DETECTION_ARROWS,
        ent.TRACKS, ent.TRAJECTORIES, ent.EVENT_LOG, ent.ERROR_LOG,
        *(ent.event_path(k) for k in viewer.TRACKER_EVENT_KINDS),
        *(ent.error_path(k) for k in viewer.EVAL_ERROR_KINDS),
        *(ent.count_path(k) for k in ("detections", "tracks", "gt")),
        *(ent.error_count_path(k) for k in ("fp", "fn", "idsw")),
    }
    assert expected <= paths, sorted(expected - paths)
    reader = rr.chunk.RrdReader(str(full_recording))
    assert len(reader.blueprints()) == 1  # the default layout travels with the file


def test_track_boxes_per_frame_equal_result_rows(full_recording, results_dir):
    rows = read_result_rows(results_dir / "seq_a.txt")
    expected = {t: int((rows[:, 0] == t).sum()) for t in range(1, NUM_FRAMES + 1)}
    counts = instance_counts(full_recording)
    assert counts_of(counts, ent.TRACKS) == expected
    labels = entity_values(full_recording, ent.TRACKS, "labels")
    # the FP track (id 99, category car) at frames 2 and 5 and the id switch 12 -> 14 of the pedestrian
    assert sorted(labels[labels["value"] == "car#99"]["frame"]) == [2, 5]
    assert set(labels[labels["frame"] == 4]["value"]) == {"car#11", "pedestrian#14"}
    scalars = entity_values(full_recording, ent.count_path("tracks"), "scalars")
    assert dict(zip(scalars["frame"], scalars["value"])) == {t: float(n) for t, n in expected.items()}
    # the boxes themselves, read back from the recording (Rerun stores centres and half sizes), equal the result
    # file's x, y, w, h rows track by track: boxes logged in another format (xywh as xyxy, ...) would not
    centers = entity_values(full_recording, ent.TRACKS, "centers")
    halves = entity_values(full_recording, ent.TRACKS, "half_sizes")
    assert len(centers) == len(halves) == len(labels) == len(rows)
    logged = sorted((int(t), int(lab.split("#")[1]), *np.round([c[0] - h[0], c[1] - h[1], 2 * h[0], 2 * h[1]], 3))
                    for t, lab, c, h in zip(labels["frame"], labels["value"], centers["value"], halves["value"]))
    written = sorted((int(r[0]), int(r[1]), *np.round(r[2:6], 3)) for r in rows)
    assert logged == written


def test_every_id_switch_appears_at_its_frame_with_old_and_new_id(full_recording):
    ev = eval_events()
    idsw = ev[ev["kind"] == "idsw"]
    assert len(idsw) == 1
    labels = entity_values(full_recording, ent.error_path("idsw"), "labels")
    expected = [(int(r.frame), f"gt#{int(r.gt_id)} {int(r.prev_track_id)}->{int(r.track_id)}") for r in idsw.itertuples()]
    assert list(zip(labels["frame"], labels["value"])) == expected
    counts = instance_counts(full_recording)
    for kind in ("fp", "miss", "idsw"):
        want = ev[ev["kind"] == kind].groupby("frame").size().to_dict()
        got = {t: n for t, n in counts_of(counts, ent.error_path(kind)).items() if n}
        assert got == want, kind
    text = entity_values(full_recording, ent.ERROR_LOG, "text")
    assert list(text["frame"]) == [4] and "12->14" in text["value"][0]
    cum = entity_values(full_recording, ent.error_count_path("idsw"), "scalars")
    assert dict(zip(cum["frame"], cum["value"])) == {1: 0, 2: 0, 3: 0, 4: 1, 5: 1, 6: 1}
    cum_fp = entity_values(full_recording, ent.error_count_path("fp"), "scalars")
    assert cum_fp["value"].tolist() == [0, 1, 1, 1, 2, 2]


def test_every_low_score_recovery_appears_at_its_frame_with_its_score(full_recording):
    ev = tracker_events()
    counts = instance_counts(full_recording)
    for kind in viewer.TRACKER_EVENT_KINDS:
        boxed = ev[(ev["kind"] == kind) & ev[["x1", "y1", "x2", "y2"]].notna().all(axis=1)]
        want = boxed.groupby("frame").size().to_dict()
        got = {t: n for t, n in counts_of(counts, ent.event_path(kind)).items() if n}
        assert got == want, kind
        # logged (possibly empty) at every frame, so a toggle shows exactly that frame's events
        assert set(counts_of(counts, ent.event_path(kind))) == set(range(1, NUM_FRAMES + 1))
    rec = entity_values(full_recording, ent.event_path("recovered_low"), "labels")
    assert list(zip(rec["frame"], rec["value"])) == [(3, "recovered_low car#11 s=0.21"), (5, "recovered_low car#11 s=0.18")]
    # the removal has no box: not drawn, but it is in the text log at its frame
    text = entity_values(full_recording, ent.EVENT_LOG, "text")
    in_text = ev["kind"].isin(viewer.ViewerConfig().text_log_event_kinds)
    assert len(text) == int(in_text.sum())  # "matched"/"chain_linked" (most tracks, most frames) are not in text
    assert (6, "removed pedestrian#12") in set(zip(text["frame"], text["value"]))


def test_detections_pairs_arrows_gt_ignored_and_trajectories(full_recording):
    dets = paired_dets()
    counts = instance_counts(full_recording)
    n_dets = {t: len(d.scores) for t, d in dets.items()}
    for path in (ent.DETECTIONS, ent.DETECTIONS_PREV, ent.DETECTION_ARROWS):
        assert counts_of(counts, path) == n_dets, path
    assert counts_of(counts, ent.GT) == {1: 3, 2: 3, 3: 2, 4: 2, 5: 3, 6: 3}
    assert counts_of(counts, ent.IGNORED) == {t: 1 for t in range(1, NUM_FRAMES + 1)}
    assert counts_of(counts, ent.IMAGE) == {t: 1 for t in range(1, NUM_FRAMES + 1)}
    # arrows go from the centre of the t-1 box to the centre of the t box
    vec = entity_values(full_recording, ent.DETECTION_ARROWS, "vectors")
    frame2 = np.asarray(vec[vec["frame"] == 2]["value"].tolist())
    boxes = dets[2].boxes_xyxy
    centres = (boxes[:, :, :2] + boxes[:, :, 2:]) / 2
    np.testing.assert_allclose(frame2, centres[:, 1] - centres[:, 0], atol=1e-4)
    # trajectories: none at frame 1 (one point per track), then one strip per track seen within the window
    traj = counts_of(counts, ent.TRAJECTORIES)
    assert traj[1] == 0 and traj[2] == 3
    strips = entity_values(full_recording, ent.TRAJECTORIES, "strips")
    at6 = [np.asarray(s) for s in strips[strips["frame"] == 6]["value"]]
    assert max(len(s) for s in at6) == NUM_FRAMES  # track 11 seen in all 6 frames


def test_one_stable_colour_per_track_id(full_recording):
    labels = entity_values(full_recording, ent.TRACKS, "labels")
    colors = entity_values(full_recording, ent.TRACKS, "colors")
    colour_of: dict[str, set] = {}
    for lab, col in zip(labels["value"], colors["value"]):
        colour_of.setdefault(lab, set()).add(int(col))
    assert all(len(c) == 1 for c in colour_of.values())
    assert len({next(iter(c)) for c in colour_of.values()}) == len(colour_of)  # distinct ids, distinct colours
    r, g, b = id_color(11)
    assert colour_of["car#11"] == {(r << 24) | (g << 16) | (b << 8) | 0xFF}


def test_annotation_context_has_the_12_categories(full_recording):
    ctx = entity_values(full_recording, ent.ROOT, "context")
    assert len(ctx) == 1 and ctx["frame"][0] == -1  # static
    classes = {c["class_id"]: c["class_description"]["info"]["label"] for c in ctx["value"][0]}
    assert classes == dict(enumerate(CATEGORY_NAMES))


def test_images_are_downscaled_and_jpeg_encoded_with_a_transform_to_original_pixels(tmp_path, split):
    cfg = viewer.ViewerConfig(max_image_side=WIDTH // 2, jpeg_quality=70)
    path = viewer.record_sequence(tmp_path / "small.rrd", split["seq_b"], None, config=cfg)
    blobs = entity_values(path, ent.IMAGE, "blob")
    assert len(blobs) == NUM_FRAMES
    img = cv2.imdecode(np.frombuffer(bytes(blobs["value"][0]), np.uint8), cv2.IMREAD_COLOR)
    assert img.shape[:2] == (HEIGHT // 2, WIDTH // 2)
    scale = entity_values(path, ent.IMAGE, "scale")
    np.testing.assert_allclose(np.asarray(scale["value"][0])[:2], [2.0, 2.0])
    # GT boxes stay in original pixels (the transform maps the image, not the boxes)
    gt_centres = entity_values(path, ent.GT, "centers")
    assert np.asarray(gt_centres["value"].tolist())[:, 0].max() > WIDTH // 2
    assert ent.TRACKS not in entity_paths(path)  # no results given: no track entity

    raw = viewer.record_sequence(tmp_path / "raw.rrd", split["seq_b"], None,
                                 config=viewer.ViewerConfig(image_encoding="raw", max_image_side=0, max_frames=2))
    counts = instance_counts(raw)
    assert counts_of(counts, ent.IMAGE) == {1: 1, 2: 1}
    assert raw.stat().st_size > path.stat().st_size


def test_frames_without_results_log_empty_boxes(tmp_path, split):
    rows = np.array([[2, 5, 10, 10, 20, 20, 0.9, 4, -1, -1]], dtype=float)
    path = viewer.record_sequence(tmp_path / "sparse.rrd", split["seq_c"], rows, gt=False)
    counts = instance_counts(path)
    assert counts_of(counts, ent.TRACKS) == {1: 0, 2: 1, 3: 0, 4: 0, 5: 0, 6: 0}
    assert ent.GT not in entity_paths(path)


def test_live_recorder_one_recording_per_sequence_with_gt_from_the_source(tmp_path, split):
    """``track_sources(..., on_frame=recorder.on_frame)``: sources change, each gets its own recording."""
    image = np.zeros((HEIGHT, WIDTH, 3), np.uint8)
    rec = viewer.LiveRecorder(tmp_path / "multi.rrd")
    for name in ("seq_a", "seq_b"):
        source = SimpleNamespace(name=name, sequence=split[name])
        for t in (1, 2):
            tracks = SimpleNamespace(ids=np.array([t]), boxes_xyxy=np.array([[1.0, 2, 30, 40]]), scores=np.array([0.9]),
                                     classes=np.array([4]), events=[])
            dets = SimpleNamespace(boxes_xyxy=np.zeros((0, 2, 4)), scores=np.zeros(0), classes=np.zeros(0, np.int64))
            rec.on_frame(source, image, SimpleNamespace(frame=t, detections=dets, tracks=tracks))
    path = rec.close()
    assert path == tmp_path / "multi.rrd" and sorted(p.name for p in tmp_path.iterdir()) == ["multi.rrd"]
    ids = recordings(path)
    assert sorted(i.split("-")[0] for i in ids) == ["seq_a", "seq_b"]
    for index in range(2):
        counts = instance_counts(path, recording=index)
        assert counts_of(counts, ent.TRACKS) == {1: 1, 2: 1}
        assert counts_of(counts, ent.GT) == {1: 3, 2: 3}  # GT from the VisDrone sequence behind the source


def test_live_recorder_takes_tracker_and_model_objects(tmp_path):
    """What ``mttjdt track --rrd`` hands over: FrameTracks with TrackEvent lists, PairedDetections (N, 2, 4)."""
    image = np.zeros((HEIGHT, WIDTH, 3), np.uint8)
    with viewer.LiveRecorder(tmp_path / "live.rrd", name="live") as rec:
        for t in (1, 2, 3):
            boxes = np.array([[10.0 + t, 10, 30 + t, 30], [100, 50, 120, 90]])
            dets = SimpleNamespace(boxes_xyxy=np.stack([boxes - [1, 0, 1, 0], boxes], axis=1),
                                   scores=np.array([0.9, 0.2]), classes=np.array([4, 1]), id_scores=np.ones(2))
            events = [SimpleNamespace(frame=t, track_id=1, kind="born" if t == 1 else "matched", score=0.9,
                                      box_xyxy=boxes[0], detail="")]
            if t == 3:
                events.append(SimpleNamespace(frame=t, track_id=2, kind="recovered_low", score=0.2, box_xyxy=boxes[1],
                                              detail=None))
            tracks = SimpleNamespace(ids=np.array([1, 2])[: 1 + (t == 3)], boxes_xyxy=boxes[: 1 + (t == 3)],
                                     scores=np.array([0.9, 0.2])[: 1 + (t == 3)],
                                     classes=np.array([4, 1])[: 1 + (t == 3)], frame=t, events=events)
            out = rec.log_frame(t, image, detections=dets, tracks=tracks, events=tracks.events)
            assert out["tracks"] == len(tracks.ids) and out["detections"] == 2
        path = rec.path
    with pytest.raises(RuntimeError):
        rec.log_frame(4, image)
    counts = instance_counts(path)
    assert counts_of(counts, ent.TRACKS) == {1: 1, 2: 1, 3: 2}
    assert counts_of(counts, ent.event_path("recovered_low")) == {1: 0, 2: 0, 3: 1}
    labels = entity_values(path, ent.event_path("recovered_low"), "labels")
    assert labels["value"].tolist() == ["recovered_low pedestrian#2 s=0.20"]
    prev = entity_values(path, ent.DETECTIONS_PREV, "centers")
    assert prev["value"][0][0] == pytest.approx(20.0)  # x centre of (10+1-1, 30+1-1) at frame 1


def test_memory_recorder_and_bad_inputs():
    rec = viewer.Recorder("memory", name="m")
    with pytest.raises(ValueError, match="paired boxes"):
        rec.log_frame(1, detections={"boxes_xyxy": np.zeros((2, 4)), "prev_boxes_xyxy": np.zeros((1, 4)),
                                     "scores": np.ones(2), "classes": np.ones(2)})
    with pytest.raises(ValueError, match="uint8"):
        rec.log_frame(1, image=np.zeros((4, 4, 3), np.float32))
    with pytest.raises(ValueError, match="missing columns"):
        rec.log_frame(1, events=pd.DataFrame({"frame": [1]}))
    rec.close()


@pytest.mark.parametrize("kwargs", [{"image_encoding": "png"}, {"jpeg_quality": 0}, {"max_image_side": -1},
                                    {"trajectory_length": 0}, {"max_frames": 0}])
def test_config_rejects_bad_values(kwargs):
    with pytest.raises(ValueError):
        viewer.ViewerConfig(**kwargs)


def test_id_colours_are_deterministic_and_spread():
    assert id_color(7) == id_color(7)
    colours = {id_color(i) for i in range(1, 200)}
    assert len(colours) > 150


def test_real_tracker_low_score_recovery_appears_at_its_frame(tmp_path):
    """End to end with the project's tracker: the recovery it reports is recorded."""
    from mttjdt import tracking

    tracker = tracking.ChainingXTracker(tracking.preset("mttjdt"))
    image = np.zeros((HEIGHT, WIDTH, 3), np.uint8)
    reported = []
    with viewer.LiveRecorder(tmp_path / "real.rrd", name="real") as rec:
        for t in range(1, 8):
            boxes = np.array([[10.0 + 3 * t, 20, 40 + 3 * t, 50], [100, 100, 130, 140]])
            scores = np.array([0.2 if t == 4 else 0.9, 0.9])  # object 1 is only seen with a low score at frame 4
            prev = boxes - np.array([[3.0, 0, 3, 0], [0, 0, 0, 0]])
            out = tracker.update(boxes, scores, np.array([4, 1]), prev_boxes_xyxy=prev)
            reported += [(e.frame, e.track_id, round(float(e.score), 2)) for e in out.events if e.kind == "recovered_low"]
            rec.log_frame(t, image, tracks=out, events=out.events,
                          detections=viewer.FrameDetections(boxes, scores, np.array([4, 1]), prev))
        path = rec.close()
    assert reported, "the scenario should make the tracker recover a track with a low-score detection"
    labels = entity_values(path, ent.event_path("recovered_low"), "labels")
    assert list(labels["frame"]) == [f for f, _, _ in reported]
    assert [v for v in labels["value"]] == [f"recovered_low car#{i} s={s:.2f}" for _, i, s in reported]


def test_each_cause_of_error_is_an_entity_to_toggle(tmp_path, split, results_dir):
    """The cause layer: one entity per (kind, cause) of analyze --errors' table, each logged at every frame with
    exactly that frame's errors of that cause (so toggling ``video/causes/IDSW/after_occlusion`` shows those)."""
    rows = read_result_rows(results_dir / "seq_a.txt")
    causes = pd.DataFrame([
        {"frame": 2, "kind": "FN", "cause": "never_detected/tiny", "gt_id": 3, "track_id": -1, "x1": 10, "y1": 10,
         "x2": 20, "y2": 20},
        {"frame": 2, "kind": "FN", "cause": "never_detected/tiny", "gt_id": 4, "track_id": -1, "x1": 30, "y1": 10,
         "x2": 40, "y2": 20},
        {"frame": 4, "kind": "IDSW", "cause": "after_occlusion", "gt_id": 2, "track_id": 14, "x1": 50, "y1": 50,
         "x2": 70, "y2": 80},
        {"frame": 5, "kind": "FP", "cause": "background", "gt_id": -1, "track_id": 99, "x1": 5, "y1": 60, "x2": 25,
         "y2": 75},
    ])
    path = viewer.record_sequence(tmp_path / "c.rrd", split["seq_a"], rows, error_causes_df=causes)
    tiny = ent.cause_path("FN", "never_detected/tiny")
    assert tiny == "video/causes/FN/never_detected/tiny"
    occl, bg = ent.cause_path("IDSW", "after_occlusion"), ent.cause_path("FP", "background")
    assert {tiny, occl, bg} <= entity_paths(path)
    counts = instance_counts(path)
    frames = {t: 0 for t in range(1, NUM_FRAMES + 1)}
    assert counts_of(counts, tiny) == {**frames, 2: 2}
    assert counts_of(counts, occl) == {**frames, 4: 1}
    assert counts_of(counts, bg) == {**frames, 5: 1}
    labels = entity_values(path, occl, "labels")
    assert list(labels["value"]) == ["IDSW after_occlusion gt#2"]
    with pytest.raises(ValueError, match="cause"):
        viewer.record_sequence(tmp_path / "d.rrd", split["seq_a"], rows, error_causes_df=causes.drop(columns="cause"))


# ----------------------------------------------------------------------------- trails that stay on the ground
def _pan_scene(frames=12, pan=(25.0, -4.0)):
    """Three objects standing still on the ground under a fast pan: their image positions move by ``pan`` a frame;
    the tracker's boxes are exact, the camera motion is the true one."""
    ground = np.array([[300.0, 400.0], [700.0, 300.0], [1000.0, 500.0]])
    out = []
    for t in range(1, frames + 1):
        c = ground + (t - 1) * np.asarray(pan)  # (3, 2) where they are in frame t
        boxes = np.concatenate([c - 10, c + 10], axis=1)
        affine = np.array([[1.0, 0.0, pan[0]], [0.0, 1.0, pan[1]]])
        out.append((t, c, SimpleNamespace(ids=np.array([1, 2, 3]), boxes_xyxy=boxes, classes=np.array([4, 4, 4]),
                                          scores=np.ones(3), camera_affine=affine if t > 1 else None)))
    return out


def test_ground_trails_stay_on_the_ground_under_a_fast_pan(tmp_path):
    """Raw trails sweep across the image with the camera; the ground trails, moved by the camera motion into the
    current frame, collapse onto the objects that stand still (and the blueprint shows them, not the raw ones)."""
    path = tmp_path / "pan.rrd"
    scene = _pan_scene()
    with viewer.Recorder(path, name="pan") as rec:
        for t, _, tracks in scene:
            rec.log_frame(t, tracks=tracks)
    last_t, last_c, _ = scene[-1]
    raw = entity_values(path, ent.TRAJECTORIES, "strips")
    ground = entity_values(path, ent.TRAJECTORIES_GROUND, "strips")
    raw_last = [np.asarray(s) for s in raw[raw["frame"] == last_t]["value"]]
    ground_last = [np.asarray(s) for s in ground[ground["frame"] == last_t]["value"]]
    assert len(raw_last) == len(ground_last) == 3
    for r, g, c in zip(raw_last, ground_last, last_c):
        assert len(r) == len(g) == last_t
        np.testing.assert_allclose(r[-1], c, atol=1e-3)  # both end at the object now
        assert np.hypot(*(r[-1] - r[0])) > 0.9 * (last_t - 1) * 25.0  # the raw trail is the camera's sweep
        np.testing.assert_allclose(g, np.broadcast_to(c, g.shape), atol=1e-3)  # the ground trail is the object
    from viewer.blueprint import video_contents

    assert f"- /{ent.TRAJECTORIES}" in video_contents()  # the layout shows the ground trails, hides the raw ones
    assert f"- /{ent.TRAJECTORIES}" not in video_contents(viewer.ViewerConfig(ground_trails=False))


def test_ground_trails_follow_a_walker_in_ground_coordinates_and_can_be_turned_off(tmp_path):
    """An object walking 3 px/frame under a 25 px/frame pan: its ground trail is its own walk (3 px a step), drawn
    in the current frame; ``ground_trails=False`` logs no ground layer."""
    pan, walk = np.array([25.0, 0.0]), np.array([0.0, 3.0])
    path = tmp_path / "walk.rrd"
    with viewer.Recorder(path, name="walk") as rec:
        for t in range(1, 9):
            c = np.array([[400.0, 300.0]]) + (t - 1) * (pan + walk)
            rec.log_frame(t, tracks=SimpleNamespace(
                ids=np.array([7]), boxes_xyxy=np.concatenate([c - 8, c + 8], axis=1), classes=np.array([1]),
                scores=np.ones(1)), camera_affine=np.array([[1.0, 0.0, pan[0]], [0.0, 1.0, pan[1]]]) if t > 1 else None)
    ground = entity_values(path, ent.TRAJECTORIES_GROUND, "strips")
    g = np.asarray(ground[ground["frame"] == 8]["value"].iloc[0])
    np.testing.assert_allclose(np.diff(g, axis=0), np.broadcast_to(walk, (7, 2)), atol=1e-3)
    off = tmp_path / "off.rrd"
    with viewer.Recorder(off, name="off", config=viewer.ViewerConfig(ground_trails=False)) as rec:
        for t, _, tracks in _pan_scene(frames=4):
            rec.log_frame(t, tracks=tracks)
    assert ent.TRAJECTORIES_GROUND not in entity_paths(off)
    assert ent.TRAJECTORIES in entity_paths(off) and ent.TRAJECTORIES_GROUND in entity_paths(path)


def test_ground_trails_from_the_chain_match_the_true_camera_motion_on_a_fast_pan(tmp_path):
    """The tracker's chain-read camera motion (``FrameTracks.camera_affine``) against the synthetic scene's true one,
    on a simulated fast pan (~7 px a frame): after 40 frames the ground trails built from the chain lie a few pixels
    from those built from the true motion (measured: 7.4 px median over 30-frame trails; what remains is the
    objects' own mean motion, which no detection can tell from a pan), where the raw trails are 85 px off."""
    from mttjdt.data.camera_motion import simulate_camera_motion
    from mttjdt.data.synth_detections import synth_sequence
    from mttjdt.tracking import ChainingXTracker, preset

    frames = 40
    motion, _ = simulate_camera_motion(frames, 1344, 756, np.random.default_rng(0), regime="fast_pan")
    seq = synth_sequence(num_frames=frames, num_objects=40, seed=1, width=1344, height=756, camera_affines=motion,
                         camera_jitter=0.0, p_camera_jerk=0.0)
    tr = ChainingXTracker(preset("mttjdt"), record_events=False)
    outs = [tr.update(f.boxes_xyxy, f.scores, f.classes, f.prev_boxes_xyxy) for f in seq.frames]
    strips = {}
    for label in ("chain", "true"):
        path = tmp_path / f"{label}.rrd"
        with viewer.Recorder(path, name=label) as rec:
            for t, (o, f) in enumerate(zip(outs, seq.frames), start=1):
                true = f.camera_affine if label == "true" and t > 1 else None
                rec.log_frame(t, tracks=o, camera_affine=true)  # None: the tracks' own (chain) motion
        for entity in (ent.TRAJECTORIES_GROUND, ent.TRAJECTORIES):
            v = entity_values(path, entity, "strips")
            strips[label, entity] = [np.asarray(s) for s in v[v["frame"] == frames]["value"]]
    chain, true = strips["chain", ent.TRAJECTORIES_GROUND], strips["true", ent.TRAJECTORIES_GROUND]
    assert len(chain) == len(true) > 30
    off = np.concatenate([np.hypot(*(a - b).T) for a, b in zip(chain, true)])
    raw_off = np.concatenate([np.hypot(*(a - b).T) for a, b in zip(strips["chain", ent.TRAJECTORIES], true)])
    assert np.median(off) < 9.0 and np.median(off) < 0.12 * np.median(raw_off)

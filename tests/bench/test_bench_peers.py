"""The peers' harness (mttjdt.bench.peers): specs, the exported detections, scoring, and a tiny end-to-end run
in the peers' own environment (skipped, with the reason, when scripts/peers_venv.sh has not made it)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from mttjdt.bench.camera import CameraBenchConfig, gt_rows, make_sequence
from mttjdt.bench.peers import (PeerSpec, default_peers, export_sequence, find_peers_python, peer_benchmark,
                                read_result, run_peers, score_rows, summarize)


def _affines(n: int, dx: float = 6.0) -> np.ndarray:
    a = np.tile(np.eye(2, 3), (n, 1, 1))  # (n, 2, 3): a pan of dx px per frame
    a[1:, 0, 2] = dx
    return a


def _tiny(n: int = 12):
    cfg = CameraBenchConfig(width=320, height=240, default_density=6, size_range=(16, 30), fp_per_frame=0.5)
    return make_sequence("tiny", _affines(n), cfg)


def test_default_peers_cover_both_libraries_and_the_true_motion_only_where_a_hook_exists():
    specs = default_peers()
    names = [s.name for s in specs]
    assert len(names) == len(set(names))
    assert {s.lib for s in specs} == {"boxmot", "trackers"}
    true = {(s.lib, s.cls) for s in specs if s.cmc == "true"}
    assert true == {("boxmot", "BotSort"), ("boxmot", "DeepOcSort"), ("boxmot", "HybridSort"),
                    ("boxmot", "BoostTrack"), ("trackers", "BoTSORTTracker")}
    bot = [s for s in specs if s.family == "boxmot/BotSort+truecmc"]
    assert sorted(s.kwargs["track_buffer"] for s in bot) == [40, 160]  # published buffer and 4x
    assert len(default_peers(grid=False)) == len(specs) // 2


def test_exported_detections_are_the_sequences_own(tmp_path):
    seq = _tiny()
    path = export_sequence(seq, _affines(len(seq)), tmp_path / "s.npz")
    with np.load(path) as z:
        assert int(z["num_frames"]) == len(seq) and int(z["width"]) == 320
        for t in (1, 5):
            sel = z["frame"] == t
            np.testing.assert_array_equal(z["boxes_xyxy"][sel], seq.frames[t - 1].boxes_xyxy)
            np.testing.assert_array_equal(z["scores"][sel], seq.frames[t - 1].scores)
        assert z["affines"].shape == (len(seq), 2, 3) and z["affines"][3, 0, 2] == 6.0


def test_scores_of_the_ground_truth_itself_are_perfect_and_a_swap_counts():
    gt = gt_rows(_tiny())
    s = score_rows(gt, gt)
    assert s["IDF1"] == pytest.approx(1.0) and s["MOTA"] == pytest.approx(1.0) and s["IDSW"] == 0
    assert s["HOTA"] == pytest.approx(1.0) and s["AssA"] == pytest.approx(1.0)
    swapped = gt.copy()
    ids, counts = np.unique(gt[:, 1], return_counts=True)
    longest = swapped[:, 1] == ids[np.argmax(counts)]
    assert longest.sum() >= 8
    late = longest & (swapped[:, 0] > np.median(swapped[longest, 0]))
    swapped[late, 1] = 9999  # one identity changes mid-track: one switch
    s2 = score_rows(gt, swapped)
    assert s2["IDSW"] == 1 and s2["IDF1"] < 1.0 and s2["MOTA"] < 1.0


PEERS = find_peers_python()


@pytest.mark.skipif(PEERS is None, reason="no peers' environment: run scripts/peers_venv.sh (boxmot, trackers)")
def test_peers_track_a_tiny_sequence_and_the_true_motion_reaches_their_hooks(tmp_path):
    # a 25 px/frame pan, more than the objects' size: without compensation IoU association loses every object,
    # with the true motion given to the hook BoT-SORT keeps them
    cfg = CameraBenchConfig(width=480, height=320, default_density=6, size_range=(16, 24), fp_per_frame=0.0,
                            p_detect=1.0, p_low=0.0, p_occlusion_start=0.0, crossing_pairs=0)
    seq = make_sequence("tiny", _affines(20, dx=25.0), cfg)
    npz = export_sequence(seq, _affines(len(seq), dx=25.0), tmp_path / "in" / "tiny.npz")
    specs = [PeerSpec("boxmot/BotSort/b40", "boxmot", "BotSort", "none", {"track_buffer": 40}),
             PeerSpec("boxmot/BotSort+truecmc/b40", "boxmot", "BotSort", "true", {"track_buffer": 40}),
             PeerSpec("trackers/BoTSORTTracker/b30", "trackers", "BoTSORTTracker", "none", {"lost_track_buffer": 30}),
             PeerSpec("trackers/BoTSORTTracker+truecmc/b30", "trackers", "BoTSORTTracker", "true",
                      {"lost_track_buffer": 30}),
             PeerSpec("boxmot/OcSort/b30", "boxmot", "OcSort", "none", {"max_age": 30}),
             PeerSpec("trackers/SORTTracker/b30", "trackers", "SORTTracker", "none", {"lost_track_buffer": 30}),
             PeerSpec("boxmot/OcSort+truecmc/b30", "boxmot", "OcSort", "true", {})]  # no hook: an error row
    run_peers([{"name": "tiny", "npz": str(npz), "out": str(tmp_path / "out")}], specs, PEERS, tmp_path, log=None)
    gt = gt_rows(seq)
    idf1 = {}
    for spec in specs[:6]:
        res, meta = read_result(tmp_path / "out", spec)
        assert res is not None, meta
        assert res.shape[1] == 10 and meta["median_ms"] > 0 and meta["frames"] == 20
        idf1[spec.name] = score_rows(gt, res)["IDF1"]
    assert idf1["boxmot/BotSort+truecmc/b40"] > idf1["boxmot/BotSort/b40"] + 0.2, idf1
    assert idf1["trackers/BoTSORTTracker+truecmc/b30"] > idf1["trackers/BoTSORTTracker/b30"] + 0.2, idf1
    assert idf1["boxmot/BotSort+truecmc/b40"] > 0.6, idf1
    res, meta = read_result(tmp_path / "out", specs[6])
    assert res is None and "no camera-motion compensation" in meta["error"]


@pytest.mark.skipif(PEERS is None, reason="no peers' environment: run scripts/peers_venv.sh (boxmot, trackers)")
def test_peer_benchmark_rows_and_summary(tmp_path):
    gmc = tmp_path / "gmc"
    gmc.mkdir()
    a = _affines(15)
    lines = [f"{t} " + " ".join(f"{v:.6f}" for v in a[t].reshape(-1)) for t in range(len(a))]
    (gmc / "GMC-tiny.txt").write_text("\n".join(lines) + "\n")
    specs = [PeerSpec("boxmot/BotSort+truecmc/b40", "boxmot", "BotSort", "true", {"track_buffer": 40})]
    rows = peer_benchmark(gmc, tmp_path / "work", PEERS, scene_seeds=(0, 1), specs=specs,
                          cfg=CameraBenchConfig(width=320, height=240, default_density=5), log=None)
    assert len(rows) == 4 and {r["tracker"] for r in rows} == {"mttjdt/ChainingX", specs[0].name}
    summary = summarize(rows)
    assert list(summary["seed"]) == [0, 1]
    assert np.allclose(summary["gain_vs_oracle"], summary["mttjdt_IDF1"] - summary["oracle_IDF1"])


def test_cli_peers_needs_the_camera_motion_benchmark(capsys):
    from mttjdt.cli import main

    assert main(["bench", "tracker", "--peers"]) == 2
    err = capsys.readouterr().err
    assert "--peers needs --camera-motion DIR or --detections" in err and "Traceback" not in err
    assert main(["bench", "tracker", "--peers", "--detections", "runs/x"]) == 2
    assert "--detections and --data go together" in capsys.readouterr().err
    assert main(["bench", "tracker", "--camera-motion", ".", "--peers", "--botsort-repo", "no/such/dir"]) == 2
    err = capsys.readouterr().err
    assert "--botsort-repo: expected a checkout of NirAharon/BoT-SORT" in err and "Traceback" not in err


def test_the_grid_can_be_kept_to_the_true_motion_bot_sorts():
    from mttjdt.bench.peers import ORACLE_FAMILIES

    specs = default_peers(grid=ORACLE_FAMILIES)
    per_family: dict[str, int] = {}
    for s in specs:
        per_family[s.family] = per_family.get(s.family, 0) + 1
    libraries = {"boxmot/BotSort+truecmc", "trackers/BoTSORTTracker+truecmc"}  # the original needs its checkout
    assert {f for f, n in per_family.items() if n == 2} == libraries and libraries < set(ORACLE_FAMILIES)
    assert all(n == 1 for f, n in per_family.items() if f not in ORACLE_FAMILIES)
    assert len(specs) == len(default_peers(grid=False)) + len(libraries)


def test_the_oracle_is_the_best_true_motion_bot_sort_of_either_library():
    def row(tracker, idf1, seq="a"):
        family = tracker.rsplit("/", 1)[0] if tracker.count("/") > 1 else tracker
        return {"seed": 0, "sequence": seq, "frames": 10, "tracker": tracker, "family": family, "cmc": "true",
                "IDF1": idf1, "HOTA": 0.5, "AssA": 0.5, "MOTA": 0.5, "IDSW": 1, "ms_per_frame": 1.0}

    rows = [row("mttjdt/ChainingX", 0.80), row("boxmot/BotSort+truecmc/b40", 0.70),
            row("boxmot/BotSort+truecmc/b160", 0.72), row("trackers/BoTSORTTracker+truecmc/b30", 0.75),
            row("boxmot/BoostTrack+truecmc/b60", 0.85),  # the best peer, not an oracle
            {**row("boxmot/HybridSort+truecmc/b230", 0.0), "error": "too slow"}]
    s = summarize(rows).iloc[0]
    assert s["oracle"] == "trackers/BoTSORTTracker+truecmc/b30" and s["oracle_IDF1"] == pytest.approx(0.75)
    assert s["best_peer"] == "boxmot/BoostTrack+truecmc/b60" and s["gain_vs_best_peer"] == pytest.approx(-0.05)
    assert s["gain_vs_oracle"] == pytest.approx(0.05)


@pytest.mark.skipif(PEERS is None, reason="no peers' environment: run scripts/peers_venv.sh (boxmot, trackers)")
def test_a_peer_over_the_time_budget_is_stopped_and_skipped_on_later_sequences(tmp_path):
    seq = _tiny(n=12)
    jobs = []
    for name in ("one", "two"):
        npz = export_sequence(seq, _affines(len(seq)), tmp_path / "in" / f"{name}.npz")
        jobs.append({"name": name, "npz": str(npz), "out": str(tmp_path / name)})
    slow = PeerSpec("trackers/SORTTracker/b30", "trackers", "SORTTracker", "none", {"lost_track_buffer": 30})
    run_peers(jobs, [slow], PEERS, tmp_path, max_ms_per_frame=1e-6, check_after=5, log=None)  # nothing keeps 1 ns
    res1, meta1 = read_result(tmp_path / "one", slow)
    res2, meta2 = read_result(tmp_path / "two", slow)
    assert res1 is None and meta1["error"].startswith("too slow: one:") and "first 5 frames" in meta1["error"]
    assert res2 is None and meta2["error"].startswith("too slow, skipped: one:")
    for name in ("one", "two"):  # a rerun with a budget it keeps resumes nothing it judged before
        (tmp_path / name / f"{slow.file}.json").unlink()
    run_peers(jobs, [slow], PEERS, tmp_path, max_ms_per_frame=None, log=None)
    assert read_result(tmp_path / "two", slow)[0] is not None


def test_the_original_bot_sorts_iou_shim_is_cython_bbox_plus_one_iou():
    from mttjdt.bench.peers_runner import _bbox_overlaps
    from mttjdt.tracking.iou import pair_iou

    a = np.array([[0.0, 0.0, 9.0, 9.0], [100.0, 100.0, 120.0, 110.0]])
    b = np.array([[5.0, 5.0, 14.0, 14.0], [200.0, 200.0, 210.0, 210.0]])
    m = _bbox_overlaps(a, b)
    assert m.shape == (2, 2)
    assert m[0, 0] == pytest.approx(25.0 / (100.0 + 100.0 - 25.0))  # 10x10 boxes (+1 px) overlapping 5x5
    assert m[0, 1] == 0.0 and m[1, 0] == 0.0 and m[1, 1] == 0.0
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 100, (30, 2))
    boxes = np.concatenate([xy, xy + rng.uniform(5, 40, (30, 2))], axis=1)
    full = _bbox_overlaps(boxes, boxes[::-1])
    np.testing.assert_allclose(np.diag(full), pair_iou(boxes, boxes[::-1], True), atol=1e-12)
    assert _bbox_overlaps(np.zeros((0, 4)), boxes).shape == (0, 30)


def test_default_peers_add_the_original_bot_sort_only_when_asked():
    from mttjdt.bench.peers import BOTSORT_GRID, ORACLE_FAMILIES

    assert not any(s.lib == "botsort" for s in default_peers())
    orig = [s for s in default_peers(grid=ORACLE_FAMILIES, botsort=True) if s.lib == "botsort"]
    true = [s for s in orig if s.cmc == "true"]
    assert len(true) == len(BOTSORT_GRID) == 6 and len(orig) == 7
    assert {(s.kwargs["track_buffer"], s.kwargs["track_high_thresh"]) for s in true} == set(BOTSORT_GRID)
    assert len([s for s in default_peers(grid=False, botsort=True) if s.lib == "botsort"]) == 2


BOTSORT_REPO = os.environ.get("MTTJDT_BOTSORT_REPO")


@pytest.mark.skipif(PEERS is None or not BOTSORT_REPO,
                    reason="needs the peers' environment and MTTJDT_BOTSORT_REPO (a checkout of NirAharon/BoT-SORT)")
def test_the_original_bot_sort_is_given_the_true_motion(tmp_path):
    cfg = CameraBenchConfig(width=480, height=320, default_density=6, size_range=(16, 24), fp_per_frame=0.0,
                            p_detect=1.0, p_low=0.0, p_occlusion_start=0.0, crossing_pairs=0)
    seq = make_sequence("tiny", _affines(20, dx=25.0), cfg)
    npz = export_sequence(seq, _affines(len(seq), dx=25.0), tmp_path / "in" / "tiny.npz")
    specs = [PeerSpec("botsort/BoTSORT/b30h0.6", "botsort", "BoTSORT", "none", {}),
             PeerSpec("botsort/BoTSORT+truecmc/b30h0.6", "botsort", "BoTSORT", "true", {})]
    run_peers([{"name": "tiny", "npz": str(npz), "out": str(tmp_path / "out")}], specs, PEERS, tmp_path, log=None,
              botsort_repo=BOTSORT_REPO)
    gt = gt_rows(seq)
    idf1 = {s.name: score_rows(gt, read_result(tmp_path / "out", s)[0])["IDF1"] for s in specs}
    assert idf1["botsort/BoTSORT+truecmc/b30h0.6"] > idf1["botsort/BoTSORT/b30h0.6"] + 0.2, idf1

"""The peers' harness (mttjdt.bench.peers): specs, the exported detections, scoring, and a tiny end-to-end run
in the peers' own environment (skipped, with the reason, when scripts/peers_venv.sh has not made it)."""

from __future__ import annotations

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
    assert "--peers needs --camera-motion" in err and "Traceback" not in err

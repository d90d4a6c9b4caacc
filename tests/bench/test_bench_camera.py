"""The camera-motion benchmark: sequences moved by real camera motion, both trackers scored, the table printed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mttjdt.cli import main
from mttjdt.data.camera_motion import read_gmc_file
from mttjdt.bench.camera import CameraBenchConfig, TABLE3_STATS, bytetrack_grid, gt_rows, make_sequence



def test_objects_move_exactly_as_the_real_camera_moves_them(real_gmc):
    affines = read_gmc_file(real_gmc / "GMC-uav0000120_04775_v.txt")[:80]
    cfg = dataclasses.replace(CameraBenchConfig(), speed=0.0, crossing_pairs=0)  # still objects: only the camera moves
    seq = make_sequence("uav0000120_04775_v", affines, cfg)
    assert len(seq) == 80
    checked = 0
    for t in range(1, len(seq)):
        a, b = seq.frames[t - 1], seq.frames[t]
        common, ia, ib = np.intersect1d(a.gt_ids, b.gt_ids, return_indices=True)
        ca = 0.5 * (a.gt_boxes_xyxy[ia, :2] + a.gt_boxes_xyxy[ia, 2:])
        cb = 0.5 * (b.gt_boxes_xyxy[ib, :2] + b.gt_boxes_xyxy[ib, 2:])
        m = affines[t]  # frame t+1 (1-based) is moved by GMC row t
        np.testing.assert_allclose(cb, ca @ m[:, :2].T + m[:, 2], atol=1e-6)
        checked += len(common)
    assert checked > 1000


def test_density_and_lifetime_come_from_the_papers_table(real_gmc):
    name = "uav0000073_04464_v"  # 34,344 boxes in 312 frames: 110 objects per frame
    seq = make_sequence(name, read_gmc_file(real_gmc / f"GMC-{name}.txt"))
    tracks, boxes, frames = TABLE3_STATS[name]
    assert frames == 312 and len(seq.frames[0].gt_ids) == round(boxes / frames)
    visible = len(gt_rows(seq)) / len(seq)
    assert 0.7 * 110 < visible < 110  # occluded and out-of-image objects are not ground truth


def test_bytetrack_grid_is_the_four_reference_settings():
    grid = bytetrack_grid()
    assert sorted(grid) == ["t0.3/b10", "t0.3/b30", "t0.5/b10", "t0.5/b30"]
    c = grid["t0.3/b10"]
    assert (c.high_score_thresh, c.new_track_thresh, c.track_buffer, c.chain_mode) == (0.3, 0.3 + 0.1, 10, "none")


def test_bench_tracker_camera_motion_prints_the_table(real_gmc, tmp_path, capsys):
    d = tmp_path / "gmc"
    d.mkdir()
    for name in ("uav0000120_04775_v", "uav0000306_00230_v"):
        lines = (real_gmc / f"GMC-{name}.txt").read_text().splitlines()[:20]
        (d / f"GMC-{name}.txt").write_text("\n".join(lines) + "\n")
    csv = tmp_path / "t.csv"
    assert main(["bench", "tracker", "--camera-motion", str(d), "--csv", str(csv), "--no-reference"]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if line.startswith("uav")]
    assert [r[0] for r in rows] == ["uav0000120_04775_v", "uav0000306_00230_v"]
    for r in rows:
        ours, bt, gain = float(r[4]), float(r[5]), float(r[7])
        assert 0 < ours <= 1 and 0 < bt <= 1 and gain == pytest.approx(ours - bt, abs=2e-4)
    assert "sequences: 2" in out
    header = csv.read_text().splitlines()[0].split(",")
    assert {"sequence", "mttjdt", "bytetrack_best", "gain", "bytetrack t0.3/b30"} <= set(header)
    assert main(["bench", "tracker", "--camera-motion", str(d), "--sequences", "nope", "--no-reference"]) == 2


def test_idf1_is_what_mttjdt_eval_computes(real_gmc):
    from mttjdt.eval import evaluate_sequence
    from mttjdt.bench.camera import idf1, run_tracker
    from mttjdt.tracking import preset

    seq = make_sequence("uav0000306_00230_v", read_gmc_file(real_gmc / "GMC-uav0000306_00230_v.txt")[:50])
    gt = gt_rows(seq)
    for cfg, pairs in ((preset("mttjdt"), True), (bytetrack_grid()["t0.5/b30"], False)):
        res = run_tracker(seq, cfg, pairs)
        want = evaluate_sequence(gt, res, None, None, protocol="mot", gt_format="motchallenge").metrics["IDF1"]
        assert idf1(gt, res) == pytest.approx(want, abs=1e-12)

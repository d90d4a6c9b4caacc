"""ChainingX on plain detections (``bench tracker --camera-motion DIR --plain``): the camera motion estimated from the
boxes against none and the true one, and the comparison with the peers' rows."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mttjdt.bench.plain import plain_rows, plain_summary
from mttjdt.cli import main

SEQ = "uav0000297_00000_v"  # 146 frames of a real fast pan (the shortest sequence); real_gmc: tests/bench/conftest.py


def test_the_estimate_from_the_boxes_does_what_the_true_motion_does(real_gmc):
    """Measured on scene seed 0 (docs/peers/plain_rows.csv): IDF1 0.883 from the boxes, 0.882 with the true motion,
    0.657 with no compensation; the estimate half a pixel from the truth at the image centre."""
    rows = {r["cmc"]: r for r in plain_rows(real_gmc, scene_seeds=(0,), names=[SEQ], modes=("boxes", "none", "true"))}
    assert abs(rows["boxes"]["IDF1"] - rows["true"]["IDF1"]) < 0.01
    assert rows["boxes"]["IDF1"] - rows["none"]["IDF1"] > 0.2
    assert rows["boxes"]["est_err_median_px"] < 0.8 and rows["boxes"]["est_missing"] == 0.0
    assert "est_err_median_px" not in rows["none"]
    assert rows["boxes"]["frames"] == 146 and rows["boxes"]["tracker"] == "mttjdt/ChainingX-plain"


def test_the_summary_takes_the_best_true_motion_botsort_of_each_run_as_the_oracle():
    ours = [{"seed": 0, "sequence": "a", "frames": 10, "tracker": "mttjdt/ChainingX-plain", "cmc": "boxes",
             "IDF1": 0.80, "MOTA": 0.7, "ms_per_frame": 1.0, "est_err_median_px": 0.5, "est_err_p95_px": 1.0,
             "est_missing": 0.0},
            {"seed": 0, "sequence": "a", "frames": 10, "tracker": "mttjdt/ChainingX-plain", "cmc": "none",
             "IDF1": 0.60, "MOTA": 0.5, "ms_per_frame": 1.0}]
    peers = [{"seed": 0, "sequence": "a", "tracker": "botsort/BoTSORT+truecmc/b30h0.3",
              "family": "botsort/BoTSORT+truecmc", "IDF1": 0.82},
             {"seed": 0, "sequence": "a", "tracker": "boxmot/BotSort+truecmc/b40", "family": "boxmot/BotSort+truecmc",
              "IDF1": 0.79},
             {"seed": 0, "sequence": "a", "tracker": "trackers/SORTTracker/b30", "family": "trackers/SORTTracker",
              "IDF1": 0.85},  # the best peer, but not a true-motion BoT-SORT
             {"seed": 0, "sequence": "a", "tracker": "mttjdt/ChainingX", "family": "mttjdt/ChainingX", "IDF1": 0.99},
             {"seed": 1, "sequence": "a", "tracker": "botsort/BoTSORT+truecmc/b30h0.3",
              "family": "botsort/BoTSORT+truecmc", "IDF1": 0.10}]  # another run
    s = plain_summary(ours, peers).iloc[0]
    assert s["oracle"] == "botsort/BoTSORT+truecmc/b30h0.3" and s["oracle_IDF1"] == 0.82
    assert s["gain_vs_oracle"] == pytest.approx(-0.02)
    assert s["best_peer"] == "trackers/SORTTracker/b30" and s["gain_vs_best_peer"] == pytest.approx(-0.05)
    assert s["chainingx_plain_nocmc_IDF1"] == 0.60 and np.isnan(s["chainingx_plain_truecmc_IDF1"])
    assert np.isnan(plain_summary(ours).iloc[0]["oracle_IDF1"])


def test_cli_plain_writes_rows_and_summary_and_rejects_bad_input(real_gmc, tmp_path, capsys):
    rows_csv = tmp_path / "peers.csv"
    pd.DataFrame([{"seed": 0, "sequence": SEQ, "tracker": "botsort/BoTSORT+truecmc/b30h0.3",
                   "family": "botsort/BoTSORT+truecmc", "IDF1": 0.8807}]).to_csv(rows_csv, index=False)
    out = tmp_path / "plain.csv"
    assert main(["bench", "tracker", "--camera-motion", str(real_gmc), "--plain", "--sequences", SEQ,
                 "--scene-seeds", "0", "--peers-rows", str(rows_csv), "--csv", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "behind on 0 of 1 runs" in printed
    assert len(pd.read_csv(out)) == 4 and len(pd.read_csv(tmp_path / "plain_summary.csv")) == 1
    assert main(["bench", "tracker", "--plain"]) == 2
    assert "--camera-motion" in capsys.readouterr().err
    assert main(["bench", "tracker", "--camera-motion", str(real_gmc), "--plain", "--peers-rows",
                 str(tmp_path / "nope.csv")]) == 2
    assert "not found" in capsys.readouterr().err

"""The tracker_tuning report block on hand-made tuner outputs: the paired per-sequence changes, their interval and
Holm's correction computed here by hand, and the wording that follows from them."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest
from scipy import stats

from mttjdt.errors import InputError
from mttjdt.studies.report_tuning import tracker_tuning_block

SCORES = {"MOTA": 0.4, "IDF1": 0.6, "HOTA": 0.5, "FP": 10.0, "FN": 20.0, "IDSW": 3.0}


def _folder(tmp_path, name, chosen, mota_gain, idf1_gain):
    d = tmp_path / name
    d.mkdir()
    rec = {"chosen": chosen, "preset_values": {"high_score_thresh": 0.3, "new_track_thresh": 0.3},
           "tune_preset": SCORES, "tune_chosen": {**SCORES, "MOTA": 0.45}, "settings_tried": 61,
           "tune_sequences": 16,
           "heldout": {"val": {"sequences": len(mota_gain), "preset": SCORES,
                               "chosen": {**SCORES, "MOTA": 0.42, "IDF1": 0.61}}}}
    (d / "chosen.json").write_text(json.dumps(rec))
    rows = [{"split": "val", "sequence": f"s{i}", "MOTA_preset": 0.4, "MOTA_chosen": 0.4 + g,
             "IDF1_preset": 0.6, "IDF1_chosen": 0.6 + h} for i, (g, h) in enumerate(zip(mota_gain, idf1_gain))]
    pd.DataFrame(rows).to_csv(d / "heldout.csv", index=False)
    return d


def test_block_numbers_by_hand(tmp_path):
    a = _folder(tmp_path, "a", {"new_track_thresh": 0.5}, [0.02, 0.03, 0.025, 0.02], [0.01, -0.01, 0.0, 0.006])
    b = _folder(tmp_path, "b", {}, [0.0] * 4, [0.0] * 4)
    block = tracker_tuning_block({"model-a": a, "model-b": b})
    assert "| model-a | `new_track_thresh` 0.3 -> 0.5 | 40.0 / 60.0 -> 45.0 / 60.0 (61 settings, 16 sequences) | " \
           "val (4 seq.) 40.0 / 60.0 -> 42.0 / 61.0 |" in block
    assert "| model-b | none (the preset wins) |" in block
    # model-a MOTA: differences 2, 3, 2.5, 2 points
    d = [2.0, 3.0, 2.5, 2.0]
    mean, se = sum(d) / 4, stats.tstd(d) / 2
    p = 2 * stats.t.sf(mean / se, 3)
    e = [1.0, -1.0, 0.0, 0.6]
    pe = 2 * stats.t.sf(abs(sum(e) / 4) / (stats.tstd(e) / 2), 3)
    # Holm over the four effects; model-b's zero-spread, zero-mean effects have p 1
    ps = sorted([p, pe, 1.0, 1.0])
    adj = [min(1, max(ps[k] * (4 - k) for k in range(j + 1))) for j in range(4)]
    half = stats.t.ppf(0.975, 3) * se
    assert f"**{mean:+.2f} [{mean - half:+.2f}, {mean + half:+.2f}], p_holm {adj[0]:.2g} (4 sequences)**: the " \
           "choice is better on held-out data." in block
    assert f"model-a IDF1: {sum(e) / 4:+.2f}" in block and "not resolved on these sequences" in block
    assert "model-b MOTA: no change (the preset kept)." in block
    assert "MOTA gained on the tune split by the choice: model-a +5.0; model-b +5.0." in block
    assert f"The held-out MOTA intervals are {half:.1f}, 0.0 points either side" in block
    assert math.isclose(adj[1], min(1, max(ps[0] * 4, ps[1] * 3)))


def test_missing_folder_is_a_clear_error(tmp_path):
    with pytest.raises(InputError, match="no chosen.json"):
        tracker_tuning_block({"m": tmp_path})
    with pytest.raises(InputError, match="at least one"):
        tracker_tuning_block({})

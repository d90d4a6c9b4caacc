"""The finetune report block: a runs.csv made by hand, the per-seed changes, the t interval and Holm's correction
computed here by hand (scipy's t quantile and distribution, as an independent check)."""

from __future__ import annotations

import pandas as pd
import pytest
from scipy import stats

from mttjdt.errors import InputError
from mttjdt.studies.report_finetune import finetune_block


def _runs(tmp_path, rows):
    cols = ["lr", "train_seed", "steps", "train_s", "precision", "mota_ft", "idf1_ft", "hota_ft", "mota_packaged",
            "idf1_packaged", "hota_packaged"]
    pd.DataFrame(rows, columns=cols).to_csv(tmp_path / "runs.csv", index=False)
    return {"runs": tmp_path}


def _t(d):
    """mean, 95% half-width and two-sided p of a one-sample t over seeds, from scipy directly."""
    d = pd.Series(d)
    se = d.std() / len(d) ** 0.5
    return d.mean(), stats.t.ppf(0.975, len(d) - 1) * se, 2 * stats.t.sf(abs(d.mean()) / se, len(d) - 1)


def test_changes_interval_and_holm(tmp_path):
    pk = (0.415, 0.598, 0.52)
    src = _runs(tmp_path, [
        (5e-4, 1, 790, 401.0, "fp32", 0.389, 0.581, 0.5, *pk),  # -2.6 / -1.7 (rows out of seed order)
        (5e-4, 0, 800, 400.0, "fp32", 0.392, 0.587, 0.5, *pk),  # -2.3 / -1.1
        (3e-5, 0, 810, 400.0, "fp32", 0.416, 0.599, 0.5, *pk),  # +0.1 / +0.1
        (3e-5, 1, 805, 400.0, "fp32", 0.414, 0.601, 0.5, *pk)])  # -0.1 / +0.3
    block = finetune_block(src)
    rows = {ln.split(" | ")[3]: ln for ln in block.splitlines()[2:] if ln.startswith("| ")}
    def pts(*ft):  # the changes in points, computed as the block must (fine-tuned minus packaged, x 100)
        return [100 * (f - base) for f, base in ft]

    m_hi, i_hi = _t(pts((0.392, 0.415), (0.389, 0.415))), _t(pts((0.587, 0.598), (0.581, 0.598)))
    m_lo, i_lo = _t(pts((0.416, 0.415), (0.414, 0.415))), _t(pts((0.599, 0.598), (0.601, 0.598)))
    assert [round(x[2], 4) for x in (m_hi, i_hi, m_lo, i_lo)] == [0.0389, 0.1344, 1.0, 0.2952]
    # Holm over the four: 0.0389 x 4, 0.1344 x 3, 0.2952 x 2, 1 x 1 (already increasing)
    h = [m_hi[2] * 4, i_hi[2] * 3, i_lo[2] * 2, 1.0]
    assert rows["0.0005"] == (
        f"| chosen again on the tune split | nothing | 1 | 0.0005 | 0, 1 | 800 (400), 790 (401) | -2.3 / -1.1, -2.6 / -1.7 | "
        f"{m_hi[0]:+.1f} [{m_hi[0] - m_hi[1]:+.1f}, {m_hi[0] + m_hi[1]:+.1f}], {h[0]:.2g} | "
        f"-1.4 [{i_hi[0] - i_hi[1]:+.1f}, {i_hi[0] + i_hi[1]:+.1f}], {h[1]:.2g} |")
    assert "[-4.4, -0.5], 0.16 | -1.4 [-5.2, +2.4], 0.4 |" in rows["0.0005"]
    assert rows["3e-05"].endswith(f"| +0.1 / +0.1, -0.1 / +0.3 | +0.0 [-1.3, +1.3], {h[3]:.2g} | "
                                  f"+0.2 [-1.1, +1.5], {h[2]:.2g} |")
    assert "The packaged model scores MOTA 41.5 / IDF1 59.8" in block
    assert "No change is resolved" in block


def test_a_change_that_survives_holm_is_called_a_finding(tmp_path):
    pk = (0.415, 0.598, 0.52)
    src = _runs(tmp_path, [(5e-4, s, 800, 400.0, "fp32", 0.385 + 0.001 * s, 0.580, 0.5, *pk) for s in range(5)])
    block = finetune_block(src)  # MOTA -3.0 .. -2.6 over five seeds: p ~ 1e-6; IDF1 -1.8 everywhere: spread 0
    assert "thresholds tune, fixed nothing, mix 1, lr 0.0005: MOTA -2.8 is a finding" in block


def test_rows_by_threshold_source(tmp_path):
    pk = (0.415, 0.598, 0.52)
    rows = [(lr, s, 800, 400.0, "fp32", 0.40 + 0.001 * s, 0.59, 0.5, *pk) for lr in (3e-5,) for s in range(2)]
    src = _runs(tmp_path, rows)
    t = pd.read_csv(tmp_path / "runs.csv")
    t.insert(2, "thresholds", ["packaged", "tune"])
    t.to_csv(tmp_path / "runs.csv", index=False)
    lines = [ln for ln in finetune_block(src).split("\n\n")[0].splitlines()[2:] if ln.startswith("| ")]
    assert [ln.split(" | ")[0] for ln in lines] == ["| the packaged model's", "| chosen again on the tune split"]
    assert "| nothing | 1 | 3e-05 | 0 | 800 (400) | -1.5 / -0.8 | -1.5 | -0.8 |" in lines[0]  # one seed: no interval


def test_rows_by_what_was_fixed(tmp_path):
    """A runs.csv with a freeze column (blank = a row from before it: everything trained) splits rows by it."""
    pk = (0.415, 0.598, 0.52)
    src = _runs(tmp_path, [(5e-4, s, 800, 400.0, "fp32", 0.41 + 0.002 * s, 0.59, 0.5, *pk) for s in range(4)])
    t = pd.read_csv(tmp_path / "runs.csv")
    t.insert(2, "thresholds", "packaged")
    t.insert(3, "freeze", [None, None, "batchnorm", "batchnorm"])
    t.to_csv(tmp_path / "runs.csv", index=False)
    lines = [ln for ln in finetune_block(src).split("\n\n")[0].splitlines()[2:] if ln.startswith("| ")]
    assert [ln.split(" | ")[1] for ln in lines] == ["backbone BatchNorms", "nothing"]
    assert "| 0, 1 |" in lines[1] and "| -0.5 / -0.8, -0.3 / -0.8 |" in lines[1]
    assert "| 2, 3 |" in lines[0] and "| -0.1 / -0.8, +0.1 / -0.8 |" in lines[0]


def test_rows_by_share_of_the_fine_tuned_weights(tmp_path):
    """A mix column (blank = 1: not interpolated) splits rows by it, the interpolated row first (sorted)."""
    pk = (0.415, 0.598, 0.52)
    src = _runs(tmp_path, [(5e-4, s % 2, 800, 400.0, "fp32", 0.40 + 0.01 * (s // 2), 0.59, 0.5, *pk)
                           for s in range(4)])
    t = pd.read_csv(tmp_path / "runs.csv")
    t.insert(2, "mix", [None, None, 0.5, 0.5])
    t.to_csv(tmp_path / "runs.csv", index=False)
    lines = [ln for ln in finetune_block(src).split("\n\n")[0].splitlines()[2:] if ln.startswith("| ")]
    assert [ln.split(" | ")[2] for ln in lines] == ["0.5", "1"]
    assert "| -0.5 / -0.8, -0.5 / -0.8 |" in lines[0] and "| -1.5 / -0.8, -1.5 / -0.8 |" in lines[1]


def test_empty_and_missing(tmp_path):
    with pytest.raises(InputError, match="expected a CSV"):
        finetune_block({"runs": tmp_path})
    with pytest.raises(InputError, match="no runs"):
        finetune_block(_runs(tmp_path, []))


def test_one_change_effects_pair_by_seed(tmp_path):
    """Freezing against training everything, and the midpoint against the same weights: differences per seed of
    the two rows' own scores (not of their changes against the packaged model), computed here by hand."""
    pk = (0.415, 0.598, 0.52)
    mota = {("none", 1.0): (0.40, 0.41), ("backbone", 1.0): (0.42, 0.44), ("backbone", 0.5): (0.43, 0.43)}
    rows = [(5e-4, s, "packaged", f, mix, 800, 400.0, "fp32", m[s], 0.59 + 0.01 * s, 0.5, *pk)
            for (f, mix), m in mota.items() for s in (1, 0)]
    cols = ["lr", "train_seed", "thresholds", "freeze", "mix", "steps", "train_s", "precision", "mota_ft", "idf1_ft",
            "hota_ft", "mota_packaged", "idf1_packaged", "hota_packaged"]
    pd.DataFrame(rows, columns=cols).to_csv(tmp_path / "runs.csv", index=False)
    block = finetune_block({"runs": tmp_path})
    effects = [ln for ln in block.split("one change, paired by seed")[1].splitlines() if ln.startswith("| ")]
    by_name = {ln.split(" | ")[0][2:]: ln for ln in effects}
    assert set(by_name) == {"fix the whole backbone (share 1, lr 0.0005) vs fix nothing",
                            "share 0.5 of the fine-tuned weights vs all (fixed: whole backbone, lr 0.0005)"}
    m_freeze, m_mix = _t([2.0, 3.0]), _t([1.0, -1.0])  # seeds 0, 1: 42 - 40, 44 - 41; 43 - 42, 43 - 44
    # Holm over four tests: the two MOTA effects and two IDF1 effects with zero spread (p nan, kept last)
    freeze = by_name["fix the whole backbone (share 1, lr 0.0005) vs fix nothing"]
    assert freeze.startswith("| fix the whole backbone (share 1, lr 0.0005) vs fix nothing | 0, 1 | +2.0, +3.0 | "
                             f"+2.5 [{2.5 - m_freeze[1]:+.1f}, {2.5 + m_freeze[1]:+.1f}], ")
    assert "| +1.0, -1.0 | +0.0 [" in by_name["share 0.5 of the fine-tuned weights vs all (fixed: whole backbone, "
                                          "lr 0.0005)"]
    assert "No one-setting effect is resolved" in block
    # a table without two rows that differ in one setting has no effects table
    only = tmp_path / "one"
    only.mkdir()
    pd.DataFrame(rows[:2], columns=cols).to_csv(only / "runs.csv", index=False)
    assert "one change" not in finetune_block({"runs": only})

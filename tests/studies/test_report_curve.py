"""The learning_curve report block: the log-linear reading of a line's last stage against its targets."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from mttjdt.errors import InputError
from mttjdt.studies.report import GENERATORS
from mttjdt.studies.report_curve import extrapolate, learning_curve_block


def test_extrapolate_by_hand():
    # 1,000 -> 2,000 steps (one doubling) gained 0.03; 0.06 short of the target: two more doublings, from 2,000 to
    # 8,000 steps, so 6,000 more
    e = extrapolate(1000, 0.40, 2000, 0.43, 0.49)
    assert e["gain"] == pytest.approx(0.03)
    assert e["doublings"] == pytest.approx(2.0)
    assert e["more_steps"] == pytest.approx(6000.0)
    # a stage of half a doubling (1,000 -> 1,414 steps) that gained 0.01 is worth 0.02 a doubling
    e = extrapolate(1000, 0.40, 1000 * math.sqrt(2), 0.41, 0.43)
    assert e["gain"] == pytest.approx(0.02) and e["doublings"] == pytest.approx(1.0)
    assert e["more_steps"] == pytest.approx(1000 * math.sqrt(2))


def test_extrapolate_met_flat_and_invalid():
    assert extrapolate(1000, 0.40, 2000, 0.50, 0.45) == {"gain": pytest.approx(0.10), "doublings": 0.0,
                                                         "more_steps": 0.0}
    flat = extrapolate(1000, 0.45, 2000, 0.44, 0.50)  # the stage lost: no doubling reaches the target
    assert flat["doublings"] is None and flat["more_steps"] is None and flat["gain"] == pytest.approx(-0.01)
    with pytest.raises(ValueError, match="steps_prev < steps_last"):
        extrapolate(2000, 0.4, 2000, 0.5, 0.6)
    with pytest.raises(ValueError):
        extrapolate(0, 0.4, 2000, 0.5, 0.6)


def _write(folder, points, targets, steps):
    folder.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(points).to_csv(folder / "points.csv", index=False)
    pd.DataFrame(targets).to_csv(folder / "targets.csv", index=False)
    pd.DataFrame(steps).to_csv(folder / "steps.csv", index=False)


def _point(line, model, steps, seed, mota, idf1, split="demo_val", stage=None):
    return {"line": line, "stage": {"v1": 0, "v2": 1}[model] if stage is None else stage, "model": model, "total_steps": steps, "train_seed": seed, "split": split,
            "input_scale": 1.2, "MOTA": mota, "IDF1": idf1, "HOTA": 0.5, "FP": 1, "FN": 2, "IDSW": 3, "mAP50": 0.4,
            "machine": "AVX2, torch fp32"}


def test_block_reads_the_mean_of_the_last_stage_and_its_spread(tmp_path):
    # the two seeds of the last stage reached slightly different step counts (a time budget): their mean is the
    # stage's, 20,000
    points = [_point("fast", "v1", 10000, 0, 0.40, 0.60),
              _point("fast", "v2", 19900, 1, 0.42, 0.61), _point("fast", "v2", 20100, 2, 0.44, 0.61)]
    targets = [{"line": "fast", "split": "demo_val", "metric": "MOTA", "target": 0.49},
               {"line": "fast", "split": "demo_val", "metric": "IDF1", "target": 0.60}]
    steps = [{"line": "fast", "threads": 1, "step_s": 0.5, "machine": "AVX2", "source": "log.jsonl"}]
    _write(tmp_path / "c", points, targets, steps)
    text = learning_curve_block({"curve": tmp_path / "c"})
    # MOTA: 0.40 -> mean(0.42, 0.44) = 0.43 over one doubling, +3.0 a doubling; 6 short: 2 doublings, 60,000 more
    # steps, at 0.5 s a step 8.3 h
    row = next(x for x in text.splitlines() if x.startswith("| fast | demo_val | MOTA |"))
    assert row == ("| fast | demo_val | MOTA | 43.0% | 2.0 (2 seeds) | +3.0 | 49% | 2.0 | 60,000 | "
                   "8 h at 1 thread(s) |")
    idf1 = next(x for x in text.splitlines() if x.startswith("| fast | demo_val | IDF1 |"))
    assert "| met | 0 | 0 |" in idf1
    assert "| fast | v2 | 20,100 | 2 | demo_val | 44.0% | 61.0% | 0.400 |" in text
    assert "fast 0.50 s a step at 1 thread(s) on AVX2 (log.jsonl)" in text
    assert GENERATORS["learning_curve"] is learning_curve_block
    # the last stage against v1: MOTA differences 2 and 4 points, mean 3, sd sqrt(2), se 1, t(0.975, 1) = 12.706:
    # [-9.7, +15.7], p = 2 * P(T_1 > 3) = 0.2048; IDF1 differences 1 and 1 (no spread): [+1.0, +1.0], p 0; Holm
    # over the two rows: 0 and 0.2048
    mota = next(x for x in text.splitlines() if x.startswith("| fast | demo_val | MOTA | 2 |"))
    assert mota == "| fast | demo_val | MOTA | 2 | +3.0 | [-9.7, +15.7] | 0.205 | 0.205 | no |"
    idf1 = next(x for x in text.splitlines() if x.startswith("| fast | demo_val | IDF1 | 2 |"))
    assert idf1 == "| fast | demo_val | IDF1 | 2 | +1.0 | [+1.0, +1.0] | 0 | 0 | yes |"
    assert "How the reading one stage earlier fared" not in text  # two stages: nothing to check a reading against


def test_the_last_stage_reads_against_the_run_it_continued(tmp_path):
    # stage 1 has two seeds; stage 2's two runs both continued stage 1's seed 1 (parent_seed 1), so the gain and
    # the test read from seed 1's point (0.42 at 20,000 steps), not from stage 1's mean (0.43)
    def pt(model, steps, seed, parent, mota, stage):
        return {**_point("fast", model, steps, seed, mota, 0.6, stage=stage), "parent_seed": parent}

    points = [pt("v1", 10000, 0, None, 0.40, 0), pt("v2", 20000, 1, 0, 0.42, 1), pt("v2b", 20000, 2, 0, 0.44, 1),
              pt("v3", 40000, 1, 1, 0.45, 2), pt("v3", 40000, 2, 1, 0.47, 2)]
    targets = [{"line": "fast", "split": "demo_val", "metric": "MOTA", "target": 0.52}]
    steps = [{"line": "fast", "threads": 1, "step_s": 0.5, "machine": "AVX2", "source": "log.jsonl"}]
    _write(tmp_path / "c", points, targets, steps)
    text = learning_curve_block({"curve": tmp_path / "c"})
    # 0.42 -> mean(0.45, 0.47) = 0.46 over one doubling (20,000 -> 40,000): +4.0 a doubling; 6 short: 1.5
    # doublings, 40,000 * (2 ** 1.5 - 1) = 73,137 more steps, 10 h at 0.5 s a step
    row = next(x for x in text.splitlines() if x.startswith("| fast | demo_val | MOTA | 46.0%"))
    assert row == "| fast | demo_val | MOTA | 46.0% | 2.0 (2 seeds) | +4.0 | 52% | 1.5 | 73,137 | 10 h at 1 thread(s) |"
    # the test: differences 3 and 5 against seed 1's 42: mean 4, sd sqrt(2), se 1, t(0.975, 1) = 12.706
    mota = next(x for x in text.splitlines() if x.startswith("| fast | demo_val | MOTA | 2 |"))
    assert mota.startswith("| fast | demo_val | MOTA | 2 | +4.0 | [-8.7, +16.7] |")
    # the backtest: stage 1 read against its parent (v1, 0.40 at 10,000 steps): mean(0.42, 0.44) = 0.43 at 20,000,
    # +3.0 a doubling, so at stage 2's 40,000 steps it predicted 0.46; stage 2 measured mean(0.45, 0.47) = 0.46
    back = next(x for x in text.splitlines() if x.startswith("| fast | demo_val | MOTA | 1 |"))
    assert back == "| fast | demo_val | MOTA | 1 | +3.0 | 40,000 | 46.0% | 46.0% | +0.0 |"
    # a parent seed the previous stage does not have is an error that names both
    points[-1]["parent_seed"] = points[-2]["parent_seed"] = 7
    _write(tmp_path / "bad", points, targets, steps)
    with pytest.raises(InputError, match=r"continues seed\(s\) \[7\], but stage 1 has seeds \[1, 2\]"):
        learning_curve_block({"curve": tmp_path / "bad"})


def test_block_errors(tmp_path):
    targets = [{"line": "fast", "split": "demo_val", "metric": "MOTA", "target": 0.49}]
    steps = [{"line": "fast", "threads": 1, "step_s": 0.5, "machine": "AVX2", "source": "x"}]
    _write(tmp_path / "one", [_point("fast", "v1", 10000, 0, 0.4, 0.6)], targets, steps)
    with pytest.raises(InputError, match="two stages"):
        learning_curve_block({"curve": tmp_path / "one"})
    _write(tmp_path / "nostep", [_point("fast", "v1", 10000, 0, 0.4, 0.6), _point("fast", "v2", 20000, 1, 0.5, 0.6)],
           targets, [{"line": "default", "threads": 2, "step_s": 1.0, "machine": "AVX2", "source": "x"}])
    with pytest.raises(InputError, match="no step time for line 'fast'"):
        learning_curve_block({"curve": tmp_path / "nostep"})
    with pytest.raises(InputError, match="one source"):
        learning_curve_block({"a": tmp_path, "b": tmp_path})
    with pytest.raises(InputError, match="expected a CSV"):
        learning_curve_block({"curve": tmp_path / "missing"})

"""mttjdt.studies.report_costs: the study_costs block from a hand-made costs.csv, every figure computed by hand."""

from __future__ import annotations

import pandas as pd
import pytest

from mttjdt.errors import InputError
from mttjdt.studies.report_costs import study_costs_block


def _costs(folder, rows):
    folder.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows, columns=["stage", "label", "seed", "steps", "wall_s", "threads", "cpu_kind", "cpu_name",
                                "precision", "folder"]).to_csv(folder / "costs.csv", index=False)
    return folder


def test_costs_per_training_and_the_five_seed_projection(tmp_path):
    d = _costs(tmp_path / "ab", [
        ("train", "BM", 3, 1200, 960.0, 2, "AVX2", "AMD EPYC", "auto", "models/a"),
        ("train", "BM+M1", 3, 1200, 1000.0, 2, "AVX2", "AMD EPYC", "auto", "models/b"),
        ("train", "BM+M1+M2", 3, 1200, None, None, None, None, None, "models/c"),  # finished before timing: ignored
        ("detect", "BM", 3, None, 110.0, 2, "AVX2", "AMD EPYC", None, "detections/a"),
        ("detect", "BM+M1", 3, None, 130.0, 2, "AVX2", "AMD EPYC", None, "detections/b"),
    ])
    md = study_costs_block({"seeds 3-4": d})
    (row,) = [line for line in md.splitlines() if line.startswith("| seeds 3-4 |")]
    cells = [c.strip() for c in row.strip("|").split("|")]
    # median wall 980 s = 16.3 min; 980 / 1200 = 0.82 s a step; 980 s x 2 threads = 0.54 CPU-h; pass 120 s = 2.0 min
    # 5 seeds x 3 trainings x (980 + 120) s x 2 threads = 9.2 CPU-h; wall 15, 5 and 1 x 1100 s = 4.6 / 1.5 / 0.3 h
    assert cells == ["seeds 3-4", "AMD EPYC (AVX2, 2)", "2", "1,200", "16.3 min", "0.82", "0.54", "2.0 min", "9.2",
                     "4.6 h / 1.5 h / 0.3 h"]


def test_a_costs_file_without_timed_trainings_is_an_input_error(tmp_path):
    d = _costs(tmp_path / "ab", [("train", "BM", 0, 1200, None, None, None, None, None, "models/a")])
    with pytest.raises(InputError, match="no timed training"):
        study_costs_block({"x": d})
    with pytest.raises(InputError, match="costs.csv"):
        study_costs_block({"x": tmp_path / "missing"})


def test_untimed_network_passes_are_said_and_left_out(tmp_path):
    d = _costs(tmp_path / "ab", [("train", "BM", 3, 1000, 900.0, 2, "AVX2", "AMD EPYC", "auto", "models/a")])
    (row,) = [line for line in study_costs_block({"s": d}).splitlines() if line.startswith("| s |")]
    cells = [c.strip() for c in row.strip("|").split("|")]
    # 15 trainings x 900 s x 2 threads = 7.5 CPU-h; 15 x 900 s on one machine = 3.75 h -> "3.8 h"
    assert cells[7:] == ["not timed", "7.5", "3.8 h / 1.2 h / 0.2 h"]

"""The tiny_scale report block: analysis and track outputs made by hand for two scales and one split."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from mttjdt.errors import InputError
from mttjdt.studies.report_tiny import tiny_scale_block


def _scale(root, split, tiny, fn, mota, idf1, ms_a, ms_b, below=50):
    d = root / split
    (d / "errors").mkdir(parents=True)
    (d / "track").mkdir()
    (d / "errors" / "errors.json").write_text(json.dumps({"base": {"MOTA": mota, "IDF1": idf1, "FN": fn,
                                                                        "FP": fn // 10, "IDSW": fn // 100}}))
    pd.DataFrame([{"kind": "FN", "cause": "never_detected/tiny", "count": tiny},
                  {"kind": "FN", "cause": "below_threshold", "count": below},
                  {"kind": "FP", "cause": "below_threshold", "count": 777},
                  {"kind": "FP", "cause": "never_detected/tiny", "count": 999}]).to_csv(
        d / "errors" / "errors_by_cause.csv", index=False)
    stages = lambda total: {"read": 9.0, "preprocess": 1.0, "backbone": total - 4.0, "head": 1.0, "decode": 1.0,
                            "tracker": 1.0}
    (d / "track" / "manifest.json").write_text(json.dumps({"done": {"a": {"median_ms": stages(ms_a)},
                                                                    "b": {"median_ms": stages(ms_b)}}}))


def test_rows_and_changes(tmp_path):
    _scale(tmp_path / "s12", "demo_val", 400, 1000, 0.41, 0.59, 200.0, 220.0)
    _scale(tmp_path / "s14", "demo_val", 300, 950, 0.425, 0.60, 280.0, 300.0, below=1234)
    block = tiny_scale_block({"x1.2": tmp_path / "s12", "x1.4": tmp_path / "s14"})
    # the read is not in the frame's cost (the reader thread overlaps it); mean over the sequences' sums
    assert "| demo_val | x1.2 | 400 | 50 | 1,000 | 100 | 10 | 41.0 / 59.0 | 210.0 |" in block
    assert "| demo_val | x1.4 | 300 | 1,234 | 950 | 95 | 9 | 42.5 / 60.0 | 290.0 |" in block
    assert ("- demo_val, x1.4 against x1.2: tiny misses -100 (-25%), below the threshold +1,184, all misses -50, "
            "FP -5, IDSW -1, MOTA +1.5, IDF1 +1.0, cost x1.38 a frame.") in block


def test_errors(tmp_path):
    with pytest.raises(InputError, match="at least two scales"):
        tiny_scale_block({"x1.2": tmp_path})
    (tmp_path / "a" / "demo_val").mkdir(parents=True)
    with pytest.raises(InputError, match="errors.json"):
        tiny_scale_block({"x1.2": tmp_path / "a", "x1.4": tmp_path / "a"})

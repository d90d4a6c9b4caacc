"""The int8_rule report block: records and eval files made by hand, the losses, bounds and verdicts computed here
by hand."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest

from mttjdt.errors import InputError
from mttjdt.studies.report_int8 import heldout_loss, int8_auto_block, int8_rule_block

M = "toy"


def _record(folder, graphs, fp32, int8, se, seqs=12, frames=720):
    acc = {"mota_fp32": fp32, "mota_int8": int8, "mota_loss_se": se, "split": "tune_x", "sequences": seqs,
           "frames": frames}
    (folder / f"{M}-{graphs}.model.json").write_text(json.dumps({"variants": {"int8": {"accuracy": acc}}}))


def _eval(folder, tag, per_seq):
    """per_seq: name -> (GT boxes, FN, FP, IDSW)."""
    d = {s: {"num_objects": g, "FN": fn, "FP": fp, "IDSW": sw} for s, (g, fn, fp, sw) in per_seq.items()}
    gt = sum(v[0] for v in per_seq.values())
    err = sum(sum(v[1:]) for v in per_seq.values())
    d["OVERALL"] = {"MOTA": 1 - err / gt, "IDF1": 0.6}
    (folder / f"{tag}.json").write_text(json.dumps(d))


def _timing(model, precision, bits, quantizer, ms):
    return {"model": model, "engine": "openvino", "precision": precision, "weight_bits": bits,
            "quantizer": quantizer, "sequence": "a", "frames": 10, "read_ms": 0.0, "preprocess_ms": 0.0,
            "backbone_ms": ms, "head_ms": 0.0, "decode_ms": 0.0, "tracker_ms": 0.0}


@pytest.fixture
def study(tmp_path):
    _record(tmp_path, "w8", 0.420, 0.416, 0.008)  # loss 0.4, bound 0.4 + 1.645 * 0.8 = 1.716: fp32
    _record(tmp_path, "nncf", 0.420, 0.4196, 0.004)  # loss 0.04, bound 0.04 + 0.658 = 0.698: int8
    _record(tmp_path, "w7", 0.420, 0.414, 0.002)  # loss 0.6, bound 0.929: int8, but slower than NNCF here
    pd.DataFrame([_timing(M, "fp32", 8, None, 80.0), _timing(M, "int8", 8, "onnxruntime", 50.0),
                  _timing(M, "int8", 8, "nncf", 40.0), _timing(M, "int8", 7, "onnxruntime", 45.0)]
                 ).to_csv(tmp_path / "track_timings.csv", index=False)
    _eval(tmp_path, f"{M}-openvino-fp32-w8", {"a": (100, 30, 10, 0), "b": (200, 50, 20, 2), "c": (100, 20, 10, 0)})
    # errors int8 - fp32: a +2, b 0, c +6 (the hand-computed case of tests/deploy/test_accuracy.py)
    _eval(tmp_path, f"{M}-openvino-int8-nncf", {"a": (100, 31, 11, 0), "b": (200, 50, 21, 1),
                                                "c": (100, 24, 12, 0)})
    return tmp_path


def test_heldout_loss_pools_the_sequences(study):
    loss, se = heldout_loss(study / f"{M}-openvino-fp32-w8.json", study / f"{M}-openvino-int8-nncf.json")
    assert loss == pytest.approx(8 / 400)
    assert se == pytest.approx(math.sqrt(2 / 3 * sum((x - 1 / 45) ** 2 for x in (6 / 300, 8 / 200, 2 / 300))))


def test_rows_verdicts_and_the_fastest_accepted_export(study):
    block = int8_rule_block({"runs": study})
    rows = {ln.split(" | ")[1]: ln for ln in block.splitlines() if ln.startswith(f"| {M} |")}
    assert "| tune_x (12 x 60) | +0.4 +- 0.8 | 1.7 | fp32 |  | 20.0 (12.5) |" in rows["ONNX Runtime's, 8-bit weights"]
    assert "| +0.0 +- 0.4 | 0.7 | int8 | +2.0 +- 1.9 | 25.0 (12.5) |" in rows["NNCF's"]
    assert "| +0.6 +- 0.2 | 0.9 | int8 |  | 22.2 (12.5) |" in rows["ONNX Runtime's, 7-bit weights"]
    # NNCF's graphs are the fastest accepted; MOTA from the eval files: fp32 1 - 142/400, int8 1 - 150/400
    assert (f"- `{M}`: NNCF's int8 graphs, **25.0 fps** at MOTA / IDF1 62.5 / 60.0 on demo val, against OpenVINO "
            "fp32's 12.5 fps at 64.5 / 60.0.") in block
    assert int8_auto_block({"runs": study}).splitlines() == [ln for ln in block.splitlines() if ln.startswith("- ")]


def test_no_export_passes_and_bad_folders(study, tmp_path_factory):
    for f in study.glob("*.model.json"):
        f.unlink()
    _record(study, "w8", 0.42, 0.40, 0.001)  # 2 points lost
    assert f"- `{M}`: no export passes; OpenVINO fp32, 12.5 fps" in int8_rule_block({"runs": study})
    _record(study, "w8", 0.42, 0.419, None, seqs=1, frames=60)  # one sequence: no error, so no bound
    assert "| tune_x (1 x 60) | +0.1 |  | fp32 |" in int8_rule_block({"runs": study})
    with pytest.raises(InputError, match="no <model>-<graphs>.model.json"):
        int8_rule_block({"runs": tmp_path_factory.mktemp("empty")})
    (study / f"{M}-fp16.model.json").write_text("{}")
    with pytest.raises(InputError, match="expected <model>-"):
        int8_rule_block({"runs": study})


def test_a_timings_table_from_before_nncf(study):
    """Older track_timings.csv files have no quantizer column: their int8 rows are ONNX Runtime's."""
    t = pd.read_csv(study / "track_timings.csv")
    t = t[t.quantizer.fillna("") != "nncf"].drop(columns="quantizer")
    t.to_csv(study / "track_timings.csv", index=False)
    rows = {ln.split(" | ")[1]: ln for ln in int8_rule_block({"runs": study}).splitlines() if ln.startswith(f"| {M} |")}
    assert rows["ONNX Runtime's, 8-bit weights"].endswith("| 20.0 (12.5) |")
    assert rows["NNCF's"].endswith("| not tracked (12.5) |")  # no NNCF run in such a table

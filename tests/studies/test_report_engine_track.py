"""scripts/track_timings.py and the engine_track report block: `mttjdt track` manifests made by hand, their stage
medians averaged over sequences and summed here by hand, NNCF's graphs told apart from ONNX Runtime's."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from mttjdt.studies.report import engine_track_block

ROOT = Path(__file__).resolve().parents[2]
M = "toy-model"


def _run(folder: Path, per_seq: dict[str, dict[str, float]]) -> Path:
    folder.mkdir(parents=True)
    done = {seq: {"frames": 10, "median_ms": ms} for seq, ms in per_seq.items()}
    (folder / "manifest.json").write_text(json.dumps({"done": done}))
    return folder


def _ms(pre, bb, head, dec, trk):
    return {"read": 0.01, "preprocess": pre, "backbone": bb, "head": head, "decode": dec, "tracker": trk}


def _timings(tmp_path: Path, *runs: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "track_timings.py"),
                           str(tmp_path / "out" / "track_timings.csv"), *map(str, runs)],
                          capture_output=True, text=True, cwd=ROOT)


def test_rows_and_block(tmp_path):
    ov = tmp_path / "ov"
    r_fp32 = _run(ov / f"{M}-openvino-fp32-w8", {"a": _ms(2, 30, 20, 4, 2), "b": _ms(4, 50, 40, 6, 4)})
    r_w7 = _run(ov / f"{M}-openvino-int8-w7", {"a": _ms(2, 20, 10, 4, 2)})
    r_nncf = _run(ov / f"{M}-openvino-int8-nncf", {"a": _ms(2, 15, 9, 3, 1)})
    r_torch = _run(ov / f"{M}-torch-bf16", {"a": _ms(1, 10, 5, 3, 1)})
    p = _timings(tmp_path, r_fp32, r_w7, r_nncf, r_torch)
    assert p.returncode == 0, p.stderr
    out = tmp_path / "out"
    t = pd.read_csv(out / "track_timings.csv")
    assert len(t) == 5
    assert t[t.quantizer == "nncf"].weight_bits.tolist() == [8]
    assert t[(t.quantizer == "onnxruntime")].weight_bits.tolist() == [7]
    assert t[t.precision != "int8"].quantizer.isna().all()  # fp32 / bf16 rows have no quantizer
    # MOTA / IDF1 per run (mttjdt eval --json) and the int8 tune-split records
    for tag, mota in ((f"{M}-openvino-fp32-w8", 0.41), (f"{M}-openvino-int8-w7", 0.40),
                      (f"{M}-openvino-int8-nncf", 0.39), (f"{M}-torch-bf16", 0.415)):
        (out / f"{tag}.json").write_text(json.dumps({"OVERALL": {"MOTA": mota, "IDF1": 0.6}}))
    for tag, (f, i) in ((f"{M}-w7", (0.44, 0.43)), (f"{M}-nncf", (0.44, 0.42))):
        (out / f"{tag}.model.json").write_text(json.dumps(
            {"variants": {"int8": {"accuracy": {"mota_fp32": f, "mota_int8": i}}}}))
    lines = engine_track_block({"runs": out}).splitlines()
    body = {ln.split(" | ")[1]: ln for ln in lines[2:]}
    # fp32: per stage the mean over sequences a and b: 3 + (40 + 30) + 5 + 3 = 81
    assert "3.0 + 70.0 + 5.0 + 3.0 = 81.0 | 12.3 | 41.0 / 60.0 |" in body["openvino fp32"]
    assert "2.0 + 30.0 + 4.0 + 2.0 = 38.0 | 26.3 | 40.0 / 60.0 | 44.0 -> 43.0 |" in body["openvino int8, 7-bit weights"]
    assert "2.0 + 24.0 + 3.0 + 1.0 = 30.0 | 33.3 | 39.0 / 60.0 | 44.0 -> 42.0 |" in body["openvino int8, NNCF"]
    assert "1.0 + 15.0 + 3.0 + 1.0 = 20.0 | 50.0 | 41.5 / 60.0 |" in body["torch bf16"]


def test_older_table_without_quantizer_column(tmp_path):
    """The tables shipped before NNCF had no quantizer column: every int8 row is ONNX Runtime's."""
    pd.DataFrame([{"model": M, "engine": "openvino", "precision": "int8", "weight_bits": 8, "sequence": "a",
                   "frames": 10, "read_ms": 0.0, "preprocess_ms": 1.0, "backbone_ms": 10.0, "head_ms": 10.0,
                   "decode_ms": 2.0, "tracker_ms": 2.0}]).to_csv(tmp_path / "track_timings.csv", index=False)
    block = engine_track_block({"runs": tmp_path})
    assert "| openvino int8, 8-bit weights | 1.0 + 20.0 + 2.0 + 2.0 = 25.0 | 40.0 |" in block


@pytest.mark.parametrize("name", ["toy-openvino-fp16", "notarun"])
def test_bad_folder_names_are_refused(tmp_path, name):
    p = _timings(tmp_path, _run(tmp_path / name, {"a": _ms(1, 1, 1, 1, 1)}))
    assert p.returncode != 0 and "expected a folder named" in p.stderr


def test_folder_without_manifest(tmp_path):
    (tmp_path / f"{M}-torch-fp32").mkdir()
    p = _timings(tmp_path, tmp_path / f"{M}-torch-fp32")
    assert p.returncode != 0 and "manifest.json: not found" in p.stderr

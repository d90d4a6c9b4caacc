"""The training_stages report block, from hand-made model cards and a costs.csv: lineage order, CPU-hours and the
AVX2 projection computed here by hand."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from mttjdt.errors import InputError
from mttjdt.studies.report_training import training_stages_block


def _card(folder, name, parent, steps, secs, threads, width=32, cmd="mttjdt train --data d --out r"):
    folder.mkdir(parents=True, exist_ok=True)
    card = {"name": name, "compute": f"{threads} CPU thread(s) of a 2-core x86 machine (AMX); no GPU",
            "command": ["mttjdt synth data/x", cmd],
            "training": {"steps": steps, "elapsed_s": secs, "init_weights": parent,
                         "config": {"num_threads": threads, "model": {"backbone_width": width}}}}
    (folder / f"{name}.json").write_text(json.dumps(card))


def _rows(md):
    return [[c.strip() for c in line.strip("|").split("|")] for line in md.splitlines() if line.startswith("| `")]


def test_stages_in_lineage_order_with_cpu_hours_and_the_avx2_projection(tmp_path):
    _card(tmp_path / "packaged", "m-v3", "m-v2", 9000, 5400.0, 1)
    _card(tmp_path / "packaged", "m-fast", "m-v3", 1000, 3600.0, 2, width=16, cmd="scripts/fast_model.sh a b")
    _card(tmp_path / "packaged", "m-fast2", "m-fast", 500, 1800.0, 1, width=16,
          cmd="PARENT=m-fast X=y scripts/fast_model_v2.sh a b")
    _card(tmp_path / "old", "m-v1", None, 4000, 7200.0, 1)
    _card(tmp_path / "old", "m-v2", "m-v1", 6000, 3600.0, 1)
    (tmp_path / "cost").mkdir()
    pd.DataFrame([{"stage": "train", "label": "BM", "seed": 3, "steps": 1200, "wall_s": 960.0, "threads": 2,
                   "cpu_kind": "AVX2", "cpu_name": "AMD", "precision": "auto", "folder": "m"},
                  {"stage": "train", "label": "BM+M1", "seed": 3, "steps": 1200, "wall_s": 1080.0, "threads": 2,
                   "cpu_kind": "AVX2", "cpu_name": "AMD", "precision": "auto", "folder": "n"}]
                 ).to_csv(tmp_path / "cost" / "costs.csv", index=False)
    md = training_stages_block({"cards": tmp_path / "packaged", "superseded": tmp_path / "old",
                                "avx2": tmp_path / "cost"})
    rows = _rows(md)
    assert [r[0] for r in rows] == ["`m-v1`", "`m-v2`", "`m-v3`", "`m-fast`", "`m-fast2`"]  # parents first
    v1, v2, v3, fast, fast2 = rows
    assert v1[1:6] == ["scratch", "4,000", "120 min", "1", "2.0"]  # 7200 s x 1 thread = 2.0 CPU-h
    assert fast[1:6] == ["m-v3", "1,000", "60 min", "2", "2.0"]  # 3600 s x 2 threads
    # AVX2: median of 0.8 and 0.9 s a step = 0.85; v3's 9,000 steps -> 2.125 h; the w16 model was not timed there
    assert v3[7] == f"{9000 * 0.85 / 3600:.1f} h at 2 threads" and fast[7] == "—"
    assert v3[8] == "`mttjdt train --data d --out r`" and fast[8] == "`scripts/fast_model.sh a b`"
    assert fast2[8] == "`PARENT=m-fast X=y scripts/fast_model_v2.sh a b`"  # a script after settings is one too
    assert "0.85 s a step" in md


def test_no_cards_is_an_input_error(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no model card"):
        training_stages_block({"cards": tmp_path / "empty"})

"""The notebooks as committed: no outputs, one DATA_DIR to change, the size from MTTJDT_NB_SIZE, the Rerun widget
cell's output ignored by nbval. (Executing them is nbval's job: ``pytest --nbval-lax --nbval-current-env notebooks/``.)"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[2] / "notebooks").glob("*.ipynb"))
WITH_VIEWER = {"01_quickstart.ipynb", "03_failure_cases.ipynb", "04_paired_boxes.ipynb"}
EXPECTED = {"01_quickstart.ipynb", "02_ablations.ipynb", "03_failure_cases.ipynb", "04_paired_boxes.ipynb"}


def test_the_four_notebooks_exist():
    assert EXPECTED <= {p.name for p in NOTEBOOKS}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_committed_without_outputs_and_is_parameterised(path):
    nb = json.loads(path.read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code, "no code cells"
    for c in code:
        assert c.get("outputs") == [] and c.get("execution_count") is None, "strip outputs before committing"
    sources = ["".join(c["source"]) for c in code]
    assert any("DATA_DIR = None" in s for s in sources), "one DATA_DIR variable switches to real data"
    assert any('os.environ.get("MTTJDT_NB_SIZE"' in s for s in sources)
    assert any('RERUN_NOTEBOOK_ASSET", "serve-local"' in s for s in sources)
    viewer_cells = [s for s in sources if "show_rrd(" in s]
    assert all(s.lstrip().startswith("# NBVAL_IGNORE_OUTPUT") for s in viewer_cells)
    if path.name in WITH_VIEWER:
        assert viewer_cells, "this notebook ends on the Rerun widget"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_uses_the_packaged_model_and_trains_nothing_from_scratch(path):
    """Issue 12: the notebooks' stories are about the packaged model (named through default_model_name(), never
    hard-coded); a training call only fine-tunes it (init_weights) or starts backbones from it (backbone_weights)."""
    from mttjdt.model.zoo import list_models

    sources = ["".join(c["source"]) for c in json.loads(path.read_text())["cells"] if c["cell_type"] == "code"]
    assert "MODEL = default_model_name()" in sources[0], "the first code cell names the model"
    code = "\n".join(sources)
    for card in list_models():
        assert f'"{card["name"]}"' not in code and f"'{card['name']}'" not in code, "refer to it as MODEL"
    for call in ("train(", "run_ablation("):
        for s in sources:
            if call in s.replace("def train(", ""):
                assert ("init_weights=" in s) if call == "train(" else ("backbone_weights=MODEL" in s), s[:200]

"""The architecture's one-way imports, held by tests: tracking and eval never pull torch; only viewer/ uses rerun."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("module", ["mttjdt", "mttjdt.tracking", "mttjdt.eval", "mttjdt.data", "mttjdt.geometry",
                                    "mttjdt.model.postprocess", "mttjdt.cli"])
def test_light_modules_do_not_import_torch_or_rerun(module):
    code = (
        f"import sys, {module}\n"
        "bad = [m for m in ('torch', 'rerun') if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"{module} imports {out.stdout.strip()}"


def test_only_viewer_imports_rerun():
    pattern = re.compile(r"^\s*(import rerun|from rerun)", re.M)
    offenders = [str(p.relative_to(ROOT)) for p in (ROOT / "mttjdt").rglob("*.py") if pattern.search(p.read_text())]
    assert offenders == []


def test_tracking_and_eval_sources_never_import_torch():
    pattern = re.compile(r"^\s*(import torch|from torch)", re.M)
    offenders = [
        str(p.relative_to(ROOT))
        for d in ("tracking", "eval")
        for p in (ROOT / "mttjdt" / d).rglob("*.py")
        if pattern.search(p.read_text())
    ]
    assert offenders == []

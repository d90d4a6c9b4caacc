"""The OpenVINO backend's tests (tests/deploy/openvino_cases.py), run in a pytest process of their own (why: that
file's docstring). Fails when any of them fails, or when fewer ran than the file holds."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def test_the_openvino_cases_pass_in_their_own_process():
    cases = HERE / "openvino_cases.py"
    expected = len(re.findall(r"^def test_", cases.read_text(), flags=re.M))
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(cases)], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    tail = proc.stdout[-4000:] + proc.stderr[-2000:]
    assert proc.returncode == 0, tail
    assert re.search(rf"\b{expected} passed\b", proc.stdout), tail
    assert "skipped" not in proc.stdout.splitlines()[-1], tail

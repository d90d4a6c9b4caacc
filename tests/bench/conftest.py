"""Fixtures of the benchmark tests: the real camera-motion files of ../shared/data (beside the repository)."""

from __future__ import annotations

from pathlib import Path

import pytest

GMC = Path(__file__).resolve().parents[3] / "shared" / "data" / "visdrone-camera-motion"


@pytest.fixture()
def real_gmc():
    if not GMC.is_dir():
        pytest.skip(f"{GMC} not found (the shared data folder beside the repository)")
    return GMC

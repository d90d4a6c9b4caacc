"""Fixtures of the data-layer tests: tiny VisDrone split folders written on the fly."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

#: Real third-party data (VisDrone excerpt, camera motion) shipped beside the repository in ../shared/data;
#: MTTJDT_REAL_DATA points elsewhere.
REAL_DATA = Path(os.environ.get("MTTJDT_REAL_DATA", Path(__file__).resolve().parents[3] / "shared" / "data"))


def write_split(root: Path, sequences: dict[str, tuple[int, tuple[int, int], str | None]]) -> Path:
    """Write ``root/sequences/<seq>/0000001.jpg...`` and ``root/annotations/<seq>.txt``.

    ``sequences`` maps a name to (number of frames, (width, height), annotation text or None for no file).
    """
    for name, (n, (w, h), text) in sequences.items():
        folder = root / "sequences" / name
        folder.mkdir(parents=True)
        for t in range(1, n + 1):
            Image.fromarray(np.full((h, w, 3), 40 * t % 256, np.uint8)).save(folder / f"{t:07d}.jpg")
        if text is not None:
            (root / "annotations").mkdir(exist_ok=True)
            (root / "annotations" / f"{name}.txt").write_text(text)
    return root


@pytest.fixture
def make_split(tmp_path):
    def make(sequences, name="split"):
        return write_split(tmp_path / name, sequences)

    return make


@pytest.fixture
def real_data() -> Path:
    """The shared real-data folder; tests that need it are skipped (with the reason) where it is absent."""
    if not REAL_DATA.is_dir():
        pytest.skip(f"real third-party data not found at {REAL_DATA} (set MTTJDT_REAL_DATA)")
    return REAL_DATA

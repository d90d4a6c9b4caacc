"""What the report generators share: reading a study's CSV with an error that names the file."""

from __future__ import annotations

from pathlib import Path

from mttjdt.errors import InputError

__all__ = ["read_csv"]


def read_csv(path: Path):
    import pandas as pd

    if not path.is_file():
        raise InputError("expected a CSV written by mttjdt (is the folder complete?)", path)
    return pd.read_csv(path)

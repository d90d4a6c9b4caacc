"""The bookkeeping of the cached stages: fingerprints, and each stage folder's ``stage.json`` record.

A stage folder is done when its record says ``"status": "done"`` with the fingerprint of everything that
determines it (see :mod:`mttjdt.studies.ablate`); a missing or damaged record means "not done".
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from mttjdt.config import to_dict
from mttjdt.fileio import atomic_write_text

__all__ = ["MANIFEST", "fingerprint_of", "read_manifest", "is_done", "write_manifest", "jsonable", "slug"]

#: Each stage folder's record (not "manifest.json": track_sources keeps its own of that name in the same folder).
MANIFEST = "stage.json"


def fingerprint_of(*parts: Any) -> str:
    """Short stable hash of configs and plain values."""
    blob = json.dumps([to_dict(p) if dataclasses.is_dataclass(p) and not isinstance(p, type) else p for p in parts],
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def read_manifest(folder: Path) -> dict[str, Any]:
    """The record of stage folder ``folder`` (``{}`` when it has none or it cannot be read)."""
    path = folder / MANIFEST
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}  # a damaged manifest means "not done": the stage is redone


def is_done(folder: Path, fingerprint: str) -> dict[str, Any] | None:
    """The record of ``folder`` if it says done with ``fingerprint``, else None."""
    m = read_manifest(folder)
    return m if m.get("fingerprint") == fingerprint and m.get("status") == "done" else None


def write_manifest(folder: Path, data: dict[str, Any]) -> None:
    """Write ``data`` (made JSON-able by :func:`jsonable`) as the record of ``folder``, atomically."""
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(folder / MANIFEST, json.dumps(jsonable(data), indent=2, sort_keys=True))


def jsonable(x: Any) -> Any:
    """``x`` as plain JSON values: dataclasses as dicts, numpy scalars as Python ones, non-finite floats as None,
    anything else unknown as its ``str``."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, (str, int, bool)) or x is None:
        return x
    if dataclasses.is_dataclass(x):
        return jsonable(to_dict(x))
    return str(x)


def slug(name: str) -> str:
    """``name`` as a folder name: every run of characters other than letters, digits and ``+._-`` becomes ``_``."""
    return re.sub(r"[^A-Za-z0-9+._-]+", "_", name)

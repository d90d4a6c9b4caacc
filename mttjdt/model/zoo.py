"""Packaged (pretrained) models: fp16 checkpoints shipped inside the package, each with a model card.

Layout: ``mttjdt/model/weights/<name>.pt`` (a model checkpoint, :mod:`mttjdt.model.checkpoint`, with float16
weights) beside ``<name>.json`` (its card). A card holds at least ``name``, ``file``, ``sha256`` (of the ``.pt``),
``default`` (true for the one default model), ``architecture``, ``model_config``, ``postprocess`` (settings the
model was tuned with, e.g. per-class detection thresholds), ``training`` (config, data seeds, steps, compute,
the command that reproduces it) and ``scores`` (held-out results).

Wherever the workbench takes model weights (``--weights``, ``--init-weights``, ``--backbone-weights`` of ablate,
the notebooks) it calls :func:`resolve_weights`: an existing path wins; otherwise a packaged model's name; the
packaged file's SHA-256 is checked against its card on every load. No torch import here.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from mttjdt.errors import InputError

__all__ = ["WEIGHTS_DIR", "list_models", "model_card", "resolve_weights", "sha256_file", "default_model_name",
           "packaged_card_for", "verify"]

#: Where the packaged models live (inside the installed package).
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"

_REQUIRED = ("name", "file", "sha256")


def sha256_file(path: str | Path, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(chunk), b""):
            h.update(block)
    return h.hexdigest()


def _read_card(card_path: Path) -> dict[str, Any]:
    try:
        card = json.loads(card_path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"unreadable model card ({exc})", card_path) from None
    missing = [k for k in _REQUIRED if not card.get(k)]
    if missing:
        raise InputError(f"model card lacks {missing}", card_path)
    return card


def list_models(weights_dir: str | Path | None = None) -> list[dict[str, Any]]:
    """Cards of the packaged models, the default one first (then by name); each gains ``path`` (absolute)."""
    root = Path(weights_dir) if weights_dir is not None else WEIGHTS_DIR
    cards = []
    for card_path in sorted(root.glob("*.json")) if root.is_dir() else []:
        card = _read_card(card_path)
        cards.append({**card, "path": str((root / card["file"]).resolve())})
    cards.sort(key=lambda c: (not c.get("default", False), c["name"]))
    return cards


def default_model_name(weights_dir: str | Path | None = None) -> str:
    """The name of the default packaged model; InputError when none is packaged."""
    cards = list_models(weights_dir)
    if not cards:
        raise InputError("no packaged model is installed (mttjdt/model/weights/ is empty)")
    return cards[0]["name"]


def model_card(name: str, weights_dir: str | Path | None = None) -> dict[str, Any]:
    """The card of packaged model ``name``; InputError listing the packaged names when there is none."""
    cards = list_models(weights_dir)
    for card in cards:
        if card["name"] == name:
            return card
    names = ", ".join(c["name"] for c in cards) or "none"
    raise InputError(f"{name!r}: not found: neither a weights file nor a packaged model (packaged: {names}; "
                     "`mttjdt models` lists them)")


def packaged_card_for(path: str | Path, weights_dir: str | Path | None = None) -> dict[str, Any] | None:
    """The card of the packaged model stored at ``path``, or None for any other file."""
    try:
        resolved = str(Path(path).resolve())
    except OSError:
        return None
    for card in list_models(weights_dir):
        if card["path"] == resolved:
            return card
    return None


def verify(card: dict[str, Any]) -> Path:
    """The packaged file of ``card`` after checking it exists and its SHA-256 equals the card's."""
    path = Path(card["path"])
    if not path.is_file():
        raise InputError(f"packaged model {card['name']!r}: weights file is missing", path)
    actual = sha256_file(path)
    if actual != card["sha256"]:
        raise InputError(f"packaged model {card['name']!r}: sha256 {actual} differs from its card's "
                         f"{card['sha256']}; refusing to load a modified or truncated file", path)
    return path


def resolve_weights(spec: str | Path, weights_dir: str | Path | None = None) -> Path:
    """A weights file for ``spec``: an existing file path as given (a packaged file reached by path is
    hash-checked too), else the packaged model named ``spec`` (hash-checked). InputError (listing the packaged
    names) when it is neither."""
    path = Path(spec)
    if path.is_file():
        card = packaged_card_for(path, weights_dir)
        return verify(card) if card is not None else path
    return verify(model_card(str(spec), weights_dir))

"""Helpers shared by every component's frozen config dataclass.

Each component defines its own ``@dataclass(frozen=True)`` config next to its code (tracker presets in
``mttjdt.tracking``, model/loss/train configs in ``mttjdt.model`` / ``mttjdt.train``) with every threshold a named,
documented field. This module turns them into dicts and back, loads them from JSON or TOML files, and applies
``name=value`` overrides from the command line (``--set``) with type checks, so no library code ever sees an
argparse namespace.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import typing
from pathlib import Path
from typing import Any, Iterable, TypeVar

from mttjdt.errors import InputError

T = TypeVar("T")

__all__ = ["to_dict", "from_dict", "apply_overrides", "load_config_file", "parse_override"]


def to_dict(cfg) -> dict[str, Any]:
    """A plain (JSON-serialisable) dict of a config dataclass, nested dataclasses included."""
    return dataclasses.asdict(cfg)


def _field_types(cls) -> dict[str, Any]:
    hints = typing.get_type_hints(cls, globalns=vars(sys.modules[cls.__module__]))
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def _coerce(value: Any, typ: Any, name: str) -> Any:
    """Convert ``value`` (from JSON/TOML or a string from the command line) to the field's type."""
    origin = typing.get_origin(typ)
    args = typing.get_args(typ)
    if dataclasses.is_dataclass(typ) and isinstance(value, dict):
        return from_dict(typ, value)
    if origin is typing.Union or (origin is not None and str(origin) == "<class 'types.UnionType'>"):
        if value is None or (isinstance(value, str) and value.lower() in ("none", "null")):
            if type(None) in args:
                return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, name)
            except (InputError, ValueError, TypeError) as exc:
                errors.append(str(exc))
        raise InputError(f"{name}: cannot read {value!r} as {typ}")
    if origin is typing.Literal:
        for arg in args:
            if value == arg or (isinstance(value, str) and str(arg) == value):
                return arg
        raise InputError(f"{name}: expected one of {list(args)}, got {value!r}")
    if origin in (tuple, list):
        if isinstance(value, str):
            value = [v for v in value.split(",") if v != ""]
        inner = args[0] if args else str
        return tuple(_coerce(v, inner, name) for v in value) if origin is tuple else [
            _coerce(v, inner, name) for v in value]
    if typ is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("1", "true", "yes", "on"):
            return True
        if isinstance(value, str) and value.lower() in ("0", "false", "no", "off"):
            return False
        raise InputError(f"{name}: expected true or false, got {value!r}")
    if typ is int:
        if isinstance(value, bool):
            raise InputError(f"{name}: expected an integer, got {value!r}")
        try:
            f = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{name}: expected an integer, got {value!r}") from None
        if f != int(f):
            raise InputError(f"{name}: expected an integer, got {value!r}")
        return int(f)
    if typ is float:
        try:
            return float(value)
        except (TypeError, ValueError):
            raise InputError(f"{name}: expected a number, got {value!r}") from None
    if typ is str:
        return str(value)
    return value


def from_dict(cls: type[T], data: dict[str, Any], where: str = "") -> T:
    """Build a config dataclass from a dict; unknown keys are an error naming them and the known ones."""
    label = where.rstrip(": ") or cls.__name__
    if not isinstance(data, dict):
        raise InputError(f"{label}: expected a table of settings, got {type(data).__name__}")
    types = _field_types(cls)
    unknown = sorted(set(data) - set(types))
    if unknown:
        raise InputError(f"{label}: unknown setting(s) {unknown}; known: {sorted(types)}")
    kwargs = {k: _coerce(v, types[k], f"{label}: {k}") for k, v in data.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{label}: {exc}") from None


def parse_override(text: str) -> tuple[str, str]:
    """Split ``name=value`` (the CLI's ``--set``); ``name`` may be dotted for nested configs."""
    if "=" not in text:
        raise InputError(f"--set: expected name=value, got {text!r}")
    name, value = text.split("=", 1)
    name = name.strip()
    if not name:
        raise InputError(f"--set: expected name=value, got {text!r}")
    return name, value.strip()


def apply_overrides(cfg: T, overrides: Iterable[str] | dict[str, Any]) -> T:
    """Return a copy of ``cfg`` with ``name=value`` overrides applied (dotted names reach nested configs).

    The config's own ``__post_init__`` validation runs again on the result.
    """
    items = overrides.items() if isinstance(overrides, dict) else (parse_override(o) for o in overrides)
    for name, value in items:
        cfg = _set(cfg, name.split("."), value, name)
    return cfg


def _set(cfg, path: list[str], value: Any, full: str):
    types = _field_types(type(cfg))
    head = path[0]
    if head not in types:
        raise InputError(f"--set {full}: unknown setting {head!r} of {type(cfg).__name__}; known: {sorted(types)}")
    if len(path) == 1:
        new = _coerce(value, types[head], full)
    else:
        sub = getattr(cfg, head)
        if not dataclasses.is_dataclass(sub):
            raise InputError(f"--set {full}: {head!r} has no sub-settings")
        new = _set(sub, path[1:], value, full)
    try:
        return dataclasses.replace(cfg, **{head: new})
    except (ValueError, TypeError) as exc:
        raise InputError(f"--set {full}: {exc}") from None


def load_config_file(cls: type[T], path: str | Path) -> T:
    """Load a config from a ``.json`` or ``.toml`` file (keys = field names, nested tables for nested configs)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read config file: {exc.strerror}", path) from None
    try:
        if path.suffix.lower() == ".toml":
            import tomllib

            data = tomllib.loads(raw.decode("utf-8"))
        else:
            data = json.loads(raw.decode("utf-8"))
    except Exception as exc:  # noqa: BLE001 - any parse failure becomes one clear message
        raise InputError(f"not a valid {path.suffix or 'JSON'} config: {exc}", path) from None
    return from_dict(cls, data, where=f"{path}: ")

"""Atomic file output: a reader never sees a half-written file, and a crash never destroys the old one."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Iterator


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "w", encoding: str | None = "utf-8") -> Iterator[IO]:
    """Open a temporary file beside ``path``; on success it replaces ``path`` in one ``os.replace``.

    On an exception the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    binary = "b" in mode
    try:
        with os.fdopen(fd, mode, encoding=None if binary else encoding) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _default_mode())  # mkstemp creates 0600; give the file the mode a plain open() would
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _default_mode() -> int:
    """0666 minus the process umask (what ``open(path, "w")`` would create)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_write(path, "w") as fh:
        fh.write(text)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_write(path, "wb") as fh:
        fh.write(data)


def check_writable(path: str | Path, kind: str = "dir", what: str = "--out") -> Path:
    """Fail early, before any work, when ``path`` cannot be written as ``kind`` (``"dir"``: a folder that is
    created or reused; ``"file"``: a file that is created or replaced).

    Raises :class:`~mttjdt.errors.InputError` (one line, naming ``what``, the path and the reason) when a folder
    is asked for and a file is there (or the other way round), when a part of the path above it is a file, or when
    the nearest existing folder above it cannot be written. Creates nothing.
    """
    from mttjdt.errors import InputError

    if kind not in ("dir", "file"):
        raise ValueError(f"kind must be 'dir' or 'file', got {kind!r}")
    p = Path(path)
    if str(path) == "":
        raise InputError(f"{what}: expected a path, got an empty one")
    if p.exists():
        if kind == "dir" and not p.is_dir():
            raise InputError(f"{what}: expected a folder to write into, but a file is there", p)
        if kind == "file" and p.is_dir():
            raise InputError(f"{what}: expected a file to write, but a folder is there", p)
        target = p if kind == "dir" else p.parent
        if not os.access(target, os.W_OK | os.X_OK):
            raise InputError(f"{what}: cannot write into {target} (permission denied)", p)
        return p
    parent = p.parent
    while not parent.exists():
        if parent == parent.parent:
            break
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise InputError(f"{what}: cannot create it: {parent} is a file, not a folder", p)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{what}: cannot create it: {parent} is not writable", p)
    return p

"""The project's error types: one message a user can act on, no traceback needed."""

from __future__ import annotations

from pathlib import Path


class MttjdtError(Exception):
    """Base class of every error the CLI prints as one line (``error: ...``) and exits non-zero on."""


class InputError(MttjdtError, ValueError):
    """Bad user input: a malformed file, a missing image, an invalid argument.

    The message names the file (and the 1-based line, where there is one), what was expected and what came.
    """

    def __init__(self, message: str, path: str | Path | None = None, line: int | None = None):
        self.path = None if path is None else Path(path)
        self.line = line
        self.reason = message
        where = ""
        if path is not None:
            where = f"{path}:{line}: " if line is not None else f"{path}: "
        super().__init__(where + message)

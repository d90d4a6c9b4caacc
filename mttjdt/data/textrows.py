"""Comma-separated numeric text files (annotations, results, detections, MOTChallenge gt/det): read at C speed,
validated line by line only when something is off, written vectorised.

Reading (:func:`read_rows`) has two paths that accept exactly the same files and give exactly the same arrays:

1. the **C path**: ``numpy.loadtxt`` (uniform column count; no pandas import) or, for files whose lines have
   different column counts, pandas' C reader (imported only then). The whole array is then checked column-wise
   (counts, finite numbers, frame >= 1, w, h > 0, categories). Any doubt at all -- a parser error, a NaN, a hole,
   a byte-order mark, a value out of range -- and the C path gives up without a word;
2. the **validating path** (:func:`parse_rows`): reads the file line by line and raises
   :class:`~mttjdt.errors.InputError` naming the file, the 1-based line, what was expected and what came. It only
   runs when the C path gave up, so a good file never pays for it and a bad one gets the same message as always.

Writing (:func:`format_rows`): every number is turned into digits with integer array arithmetic and the bytes of the
whole file are assembled in one buffer -- no Python-level loop over rows.

Shape legend: M rows, C columns.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from mttjdt.errors import InputError

__all__ = ["RowSpec", "read_text_lines", "parse_rows", "read_rows", "data_line_numbers", "format_rows"]


@dataclass(frozen=True)
class RowSpec:
    """What a valid line of one kind of file looks like, beyond the checks every kind shares (numbers, finite,
    integer frame >= 1 in column 1, width and height > 0 in columns 5 and 6)."""

    min_columns: int
    """Fewest comma-separated columns a line may have (missing trailing columns read as -1)."""

    max_columns: int
    """Most columns a line may have; rows come back with this many columns."""

    check_category: bool = True
    """Column 8, where a line has it, must be a VisDrone category id 0..11."""

    allowed_columns: tuple[int, ...] | None = None
    """The column counts allowed (e.g. ``(7, 8, 12)``); None: every count from min_columns to max_columns."""

    expected: str | None = None
    """How the error message says what was expected of the column count (default ``"10 comma-separated columns"``
    or ``"8 to 10 comma-separated columns"``)."""

    def __post_init__(self):
        if not 6 <= self.min_columns <= self.max_columns:
            raise ValueError(f"RowSpec: expected 6 <= min_columns <= max_columns, got {self.min_columns}, "
                             f"{self.max_columns}")

    @property
    def counts(self) -> tuple[int, ...]:
        if self.allowed_columns is not None:
            return tuple(self.allowed_columns)
        return tuple(range(self.min_columns, self.max_columns + 1))

    def column_text(self) -> str:
        if self.expected is not None:
            return self.expected
        want = str(self.min_columns) if self.min_columns == self.max_columns else \
            f"{self.min_columns} to {self.max_columns}"
        return f"{want} comma-separated columns"


def read_text_lines(path: str | Path) -> list[str]:
    """The lines of a UTF-8 text file; a missing, unreadable or binary file is an InputError naming it."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8", errors="strict").splitlines()
    except FileNotFoundError:
        raise InputError("file not found", path) from None
    except UnicodeDecodeError as exc:
        raise InputError(f"not a text file ({exc.reason} at byte {exc.start})", path) from None
    except OSError as exc:
        raise InputError(f"cannot read file: {exc.strerror}", path) from None


def data_line_numbers(path: str | Path) -> list[int]:
    """1-based line numbers of the non-blank lines of a file: row ``i`` of :func:`read_rows` is on line
    ``data_line_numbers(path)[i]`` (only needed to name a line in an error, so it may be slow)."""
    return [i for i, raw in enumerate(read_text_lines(path), start=1) if raw.strip()]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _parse_lines(lines: Iterable[str], path, spec: RowSpec) -> tuple[np.ndarray, np.ndarray]:
    """The validating path: ``(rows (M, max_columns) float64, counts (M,) int64)``; the first bad line raises."""
    rows: list[list[float]] = []
    counts: list[int] = []
    allowed = set(spec.counts)
    width = spec.max_columns
    for lineno, raw in enumerate(lines, start=1):
        text = raw.strip()
        if not text:
            continue
        parts = [p.strip() for p in text.rstrip(",").split(",")]
        if len(parts) not in allowed:
            raise InputError(f"expected {spec.column_text()}, got {len(parts)}: {text!r}", path, lineno)
        try:
            values = [float(p) for p in parts]
        except ValueError:
            bad = next(p for p in parts if not _is_number(p))
            raise InputError(f"expected numbers, got {bad!r} in {text!r}", path, lineno) from None
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"expected finite numbers, got NaN or inf in {text!r}", path, lineno)
        if values[0] < 1 or values[0] != int(values[0]):
            raise InputError(f"expected an integer frame number >= 1, got {parts[0]!r}", path, lineno)
        if values[4] <= 0 or values[5] <= 0:
            raise InputError(f"expected width and height > 0, got w={parts[4]} h={parts[5]}", path, lineno)
        if spec.check_category and len(values) >= 8:
            cat = values[7]
            if cat != int(cat) or not 0 <= cat <= 11:
                raise InputError(f"expected a category id 0..11, got {parts[7]!r}", path, lineno)
        counts.append(len(values))
        values += [-1.0] * (width - len(values))
        rows.append(values)
    if not rows:
        return np.zeros((0, width)), np.zeros(0, np.int64)
    return np.asarray(rows, dtype=np.float64), np.asarray(counts, dtype=np.int64)  # (M, C), (M,)


def parse_rows(
    lines: Iterable[str],
    path: str | Path,
    min_columns: int,
    max_columns: int,
    check_category: bool = True,
) -> np.ndarray:
    """Parse comma-separated numeric lines into a ``(M, max_columns)`` float64 array, validating every line.

    Missing trailing columns (allowed down to ``min_columns``) are filled with -1. Blank lines are skipped.
    Checks: column count, numbers, finite values, frame >= 1, w > 0, h > 0, category in 0..11 (column 8,
    when present and ``check_category``).
    """
    return _parse_lines(lines, path, RowSpec(min_columns, max_columns, check_category))[0]


# ------------------------------------------------------------------------------------------------ the C path
#: Files at least this large are read by pandas' C reader even when pandas is not imported yet: its import (~0.4 s)
#: is then paid back (it reads ~2.8x faster than ``np.loadtxt``: 0.52 s against 1.44 s on the evaluator
#: benchmark's 629k lines, the same values bit for bit). Smaller files go through ``np.loadtxt`` unless pandas is
#: already loaded, so a short ``mttjdt track-dets`` run never imports it.
PANDAS_MIN_BYTES = 8_000_000


def _c_parse(path: Path, width: int) -> tuple[np.ndarray, np.ndarray] | None:
    """``(values (M, width) with NaN past each row's end, counts (M,))`` from a C parser, or None at any doubt."""
    import sys

    try:
        size = path.stat().st_size
        if size == 0:
            return np.zeros((0, width)), np.zeros(0, np.int64)
        if "pandas" in sys.modules or size >= PANDAS_MIN_BYTES:
            return _c_parse_ragged(path, width)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data" for a file of blank lines
            a = np.loadtxt(path, delimiter=",", comments=None, ndmin=2, dtype=np.float64, encoding="utf-8")
    except (ValueError, OSError):  # UnicodeDecodeError is a ValueError
        return _c_parse_ragged(path, width)
    if a.size == 0:
        return np.zeros((0, width)), np.zeros(0, np.int64)
    if a.shape[1] > width:
        return None
    counts = np.full(len(a), a.shape[1], np.int64)
    if a.shape[1] < width:
        a = np.concatenate([a, np.full((len(a), width - a.shape[1]), np.nan)], axis=1)  # (M, width)
    return a, counts


def _c_parse_ragged(path: Path, width: int) -> tuple[np.ndarray, np.ndarray] | None:
    """pandas' C reader: for large files (:data:`PANDAS_MIN_BYTES`) or when pandas is loaded, and for files whose
    lines have different column counts (or trailing commas), which ``np.loadtxt`` refuses."""
    try:
        with open(path, "rb") as fh:
            if fh.read(3) == b"\xef\xbb\xbf":  # a byte-order mark: the validating path names it
                return None
        import pandas as pd

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            df = pd.read_csv(path, header=None, names=list(range(width + 1)), dtype=np.float64, engine="c",
                             keep_default_na=False, na_values=[""], skip_blank_lines=True, encoding="utf-8")
    except Exception:  # noqa: BLE001 - any parser complaint means "let the validating path look"
        return None
    a = df.to_numpy(dtype=np.float64)  # (M, width + 1): one spare column catches a line with too many
    if len(a) == 0:
        return np.zeros((0, width)), np.zeros(0, np.int64)
    present = ~np.isnan(a)  # only empty fields are NaN here ("nan" itself makes the reader fail)
    if present[:, width].any() or (present[:, 1:] & ~present[:, :-1]).any():  # too many columns, or a hole
        return None
    return a[:, :width], present.sum(axis=1).astype(np.int64)


def _c_rows_valid(a: np.ndarray, counts: np.ndarray, spec: RowSpec) -> bool:
    """The validating path's checks, column-wise: True when it would accept every row (then the padding past
    each row's end, NaN so far, becomes -1 in place, as the validating path fills it)."""
    if len(a) == 0:
        return True
    if not np.isin(counts, spec.counts).all():
        return False
    present = np.arange(a.shape[1])[None, :] < counts[:, None]  # (M, C)
    if not (np.isfinite(a) | ~present).all():
        return False
    f = a[:, 0]
    if (f < 1).any() or (f != np.floor(f)).any() or not (a[:, 4] > 0).all() or not (a[:, 5] > 0).all():
        return False
    if spec.check_category and a.shape[1] >= 8:
        has = counts >= 8
        c = a[has, 7]
        if (c != np.floor(c)).any() or (c < 0).any() or (c > 11).any():
            return False
    a[~present] = -1.0
    return True


def read_rows(path: str | Path, spec: RowSpec, with_counts: bool = False):
    """Validated rows of one file, ``(M, spec.max_columns)`` float64 in file order (missing trailing columns are
    -1), and with ``with_counts`` also each row's column count ``(M,)``. Blank lines are skipped.

    The C path reads the file; only when it has any doubt does the validating path read it again, and raise
    :class:`~mttjdt.errors.InputError` at the first bad line (``FILE:LINE: expected ..., got ...``).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("file not found", path)
    fast = _c_parse(path, spec.max_columns)
    if fast is not None and _c_rows_valid(fast[0], fast[1], spec):
        rows, counts = fast
    else:
        rows, counts = _parse_lines(read_text_lines(path), path, spec)
    return (rows, counts) if with_counts else rows


# ---------------------------------------------------------------------------------------------------- writing
_POW10 = 10 ** np.arange(19, dtype=np.int64)  # (19,) 1, 10, ..., 1e18


def format_rows(columns: Sequence[np.ndarray], decimals: Sequence[int], tail: str = "") -> bytes:
    """The text of a comma-separated table, one line per row: ``columns`` (each (M,)) printed with
    ``decimals[k]`` digits after the point (0: an integer; floats are rounded half to even first, as
    ``np.round``), then ``tail`` (e.g. ``",-1,-1"``) and a newline. Equals ``"%.{d}f" % np.round(v, d)`` for each
    value (no ``-0.00``: a value that rounds to zero prints unsigned), built without a loop over rows.

    How: each value becomes a fixed-point integer; its characters (sign, integer digits right-aligned in the
    column's widest width, point, fraction digits), the commas and the tail fill a ``(W, M)`` byte table, one row
    per character position; a mask drops each value's unused leading positions, and the kept bytes, read row of
    the file by row of the file, are the file.
    """
    if len(columns) != len(decimals):
        raise ValueError(f"format_rows: {len(columns)} columns but {len(decimals)} decimals")
    m = len(columns[0]) if columns else 0
    if m == 0:
        return b""
    fields = []  # per column: (negative (M,), integer part (M,), fraction (M,) or None, digits (M,), width, sign)
    width = 0
    for k, (col, d) in enumerate(zip(columns, decimals)):
        v = np.asarray(col).reshape(-1)
        if len(v) != m:
            raise ValueError(f"format_rows: column {k} has {len(v)} values, expected {m}")
        if d == 0 and np.issubdtype(v.dtype, np.integer):
            q = v.astype(np.int64)
        else:
            q = np.rint(np.asarray(v, dtype=np.float64) * float(_POW10[d])).astype(np.int64)
        neg = q < 0
        a = np.abs(q)
        ip, fp = np.divmod(a, _POW10[d]) if d else (a, None)
        nd = 1 + np.searchsorted(_POW10[1:], ip, side="right")  # (M,) digits of the integer part
        n_int = int(nd.max())
        sign = bool(neg.any())
        fields.append((neg, ip, fp, nd, n_int, sign, d))
        width += (k > 0) + sign + n_int + (1 + d if d else 0)
    end = np.frombuffer((tail + "\n").encode("ascii"), np.uint8)
    width += len(end)
    text = np.empty((width, m), np.uint8)  # (W, M): one row per character position, contiguous per position
    keep = np.ones((width, m), bool)
    r = 0
    for k, (neg, ip, fp, nd, n_int, sign, d) in enumerate(fields):
        if k:
            text[r] = ord(",")
            r += 1
        if sign:
            text[r] = ord("-")
            keep[r] = neg
            r += 1
        for part, n in ((ip, n_int), (fp, d)):
            if part is None or n == 0:
                continue
            x = part.astype(np.uint32) if n <= 9 else part.astype(np.uint64)
            for j in range(n - 1, -1, -1):  # least significant digit last
                x, digit = np.divmod(x, 10)
                text[r + j] = digit
            text[r:r + n] += ord("0")
            if part is ip:
                keep[r:r + n] = np.arange(n)[:, None] >= (n - nd)[None, :]  # drop unused leading positions
                r += n
                if d:
                    text[r] = ord(".")
                    r += 1
            else:
                r += n
    text[r:] = end[:, None]
    return np.ascontiguousarray(text.T)[np.ascontiguousarray(keep.T)].tobytes()

"""Detection files as detectors and benchmarks publish them, for the tracker alone (``mttjdt track-dets``).

Formats (``x, y, w, h``: pixels, top-left corner; every line of a file in one format):

- ``mttjdt``: ``frame,-1,x,y,w,h,score[,category[,px,py,pw,ph]]`` -- 7, 8 or 12 columns, lines of one file may
  differ; ``px,py,pw,ph`` is the detection's paired box in the previous frame (what ``mttjdt track`` stores).
- ``mot``: MOTChallenge ``det/det.txt`` -- ``frame,-1,x,y,w,h,score,-1,-1,-1`` (MOT16/17/20 public detections,
  YOLOX/ByteTrack-style detectors; MOT15's last three are world x, y, z = -1). 7 to 10 columns; columns 8-10 are
  not used. No category.
- ``visdrone``: a VisDrone result (or annotation) file used as detections -- ``frame,id,x,y,w,h,score,category
  [,truncation,occlusion]``, 8 to 10 columns; the id and the last two columns are not used; column 8 must be a
  category 0..11, and rows of category 0 (ignored regions) and 11 (others) are not detections and are dropped.
- ``auto``: told by content, from the first data line: 7, 8 or 12 columns are ``mttjdt`` (7 and 8 mean the same
  in the other formats), 9 are ``mot``, 10 are ``mot`` when column 8 is -1 and ``visdrone`` when it is a category
  0..11. A 10-column file whose column 8 is neither, or that mixes -1 and categories, is ambiguous: one error
  line asks for ``--format``.

Every defect of a line (text, NaN or inf, frame < 1 or not an integer, w <= 0, h <= 0, a wrong column count, a bad
category, a paired box with pw <= 0 or ph <= 0) is an :class:`~mttjdt.errors.InputError` naming the file and the
1-based line, whatever the format. Files are read at C speed (:mod:`mttjdt.data.textrows`).

Shape legend: M detections.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mttjdt.data.categories import IGNORED_CATEGORY, OTHERS_CATEGORY
from mttjdt.data.textrows import RowSpec, data_line_numbers, read_rows
from mttjdt.errors import InputError
from mttjdt.geometry import xywh_to_xyxy

__all__ = ["DETECTION_FORMATS", "FORMAT_SPECS", "Detections", "read_detections", "detect_format"]

DETECTION_FORMATS = ("auto", "mot", "visdrone", "mttjdt")

#: The line of each format (column counts, category check, what the column-count error says was expected).
FORMAT_SPECS: dict[str, RowSpec] = {
    "mttjdt": RowSpec(7, 12, check_category=True, allowed_columns=(7, 8, 12),
                      expected="7, 8 or 12 comma-separated columns (frame,-1,x,y,w,h,score[,category[,px,py,pw,ph]])"),
    "mot": RowSpec(7, 10, check_category=False,
                   expected="7 to 10 comma-separated columns (MOTChallenge det.txt: frame,-1,x,y,w,h,score,-1,-1,-1)"),
    "visdrone": RowSpec(8, 10, check_category=True,
                        expected="8 to 10 comma-separated columns (VisDrone: frame,id,x,y,w,h,score,category,-1,-1)"),
}
_AUTO_EXPECTED = ("7, 8, 9, 10 or 12 comma-separated columns (frame,-1,x,y,w,h,score[,category[,px,py,pw,ph]], "
                  "MOTChallenge det.txt frame,-1,x,y,w,h,score,-1,-1,-1 or VisDrone frame,id,x,y,w,h,score,category,"
                  "-1,-1)")


@dataclass(frozen=True)
class Detections:
    """The detections of one file, in file order."""

    path: Path
    format: str  # "mttjdt" | "mot" | "visdrone" (never "auto")
    frames: np.ndarray  # (M,) int64, 1-based
    boxes_xyxy: np.ndarray  # (M, 4)
    scores: np.ndarray  # (M,)
    classes: np.ndarray  # (M,) int64 category ids, -1 where the file has none
    prev_boxes_xyxy: np.ndarray  # (M, 4) paired boxes in the previous frame, NaN rows where none
    rows: np.ndarray  # (M,) int64 index of each detection among the file's data lines (to name its line)

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def has_category(self) -> bool:
        return bool(np.any(self.classes >= 0))

    @property
    def has_pairs(self) -> bool:
        return bool(np.any(np.isfinite(self.prev_boxes_xyxy[:, 0])))

    def line_of(self, i: int) -> int:
        """The 1-based line of detection ``i`` (reads the file again: only for error messages)."""
        return data_line_numbers(self.path)[int(self.rows[i])]


def _first_line(path: Path) -> tuple[int, list[str]] | None:
    """(1-based line number, comma-separated parts) of the first non-blank line, or None for an empty file."""
    with open(path, "rb") as fh:
        for k, raw in enumerate(fh, start=1):
            text = raw.decode("utf-8", errors="replace").strip()
            if text:
                return k, [p.strip() for p in text.rstrip(",").split(",")]
    return None


def _number(text: str) -> float | None:
    try:
        v = float(text)
    except ValueError:
        return None
    return v if np.isfinite(v) else None


def _is_category(v: float | None) -> bool:
    return v is not None and v == int(v) and 0 <= v <= 11


def detect_format(path: str | Path) -> str:
    """The format ``auto`` reads ``path`` in, from its first data line (see the module doc); an empty file is
    ``mttjdt``. A first line that fits no format is left to that format's reader to name (so its message is the
    one a bad line gets); a 10-column line whose column 8 is a number but neither -1 nor a category is an error."""
    path = Path(path)
    if not path.is_file():
        raise InputError("file not found", path)
    first = _first_line(path)
    if first is None:
        return "mttjdt"
    lineno, parts = first
    n = len(parts)
    if n in (7, 8, 12):
        return "mttjdt"
    if n == 9:
        return "mot"
    if n == 10:
        v = _number(parts[7])
        if v is None or v == -1:
            return "mot"  # not a number: the reader names it; -1: MOTChallenge
        if _is_category(v):
            return "visdrone"
        raise InputError(f"cannot tell the format: 10 columns with column 8 = {parts[7]!r}, neither -1 "
                         "(MOTChallenge det.txt) nor a VisDrone category 0..11; pass --format mot, visdrone or "
                         "mttjdt", path, lineno)
    raise InputError(f"expected {_AUTO_EXPECTED}, got {n}: {','.join(parts)!r}", path, lineno)


def read_detections(path: str | Path, fmt: str = "auto") -> Detections:
    """Read and validate one detection file in format ``fmt`` (one of :data:`DETECTION_FORMATS`)."""
    path = Path(path)
    if fmt not in DETECTION_FORMATS:
        raise InputError(f"--format: expected one of {', '.join(DETECTION_FORMATS)}, got {fmt!r}")
    auto = fmt == "auto"
    if auto:
        fmt = detect_format(path)
    spec = FORMAT_SPECS[fmt]
    rows, counts = read_rows(path, spec, with_counts=True)  # (M, C), (M,)
    n = len(rows)
    index = np.arange(n, dtype=np.int64)
    if auto and fmt == "mot":
        _check_consistent(path, rows, counts)
    frames = rows[:, 0].astype(np.int64)
    boxes = xywh_to_xyxy(rows[:, 2:6])
    prev = np.full((n, 4), np.nan)
    classes = np.full(n, -1, np.int64)
    if fmt == "mttjdt":
        paired = counts == 12
        bad = np.flatnonzero(paired & ((rows[:, 10] <= 0) | (rows[:, 11] <= 0)))
        if len(bad):
            i = int(bad[0])
            raise InputError(f"expected paired-box width and height > 0, got pw={rows[i, 10]:g} ph={rows[i, 11]:g}",
                             path, data_line_numbers(path)[i])
        if paired.any():
            prev[paired] = xywh_to_xyxy(rows[paired, 8:12])
        has_cat = counts >= 8
        classes[has_cat] = rows[has_cat, 7].astype(np.int64)
    elif fmt == "visdrone":
        classes = rows[:, 7].astype(np.int64)
        keep = (classes != IGNORED_CATEGORY) & (classes != OTHERS_CATEGORY)
        frames, boxes, prev, classes, index = frames[keep], boxes[keep], prev[keep], classes[keep], index[keep]
        rows = rows[keep]
    return Detections(path=path, format=fmt, frames=frames, boxes_xyxy=boxes, scores=rows[:, 6].copy(),
                      classes=classes, prev_boxes_xyxy=prev, rows=index)


def _check_consistent(path: Path, rows: np.ndarray, counts: np.ndarray) -> None:
    """``auto`` chose ``mot`` from a first line with -1 in column 8: a later 10-column line with something else
    there (a VisDrone category) makes the file ambiguous -- one error naming both lines. (The other way round,
    ``visdrone`` from the first line, a later -1 is already a bad category, named by the reader.)"""
    ten = counts == 10
    other = np.flatnonzero(ten & (rows[:, 7] != -1))
    if len(other):
        lines = data_line_numbers(path)
        i = int(other[0])
        first = lines[int(np.flatnonzero(ten)[0])]
        raise InputError(f"cannot tell the format: column 8 is -1 (MOTChallenge det.txt) on line {first} but "
                         f"{rows[i, 7]:g} (a VisDrone category?) here; pass --format mot, visdrone or mttjdt",
                         path, lines[i])

"""Reading ground-truth folders and result files for the evaluator.

Layouts:
- VisDrone: ``<root>/annotations/<seq>.txt`` and ``<root>/sequences/<seq>/*.jpg`` (the image size comes from the
  first jpg, as the toolkit reads it).
- MOTChallenge: ``<root>/<seq>/gt/gt.txt`` with an optional ``<root>/<seq>/seqinfo.ini`` (imWidth, imHeight).
Results: ``<pred_dir>/<seq>.txt``, one per sequence.

Files are parsed by a C parser (numpy's, or pandas' for lines of different lengths) and validated column-wise;
when anything is off, the project's line-by-line parser reads the file again to name the file and line of the
first error (``mttjdt.data.textrows.read_rows``).
Nothing is ever written into the data folders.
"""

from __future__ import annotations

import configparser
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mttjdt.data.textrows import RowSpec, read_rows as _read_rows
from mttjdt.data.visdrone import image_size, list_images
from mttjdt.errors import InputError

__all__ = ["GTSequence", "GTSet", "read_rows", "open_gt", "result_files"]


def read_rows(path: str | Path, min_columns: int, max_columns: int, check_category: bool = True) -> np.ndarray:
    """Validated rows of a GT or result file, ``(M, max_columns)`` (missing trailing columns are -1)."""
    return _read_rows(path, RowSpec(min_columns, max_columns, check_category))


@dataclass(frozen=True)
class GTSequence:
    name: str
    gt_path: Path
    width: int | None
    height: int | None
    image_path: Path | None  # where the size came from (VisDrone)


@dataclass(frozen=True)
class GTSet:
    root: Path
    gt_format: str  # "visdrone" | "motchallenge"
    sequences: tuple[GTSequence, ...]

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.sequences]

    def read_gt(self, seq: GTSequence) -> np.ndarray:
        if self.gt_format == "visdrone":
            rows = read_rows(seq.gt_path, 10, 10, check_category=True)
        else:
            rows = read_rows(seq.gt_path, 6, 10, check_category=False)
        return rows

    def read_result(self, path: Path) -> np.ndarray:
        if self.gt_format == "visdrone":
            return read_rows(path, 8, 10, check_category=True)
        return read_rows(path, 6, 10, check_category=False)


def _seqinfo_size(folder: Path) -> tuple[int | None, int | None]:
    ini = folder / "seqinfo.ini"
    if not ini.is_file():
        return None, None
    cp = configparser.ConfigParser()
    try:
        cp.read(ini, encoding="utf-8")
        sec = cp["Sequence"]
        return int(sec["imWidth"]), int(sec["imHeight"])
    except (KeyError, ValueError, configparser.Error):
        return None, None


def open_gt(root: str | Path, need_size: bool) -> GTSet:
    """Open a GT folder in either layout. ``need_size``: every sequence must have an image size (visdrone)."""
    root = Path(root)
    if not root.is_dir():
        raise InputError("ground-truth folder not found", root)
    ann = root / "annotations"
    if ann.is_dir():
        seq_dir = root / "sequences"
        seqs = []
        for p in sorted(ann.glob("*.txt")):
            if p.name.endswith("_clean.txt"):
                warnings.warn(f"{p}: a cache file of the MATLAB toolkit, skipped (it may be stale)", stacklevel=3)
                continue
            w = h = img = None
            folder = seq_dir / p.stem
            if folder.is_dir():
                img = list_images(folder)[0]
                w, h = image_size(img)
            elif need_size:
                raise InputError(f"sequence {p.stem}: no image folder (expected {folder}/0000001.jpg) to read the"
                                 " image size from; the visdrone protocol needs it for the ignored regions", p)
            seqs.append(GTSequence(p.stem, p, w, h, img))
        if seq_dir.is_dir():
            for folder in sorted(seq_dir.iterdir()):
                if folder.is_dir() and not (ann / f"{folder.name}.txt").is_file():
                    warnings.warn(f"{folder}: sequence without an annotation file, not evaluated", stacklevel=3)
        if not seqs:
            raise InputError("no annotation files (*.txt) in annotations/", ann)
        return GTSet(root, "visdrone", tuple(seqs))
    seqs = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        gt = folder / "gt" / "gt.txt"
        if gt.is_file():
            w, h = _seqinfo_size(folder)
            if need_size and w is None:
                raise InputError("the visdrone protocol needs VisDrone ground truth (annotations/ and sequences/)",
                                 root)
            seqs.append(GTSequence(folder.name, gt, w, h, None))
    if not seqs:
        raise InputError("expected a VisDrone split folder (annotations/<seq>.txt, sequences/<seq>/) or a"
                         " MOTChallenge folder (<seq>/gt/gt.txt)", root)
    return GTSet(root, "motchallenge", tuple(seqs))


def result_files(pred_dir: str | Path, names: list[str]) -> dict[str, Path | None]:
    """``<pred_dir>/<seq>.txt`` per sequence (None, with a warning, when missing); a result file that names no
    sequence of the ground truth is an error."""
    pred_dir = Path(pred_dir)
    if not pred_dir.is_dir():
        raise InputError("results folder not found", pred_dir)
    known = set(names)
    for p in sorted(pred_dir.glob("*.txt")):
        if p.stem not in known:
            raise InputError(f"result file for an unknown sequence {p.stem!r}; the ground truth has"
                             f" {sorted(known)}", p)
    out: dict[str, Path | None] = {}
    for n in names:
        p = pred_dir / f"{n}.txt"
        if p.is_file():
            out[n] = p
        else:
            warnings.warn(f"{p}: no result file for sequence {n}; scored as empty output", stacklevel=3)
            out[n] = None
    return out

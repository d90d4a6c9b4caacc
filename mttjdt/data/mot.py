"""MOTChallenge input and output: ``gt/gt.txt``, ``det/det.txt``, ``seqinfo.ini`` and tracker result files.

Layout of a MOTChallenge sequence folder::

    <seq>/seqinfo.ini
    <seq>/img1/000001.jpg ...
    <seq>/gt/gt.txt        frame,id,x,y,w,h,considered,class,visibility           (MOT16/17/20: 9 columns)
    <seq>/det/det.txt      frame,-1,x,y,w,h,score[,-1,-1,-1]                      (7 to 10 columns)
    results/<seq>.txt      frame,id,x,y,w,h,score,-1,-1,-1                        (tracker output)

``x, y, w, h`` are pixels, top-left corner. Files are parsed by a C parser and line by line only when that has
any doubt (:mod:`mttjdt.data.textrows`); result and det files are written vectorised. MOT15-style gt files with 10
columns (``...,considered,x3d,y3d,z3d`` style, no class or visibility) are read too: columns beyond 9 are dropped,
missing ones become -1. Boxes become the internal ``xyxy`` format here, at the edge. Every reader validates each
line and raises :class:`~mttjdt.errors.InputError` naming the file, the 1-based line, what was expected and what
came; rows may come in any order.
"""

from __future__ import annotations

import configparser
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from mttjdt.data.textrows import RowSpec, data_line_numbers, format_rows, read_rows, read_text_lines
from mttjdt.data.visdrone import _num
from mttjdt.errors import InputError
from mttjdt.fileio import atomic_write, atomic_write_text
from mttjdt.geometry import as_boxes, xywh_to_xyxy, xyxy_to_xywh

__all__ = [
    "GT_COLUMNS",
    "DET_COLUMNS",
    "SeqInfo",
    "MotFrame",
    "read_gt",
    "read_det",
    "read_mot_results",
    "group_by_frame",
    "write_gt",
    "write_det",
    "write_mot_results",
    "read_seqinfo",
    "write_seqinfo",
    "visdrone_to_mot_gt",
    "MotSequence",
    "open_mot_sequence",
]

GT_COLUMNS = ("frame", "id", "x", "y", "w", "h", "considered", "class", "visibility")
DET_COLUMNS = ("frame", "id", "x", "y", "w", "h", "score")
#: gt.txt: 6 to 10 columns (MOT15's 10th is dropped, missing ones are -1); the class column is not a VisDrone id.
GT_SPEC = RowSpec(6, 10, check_category=False)
#: det.txt and tracker results: ``frame,id,x,y,w,h,score`` and up to three unused columns.
DET_SPEC = RowSpec(7, 10, check_category=False)


def read_gt(path: str | Path, allow_empty: bool = False) -> np.ndarray:
    """Read a MOTChallenge ``gt.txt`` into a validated ``(M, 9)`` float64 array (:data:`GT_COLUMNS`), file order.

    Checks beyond the common ones (column count 6..10, numbers, finite, frame >= 1, w, h > 0): ``id >= 0``,
    ``considered`` in {0, 1} (or -1 when absent), ``visibility`` in [0, 1] (or -1 when absent). An empty file is an
    error unless ``allow_empty``.
    """
    path = Path(path)
    rows = read_rows(path, GT_SPEC)[:, :9]  # (M, 9): a MOT15 10th column is dropped
    if len(rows) == 0 and not allow_empty:
        raise InputError("gt file is empty: expected lines frame,id,x,y,w,h,considered,class,visibility", path)
    ids, considered, vis = rows[:, 1], rows[:, 6], rows[:, 8]
    checks = (  # per row, in the order a line is checked: (bad (M,), message of row i)
        ((ids < 0) | (ids != np.floor(ids)), lambda i: f"expected an integer track id >= 0, got {_num(ids[i])}"),
        (~np.isin(considered, (-1.0, 0.0, 1.0)),
         lambda i: f"expected the 'considered' flag 0 or 1, got {_num(considered[i])}"),
        ((vis != -1.0) & ~((vis >= 0.0) & (vis <= 1.0)),
         lambda i: f"expected visibility in [0, 1], got {_num(vis[i])}"),
    )
    bad_any = np.logical_or.reduce([bad for bad, _ in checks]) if len(rows) else np.zeros(0, bool)
    if bad_any.any():
        i = int(np.flatnonzero(bad_any)[0])
        message = next(msg for bad, msg in checks if bad[i])
        raise InputError(message(i), path, _line_of(path, i))
    return rows


def _line_of(path: Path, row: int) -> int:
    """The 1-based line of data row ``row`` (slow; only to name a line in an error)."""
    return data_line_numbers(path)[row]


def _check_ids(rows: np.ndarray, path: Path) -> None:
    """Every row carries an integer track id >= 0 (column 2); the first one that does not is an error."""
    ids = rows[:, 1]
    bad = np.flatnonzero((ids < 0) | (ids != np.floor(ids)))
    if len(bad):
        i = int(bad[0])
        raise InputError(f"expected an integer track id >= 0, got {_num(ids[i])}", path, _line_of(path, i))


def read_det(path: str | Path) -> np.ndarray:
    """Read a MOTChallenge ``det.txt`` into a validated ``(M, 7)`` float64 array (:data:`DET_COLUMNS`).

    Seven to ten columns are accepted (columns 8..10 are the unused 3-D coordinates and are dropped). An empty file
    is valid: the detector found nothing.
    """
    return read_rows(path, DET_SPEC)[:, :7]  # (M, 7)


def read_mot_results(path: str | Path) -> np.ndarray:
    """Read a MOTChallenge tracker result file (``frame,id,x,y,w,h,score[,-1,-1,-1]``) into ``(M, 7)``.

    Each row must carry a track id >= 0. An empty file is valid.
    """
    path = Path(path)
    rows = read_det(path)
    _check_ids(rows, path)
    return rows


@dataclass(frozen=True)
class MotFrame:
    """Rows of one frame of a gt/det/result array. Shapes: N boxes."""

    frame: int
    boxes_xyxy: np.ndarray  # (N, 4)
    ids: np.ndarray  # (N,) int64 (-1 for detections)
    scores: np.ndarray  # (N,) float64: detection score, or gt 'considered' flag
    classes: np.ndarray  # (N,) int64 (-1 where the file has none)
    visibility: np.ndarray  # (N,) float64 (-1 where the file has none)


def group_by_frame(rows: np.ndarray, num_frames: int | None = None) -> list[MotFrame]:
    """Group ``(M, 7)`` or ``(M, 9)`` rows (any order) into one :class:`MotFrame` per frame 1..max(frame, num_frames).

    Frames without rows are present with empty arrays.
    """
    rows = np.asarray(rows, dtype=np.float64)
    if rows.ndim != 2 or rows.shape[1] not in (7, 9):
        raise ValueError(f"group_by_frame: expected rows of shape (M, 7) or (M, 9), got {rows.shape}")
    if rows.shape[1] == 7:
        rows = np.concatenate([rows, -np.ones((len(rows), 2))], axis=1)  # (M, 9)
    last = int(rows[:, 0].max()) if len(rows) else 0
    n = max(last, int(num_frames or 0))
    order = np.lexsort((rows[:, 1], rows[:, 0]))
    rows = rows[order]
    frame_of = rows[:, 0].astype(np.int64)
    starts = np.searchsorted(frame_of, np.arange(1, n + 2))  # (n + 1,)
    out = []
    for t in range(1, n + 1):
        chunk = rows[starts[t - 1] : starts[t]]  # (N_t, 9)
        out.append(
            MotFrame(
                frame=t,
                boxes_xyxy=xywh_to_xyxy(chunk[:, 2:6]),
                ids=chunk[:, 1].astype(np.int64),
                scores=chunk[:, 6].copy(),
                classes=chunk[:, 7].astype(np.int64),
                visibility=chunk[:, 8].copy(),
            )
        )
    return out


def _columns(*arrays, n: int, names: Sequence[str]) -> list[np.ndarray]:
    out = [np.asarray(a).reshape(-1) for a in arrays]
    lengths = {name: len(a) for name, a in zip(names, out)}
    if any(v != n for v in lengths.values()):
        raise ValueError(f"expected {n} values in every column, got {lengths}")
    return out


def write_gt(
    path: str | Path,
    frames,
    ids,
    boxes_xyxy,
    classes=None,
    visibility=None,
    considered=None,
) -> None:
    """Write a MOTChallenge ``gt.txt`` (9 columns) atomically, sorted by (frame, id).

    ``classes`` default 1 (pedestrian), ``visibility`` default 1.0, ``considered`` default 1.
    """
    boxes_xywh = xyxy_to_xywh(as_boxes(boxes_xyxy, "boxes_xyxy"))
    n = len(boxes_xywh)
    classes = np.ones(n) if classes is None else classes
    visibility = np.ones(n) if visibility is None else visibility
    considered = np.ones(n) if considered is None else considered
    frames, ids, classes, visibility, considered = _columns(
        frames, ids, classes, visibility, considered, n=n,
        names=("frames", "ids", "classes", "visibility", "considered"))
    order = np.lexsort((ids, frames))
    with atomic_write(path) as fh:
        for i in order:
            x, y, w, h = boxes_xywh[i]
            fh.write(
                f"{int(frames[i])},{int(ids[i])},{_num(x)},{_num(y)},{_num(w)},{_num(h)},"
                f"{int(considered[i])},{int(classes[i])},{_num(float(visibility[i]))}\n"
            )


def write_det(path: str | Path, frames, boxes_xyxy, scores) -> None:
    """Write a MOTChallenge ``det.txt`` (``frame,-1,x,y,w,h,score,-1,-1,-1``) atomically, sorted by frame."""
    boxes_xywh = xyxy_to_xywh(as_boxes(boxes_xyxy, "boxes_xyxy"))
    frames, scores = _columns(frames, scores, n=len(boxes_xywh), names=("frames", "scores"))
    order = np.argsort(np.asarray(frames), kind="stable")
    _write_mot_rows(path, frames[order], np.full(len(order), -1), boxes_xywh[order], scores[order])


def write_mot_results(path: str | Path, frames, ids, boxes_xyxy, scores) -> None:
    """Write tracks in the MOTChallenge result format ``frame,id,x,y,w,h,score,-1,-1,-1``, sorted by (frame, id)."""
    boxes_xywh = xyxy_to_xywh(as_boxes(boxes_xyxy, "boxes_xyxy"))
    frames, ids, scores = _columns(frames, ids, scores, n=len(boxes_xywh), names=("frames", "ids", "scores"))
    order = np.lexsort((ids, frames))
    _write_mot_rows(path, frames[order], ids[order], boxes_xywh[order], scores[order])


def _write_mot_rows(path, frames, ids, boxes_xywh, scores) -> None:
    """``frame,id,x,y,w,h,score,-1,-1,-1`` per row, in the given order, vectorised (boxes to 2 decimals, scores
    to 4, rounded half to even)."""
    text = format_rows([np.asarray(frames, dtype=np.int64), np.asarray(ids, dtype=np.int64), *boxes_xywh.T,
                        np.asarray(scores, dtype=np.float64)], [0, 0, 2, 2, 2, 2, 4], tail=",-1,-1,-1")
    with atomic_write(path, "wb") as fh:
        fh.write(text)


@dataclass(frozen=True)
class SeqInfo:
    """The ``[Sequence]`` section of a MOTChallenge ``seqinfo.ini``."""

    name: str
    frame_rate: float
    seq_length: int
    im_width: int
    im_height: int
    im_dir: str = "img1"
    im_ext: str = ".jpg"

    def __post_init__(self):
        if self.frame_rate <= 0:
            raise ValueError(f"frame_rate must be > 0, got {self.frame_rate}")
        if self.seq_length < 0 or self.im_width <= 0 or self.im_height <= 0:
            raise ValueError(
                f"expected seq_length >= 0 and a positive image size, got {self.seq_length}, "
                f"{self.im_width}x{self.im_height}")


_SEQINFO_KEYS = {  # ini key -> (field, type)
    "name": ("name", str),
    "imdir": ("im_dir", str),
    "framerate": ("frame_rate", float),
    "seqlength": ("seq_length", int),
    "imwidth": ("im_width", int),
    "imheight": ("im_height", int),
    "imext": ("im_ext", str),
}


def read_seqinfo(path: str | Path) -> SeqInfo:
    """Read a ``seqinfo.ini``; a missing section or key, or a non-numeric value, is an InputError naming it."""
    path = Path(path)
    text = "\n".join(read_text_lines(path))
    parser = configparser.ConfigParser()
    try:
        parser.read_string(text, source=str(path))
    except configparser.Error as exc:
        raise InputError(f"not a valid ini file: {exc.message.splitlines()[0]}", path) from None
    if not parser.has_section("Sequence"):
        raise InputError(f"expected a [Sequence] section, got sections {parser.sections()}", path)
    sec = parser["Sequence"]  # keys are lower-cased by configparser
    values = {}
    for key, (fieldname, typ) in _SEQINFO_KEYS.items():
        if key not in sec:
            if fieldname in ("im_dir", "im_ext"):
                continue
            raise InputError(f"[Sequence] has no {key!r} (expected name, frameRate, seqLength, imWidth, imHeight)",
                             path)
        raw = sec[key].strip()
        try:
            values[fieldname] = typ(float(raw)) if typ is int else typ(raw)
            if typ is int and float(raw) != int(float(raw)):
                raise ValueError
        except ValueError:
            raise InputError(f"[Sequence] {key}: expected {'an integer' if typ is int else 'a number'}, got {raw!r}",
                             path) from None
    try:
        return SeqInfo(**values)
    except ValueError as exc:
        raise InputError(f"[Sequence]: {exc}", path) from None


def write_seqinfo(path: str | Path, info: SeqInfo) -> None:
    """Write ``info`` as a MOTChallenge ``seqinfo.ini`` atomically (keys in the MOTChallenge spelling)."""
    fr = _num(info.frame_rate)
    atomic_write_text(
        path,
        "[Sequence]\n"
        f"name={info.name}\nimDir={info.im_dir}\nframeRate={fr}\nseqLength={info.seq_length}\n"
        f"imWidth={info.im_width}\nimHeight={info.im_height}\nimExt={info.im_ext}\n",
    )


def visdrone_to_mot_gt(rows: np.ndarray) -> np.ndarray:
    """VisDrone annotation rows ``(M, 10)`` -> MOTChallenge gt rows ``(M', 9)``.

    Only the 10 real categories are kept (ignored regions and "others" are dropped); ``considered`` is the
    VisDrone score column, ``class`` the VisDrone category, ``visibility`` is 1.0 / 0.75 / 0.25 for VisDrone
    occlusion 0 / 1 / 2 (the centres of its bins none, 1-50 %, 50-100 % occluded).
    """
    rows = np.asarray(rows, dtype=np.float64).reshape(-1, 10)  # (M, 10)
    cat = rows[:, 7]
    keep = (cat >= 1) & (cat <= 10)
    r = rows[keep]
    vis = np.select([r[:, 9] <= 0, r[:, 9] == 1], [1.0, 0.75], 0.25)
    return np.concatenate([r[:, :6], r[:, 6:7], r[:, 7:8], vis[:, None]], axis=1)  # (M', 9)


@dataclass(frozen=True)
class MotSequence:
    """A MOTChallenge sequence folder: its ``seqinfo.ini``, frame images and (when present) gt and det rows."""

    root: Path
    info: SeqInfo
    image_paths: tuple[Path, ...]
    gt: np.ndarray | None  # (M, 9) or None without gt/gt.txt
    det: np.ndarray | None  # (D, 7) or None without det/det.txt


def open_mot_sequence(folder: str | Path, require_gt: bool = False) -> MotSequence:
    """Open ``<seq>/seqinfo.ini``, ``<seq>/<imDir>/*<imExt>``, ``gt/gt.txt`` and ``det/det.txt``.

    Checks: ``seqinfo.ini`` is present and valid; the image folder holds exactly ``seqLength`` images; gt and det
    rows do not go beyond ``seqLength``; ``gt/gt.txt`` exists when ``require_gt``.
    """
    folder = Path(folder)
    if not (folder / "seqinfo.ini").is_file():
        raise InputError("expected a MOTChallenge sequence folder with a seqinfo.ini", folder)
    info = read_seqinfo(folder / "seqinfo.ini")
    img_dir = folder / info.im_dir
    if not img_dir.is_dir():
        raise InputError(f"seqinfo.ini names imDir={info.im_dir!r}, but there is no such folder", folder)
    images = tuple(sorted(p for p in img_dir.iterdir() if p.is_file() and p.suffix.lower() == info.im_ext.lower()))
    if len(images) != info.seq_length:
        raise InputError(f"seqinfo.ini says seqLength={info.seq_length}, but the folder has {len(images)} "
                         f"{info.im_ext} images", img_dir)
    gt_path, det_path = folder / "gt" / "gt.txt", folder / "det" / "det.txt"
    if require_gt and not gt_path.is_file():
        raise InputError("no ground truth (expected gt/gt.txt)", folder)
    gt = read_gt(gt_path) if gt_path.is_file() else None
    det = read_det(det_path) if det_path.is_file() else None
    for name, rows, path in (("gt", gt, gt_path), ("det", det, det_path)):
        if rows is not None and len(rows) and rows[:, 0].max() > info.seq_length:
            raise InputError(f"{name} rows reach frame {int(rows[:, 0].max())}, beyond seqLength={info.seq_length}",
                             path)
    return MotSequence(folder, info, images, gt, det)

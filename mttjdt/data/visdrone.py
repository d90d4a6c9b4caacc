"""VisDrone2019-MOT input and output.

Layout of a split folder (``VisDrone2019-MOT-val`` etc.)::

    <split>/sequences/<seq>/0000001.jpg, 0000002.jpg, ...
    <split>/annotations/<seq>.txt

Annotation line: ``frame,target_id,x,y,w,h,score,category,truncation,occlusion`` (``x, y, w, h`` in pixels,
top-left corner). Files are not sorted by frame (the real ones are sorted by target id, then frame); every reader
here accepts any order. Result line (what a tracker writes): ``frame,id,x,y,w,h,score,category,-1,-1``.

Validation: every reader checks each line and raises :class:`~mttjdt.errors.InputError` naming the file, the
1-based line number, what was expected and what came. Files are parsed by a C parser first and line by line only
when that has any doubt (:mod:`mttjdt.data.textrows`), so a good file reads at C speed and a bad one gets its
line named. Boxes are converted to the internal ``xyxy`` format here, at the edge, and nowhere else.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from mttjdt.data.categories import IGNORED_CATEGORY, OTHERS_CATEGORY
from mttjdt.data.textrows import RowSpec, format_rows, parse_rows, read_rows, read_text_lines
from mttjdt.errors import InputError
from mttjdt.fileio import atomic_write
from mttjdt.geometry import xywh_to_xyxy, xyxy_to_xywh

__all__ = [
    "ANNOTATION_COLUMNS",
    "FrameAnnotations",
    "SequenceAnnotations",
    "VisDroneSequence",
    "VisDroneSplit",
    "read_annotation_rows",
    "read_result_rows",
    "parse_rows",
    "read_text_lines",
    "load_annotations",
    "annotations_from_rows",
    "write_annotations",
    "write_results",
    "list_images",
    "image_size",
    "read_image",
    "open_split",
]

ANNOTATION_COLUMNS = ("frame", "id", "x", "y", "w", "h", "score", "category", "truncation", "occlusion")
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")
#: An annotation line: exactly the 10 columns of :data:`ANNOTATION_COLUMNS`.
ANNOTATION_SPEC = RowSpec(10, 10, check_category=True)
#: A result line: ``frame,id,x,y,w,h,score,category`` and optionally the two unused ``-1,-1``.
RESULT_SPEC = RowSpec(8, 10, check_category=True)


def read_annotation_rows(path: str | Path, allow_empty: bool = False) -> np.ndarray:
    """Read a VisDrone annotation file into a validated ``(M, 10)`` float64 array in file order.

    Columns are :data:`ANNOTATION_COLUMNS`. An empty file is an error unless ``allow_empty``.
    """
    path = Path(path)
    rows = read_rows(path, ANNOTATION_SPEC)
    if len(rows) == 0 and not allow_empty:
        raise InputError("annotation file is empty: expected lines frame,id,x,y,w,h,score,category,trunc,occ", path)
    return rows


def read_result_rows(path: str | Path) -> np.ndarray:
    """Read a tracker result file (``frame,id,x,y,w,h,score,category[,-1,-1]``) into a ``(M, 10)`` array.

    Eight to ten columns are accepted (missing ones are -1). An empty file is valid: the tracker output nothing.
    """
    return read_rows(path, RESULT_SPEC)


@dataclass(frozen=True)
class FrameAnnotations:
    """Ground truth of one frame, objects apart from ignored regions.

    Shapes: N objects (categories 1..10), K ignored regions (category 0), O "others" boxes (category 11).
    """

    frame: int
    boxes_xyxy: np.ndarray  # (N, 4)
    ids: np.ndarray  # (N,) int64
    classes: np.ndarray  # (N,) int64, category ids 1..10
    scores: np.ndarray  # (N,) float64, the annotation's score column (1 = considered, 0 = ignored)
    truncation: np.ndarray  # (N,) int64
    occlusion: np.ndarray  # (N,) int64
    ignored_xyxy: np.ndarray  # (K, 4) category-0 regions
    others_xyxy: np.ndarray  # (O, 4) category-11 boxes

    @property
    def num_objects(self) -> int:
        return len(self.boxes_xyxy)

    @property
    def ignore_regions_xyxy(self) -> np.ndarray:
        """Category 0 and 11 boxes together, as the official evaluation's ignore mask uses them: ``(K + O, 4)``."""
        return np.concatenate([self.ignored_xyxy, self.others_xyxy], axis=0)


def _empty_frame(frame: int) -> FrameAnnotations:
    z4 = np.zeros((0, 4))
    zi = np.zeros(0, dtype=np.int64)
    return FrameAnnotations(frame, z4, zi, zi, np.zeros(0), zi, zi, z4, z4)


@dataclass(frozen=True)
class SequenceAnnotations:
    """All ground truth of one sequence, indexed by frame number (1-based)."""

    name: str
    rows: np.ndarray  # (M, 10) raw validated rows, sorted by (frame, id)
    num_frames: int
    _frames: dict = field(repr=False, compare=False, default_factory=dict)

    def frame(self, t: int) -> FrameAnnotations:
        """Annotations of frame ``t`` (1-based); a frame without annotations gives empty arrays."""
        return self._frames.get(int(t)) or _empty_frame(int(t))

    def frames(self) -> list[FrameAnnotations]:
        """Every frame 1..num_frames in order."""
        return [self.frame(t) for t in range(1, self.num_frames + 1)]

    @property
    def object_rows(self) -> np.ndarray:
        """Rows of real objects (categories 1..10), ``(M', 10)``."""
        cat = self.rows[:, 7]
        return self.rows[(cat != IGNORED_CATEGORY) & (cat != OTHERS_CATEGORY)]


def annotations_from_rows(name: str, rows: np.ndarray, num_frames: int | None = None) -> SequenceAnnotations:
    """Group validated ``(M, 10)`` rows (any order) into per-frame arrays."""
    rows = np.asarray(rows, dtype=np.float64).reshape(-1, 10)  # (M, 10)
    order = np.lexsort((rows[:, 1], rows[:, 0]))
    rows = rows[order]
    last = int(rows[:, 0].max()) if len(rows) else 0
    n_frames = max(last, int(num_frames or 0))
    frames: dict[int, FrameAnnotations] = {}
    if len(rows):
        fr = rows[:, 0].astype(np.int64)
        bounds = np.flatnonzero(np.diff(fr)) + 1
        for chunk in np.split(rows, bounds):
            t = int(chunk[0, 0])
            cat = chunk[:, 7].astype(np.int64)
            obj = (cat != IGNORED_CATEGORY) & (cat != OTHERS_CATEGORY)
            boxes = xywh_to_xyxy(chunk[:, 2:6])
            frames[t] = FrameAnnotations(
                frame=t,
                boxes_xyxy=boxes[obj],
                ids=chunk[obj, 1].astype(np.int64),
                classes=cat[obj],
                scores=chunk[obj, 6],
                truncation=chunk[obj, 8].astype(np.int64),
                occlusion=chunk[obj, 9].astype(np.int64),
                ignored_xyxy=boxes[cat == IGNORED_CATEGORY],
                others_xyxy=boxes[cat == OTHERS_CATEGORY],
            )
    return SequenceAnnotations(name=name, rows=rows, num_frames=n_frames, _frames=frames)


def load_annotations(path: str | Path, num_frames: int | None = None, allow_empty: bool = False) -> SequenceAnnotations:
    """Read and group one annotation file; the sequence name is the file's stem."""
    path = Path(path)
    return annotations_from_rows(path.stem, read_annotation_rows(path, allow_empty=allow_empty), num_frames)


def _format_rows(rows: np.ndarray) -> Iterable[str]:
    for r in rows:
        yield (
            f"{int(r[0])},{int(r[1])},{_num(r[2])},{_num(r[3])},{_num(r[4])},{_num(r[5])},"
            f"{_num(r[6])},{int(r[7])},{int(r[8])},{int(r[9])}\n"
        )


def _num(v: float) -> str:
    """Integers print without a decimal point (as VisDrone files do); others with up to 4 decimals."""
    if float(v).is_integer():
        return str(int(v))
    return f"{v:.4f}".rstrip("0").rstrip(".")


def write_annotations(path: str | Path, rows: np.ndarray) -> None:
    """Write ``(M, 10)`` annotation rows (``xywh`` columns) atomically, in the given order."""
    rows = np.asarray(rows, dtype=np.float64).reshape(-1, 10)  # (M, 10)
    with atomic_write(path) as fh:
        fh.writelines(_format_rows(rows))


def write_results(
    path: str | Path,
    frames: Sequence[int] | np.ndarray,
    ids: Sequence[int] | np.ndarray,
    boxes_xyxy: np.ndarray,
    scores: Sequence[float] | np.ndarray,
    classes: Sequence[int] | np.ndarray,
) -> None:
    """Write tracks in the VisDrone result format ``frame,id,x,y,w,h,score,category,-1,-1`` atomically.

    ``classes`` are VisDrone category ids (1..10). Rows are written sorted by (frame, id).
    """
    frames = np.asarray(frames, dtype=np.int64).reshape(-1)
    ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    boxes_xywh = xyxy_to_xywh(boxes_xyxy)
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    classes = np.asarray(classes, dtype=np.int64).reshape(-1)
    n = len(frames)
    if not (len(ids) == len(boxes_xywh) == len(scores) == len(classes) == n):
        raise ValueError(
            f"write_results: expected equal lengths, got frames={n} ids={len(ids)} boxes={len(boxes_xywh)} "
            f"scores={len(scores)} classes={len(classes)}"
        )
    order = np.lexsort((ids, frames))
    # format_rows rounds to the printed precision first, so -1e-7 prints as 0.00, not -0.00
    text = format_rows([frames[order], ids[order], *boxes_xywh[order].T, scores[order], classes[order]],
                       [0, 0, 2, 2, 2, 2, 4, 0], tail=",-1,-1")
    with atomic_write(path, "wb") as fh:
        fh.write(text)


def list_images(folder: str | Path) -> list[Path]:
    """The frame images of a sequence folder, in frame order (``0000001.jpg`` ...)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("expected a folder of frame images", folder)
    images = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())
    if not images:
        raise InputError(f"no frame images ({', '.join(IMAGE_SUFFIXES)}) in this folder", folder)
    return images


def image_size(path: str | Path) -> tuple[int, int]:
    """``(width, height)`` of an image, read from its header only."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            return int(im.width), int(im.height)
    except FileNotFoundError:
        raise InputError("image not found", path) from None
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"unreadable image: {exc}", path) from None


def read_image(path: str | Path) -> np.ndarray:
    """Read a frame as an ``(H, W, 3)`` uint8 **RGB** array; a missing or corrupt file is an InputError."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise InputError("image not found", path)
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError("unreadable image (not a valid jpg/png?)", path)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


@dataclass(frozen=True)
class VisDroneSequence:
    """One sequence of a split: its frames on disk and (when present) its annotation file."""

    name: str
    image_paths: tuple[Path, ...]
    annotation_path: Path | None
    width: int
    height: int

    @property
    def num_frames(self) -> int:
        return len(self.image_paths)

    def annotations(self) -> SequenceAnnotations:
        """Read this sequence's ground truth (error if it has none)."""
        if self.annotation_path is None:
            raise InputError(f"sequence {self.name} has no annotation file")
        ann = load_annotations(self.annotation_path, num_frames=self.num_frames)
        if ann.num_frames > self.num_frames:
            warnings.warn(
                f"{self.annotation_path}: annotations reach frame {ann.num_frames} but the sequence has"
                f" {self.num_frames} images; frames beyond the last image are never shown",
                stacklevel=2,
            )
        return ann

    def image(self, t: int) -> np.ndarray:
        """Frame ``t`` (1-based) as ``(H, W, 3)`` uint8 RGB; error if its size differs from the sequence's."""
        if not 1 <= t <= self.num_frames:
            raise IndexError(f"frame {t} out of range 1..{self.num_frames} for {self.name}")
        img = read_image(self.image_paths[t - 1])
        if img.shape[:2] != (self.height, self.width):
            raise InputError(
                f"frame size {img.shape[1]}x{img.shape[0]} differs from the sequence's {self.width}x{self.height}"
                " (first frame); every frame of a sequence must have one size",
                self.image_paths[t - 1],
            )
        return img


@dataclass(frozen=True)
class VisDroneSplit:
    """A split folder: ``sequences/`` and (optionally) ``annotations/``."""

    root: Path
    sequences: tuple[VisDroneSequence, ...]

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.sequences]

    def __getitem__(self, name: str) -> VisDroneSequence:
        for s in self.sequences:
            if s.name == name:
                return s
        raise KeyError(f"no sequence {name!r} in {self.root}; have {self.names}")

    def __len__(self) -> int:
        return len(self.sequences)


def open_split(
    root: str | Path,
    require_annotations: bool = True,
    check_frame_sizes: bool = True,
    sequences: Sequence[str] | None = None,
) -> VisDroneSplit:
    """Open a VisDrone2019-MOT split folder.

    ``require_annotations``: a sequence folder without ``annotations/<seq>.txt`` is an error (True) or is opened
    without ground truth (False, for tracking only). ``check_frame_sizes`` reads every frame's header (cheap) and
    raises if one differs from the first frame. Entries of ``sequences/`` that are not folders are skipped with
    a warning. ``sequences`` restricts to the named sequences (unknown names are an error).
    """
    root = Path(root)
    seq_dir = root / "sequences"
    if not seq_dir.is_dir():
        raise InputError("expected a VisDrone split folder with a 'sequences/' subfolder (and 'annotations/')", root)
    ann_dir = root / "annotations"
    entries = sorted(seq_dir.iterdir())
    for p in entries:
        if not p.is_dir():
            warnings.warn(f"{p}: not a sequence folder, skipped", stacklevel=2)
    folders = [p for p in entries if p.is_dir()]
    if sequences is not None:
        known = {p.name for p in folders}
        missing = [s for s in sequences if s not in known]
        if missing:
            raise InputError(f"unknown sequence(s) {missing}; the split has {sorted(known)}", seq_dir)
        folders = [p for p in folders if p.name in set(sequences)]
    if not folders:
        raise InputError("no sequence folders in sequences/", seq_dir)
    out = []
    for folder in folders:
        images = list_images(folder)
        ann = ann_dir / f"{folder.name}.txt"
        if not ann.is_file():
            if require_annotations:
                raise InputError(f"sequence {folder.name} has no annotation file (expected {ann})", folder)
            ann_path = None
        else:
            ann_path = ann
        w, h = image_size(images[0])
        if check_frame_sizes:
            for p in images[1:]:
                size = image_size(p)
                if size != (w, h):
                    raise InputError(
                        f"frame size {size[0]}x{size[1]} differs from the first frame's {w}x{h}; every frame of a"
                        " sequence must have one size",
                        p,
                    )
        out.append(VisDroneSequence(folder.name, tuple(images), ann_path, w, h))
    return VisDroneSplit(root, tuple(out))

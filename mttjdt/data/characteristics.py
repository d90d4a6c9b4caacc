"""Dataset characteristics per sequence, as in Section V-A of the MTTJDT paper (Keawboontan & Thammawichai, 2023).

For each sequence, over its *objects* (annotation rows of categories 1..10; ignored regions (0) and "others" (11)
left out):

``size``
    mean box area ``w * h`` in px^2.
``center_move``
    mean displacement (px) of an object's box centre between adjacent frames: over every pair of rows with the same
    id in frames ``t`` and ``t + 1``, the Euclidean distance of the two centres, averaged. (Camera motion included:
    it is the image-space movement a tracker has to bridge.)
``density``
    objects per frame: number of object rows / number of frames of the sequence.
``brightness``
    mean image brightness: for each frame, the mean of its greyscale ``L`` channel as Pillow computes it
    (``ImageStat.Stat(image.convert("L")).mean[0]``, with ``L = (299 R + 587 G + 114 B) / 1000``), averaged over
    the frames (every ``frame_step``-th frame); 0..255.
``people`` / ``vehicles``
    percentages (0..100) of the objects that are people (categories 1, 2) and vehicles (3..10).
``occlusion``
    mean of the occlusion column (VisDrone: 0 none, 1 partial, 2 heavy) over the objects.
``SCDB``
    ``size * center_move * density * brightness``.

Also reported: ``frames``, ``objects``, ``tracks`` (distinct object ids). A sequence without objects has NaN for
the per-object means and 0 for ``density``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mttjdt.data.categories import PEOPLE_CLASSES, VEHICLE_CLASSES
from mttjdt.data.visdrone import VisDroneSequence, VisDroneSplit, open_split
from mttjdt.errors import InputError

__all__ = ["COLUMNS", "characteristics_from_rows", "image_brightness", "sequence_characteristics",
           "characterize_split", "characterize"]

COLUMNS = ("frames", "objects", "tracks", "size", "center_move", "density", "brightness", "people", "vehicles",
           "occlusion", "SCDB")


def characteristics_from_rows(rows: np.ndarray, num_frames: int, brightness: float) -> dict[str, float]:
    """The characteristics of one sequence from its validated annotation rows ``(M, 10)`` (any order), its number of
    frames and its mean brightness (see the module docstring for every definition)."""
    rows = np.asarray(rows, dtype=np.float64).reshape(-1, 10)  # (M, 10)
    if num_frames < 1:
        raise ValueError(f"num_frames: expected >= 1, got {num_frames}")
    cat = rows[:, 7].astype(np.int64)
    obj = rows[(cat >= 1) & (cat <= 10)]
    n = len(obj)
    out: dict[str, float] = {"frames": int(num_frames), "objects": int(n),
                             "tracks": int(len(np.unique(obj[:, 1]))) if n else 0}
    if n == 0:
        out.update(size=np.nan, center_move=np.nan, density=0.0, brightness=float(brightness), people=np.nan,
                   vehicles=np.nan, occlusion=np.nan, SCDB=np.nan)
        return out
    size = float(np.mean(obj[:, 4] * obj[:, 5]))
    # adjacent-frame displacement of each id's box centre
    o = obj[np.lexsort((obj[:, 0], obj[:, 1]))]  # sorted by id, then frame
    centres = o[:, 2:4] + 0.5 * o[:, 4:6]  # (n, 2)
    same = (o[1:, 1] == o[:-1, 1]) & (o[1:, 0] - o[:-1, 0] == 1)  # (n-1,) pairs (t, t+1) of one id
    moves = np.hypot(*(centres[1:] - centres[:-1]).T)[same]
    center_move = float(moves.mean()) if len(moves) else np.nan
    density = n / float(num_frames)
    c = obj[:, 7].astype(np.int64)
    out.update(
        size=size,
        center_move=center_move,
        density=density,
        brightness=float(brightness),
        people=100.0 * float(np.isin(c, PEOPLE_CLASSES).mean()),
        vehicles=100.0 * float(np.isin(c, VEHICLE_CLASSES).mean()),
        occlusion=float(obj[:, 9].mean()),
        SCDB=size * center_move * density * float(brightness),
    )
    return out


def image_brightness(path: str | Path) -> float:
    """Mean of the greyscale ``L`` channel of one image (Pillow's ``ImageStat``); an unreadable file is an InputError."""
    from PIL import Image, ImageStat, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            return float(ImageStat.Stat(im.convert("L")).mean[0])
    except FileNotFoundError:
        raise InputError("image not found", path) from None
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"unreadable image: {exc}", path) from None


def sequence_characteristics(seq: VisDroneSequence, frame_step: int = 1) -> dict[str, float]:
    """Characteristics of one sequence of a split (reads its annotations and every ``frame_step``-th frame)."""
    if frame_step < 1:
        raise InputError(f"frame_step: expected >= 1, got {frame_step}")
    ann = seq.annotations()
    paths = seq.image_paths[::frame_step]
    brightness = float(np.mean([image_brightness(p) for p in paths]))
    return characteristics_from_rows(ann.rows, seq.num_frames, brightness)


def characterize_split(split: VisDroneSplit | str | Path, frame_step: int = 1, progress: bool = True):
    """A ``pandas.DataFrame`` with one row per sequence (index ``sequence``) and the columns :data:`COLUMNS`."""
    import pandas as pd
    from tqdm import tqdm

    if not isinstance(split, VisDroneSplit):
        split = open_split(split)
    records = []
    for seq in tqdm(split.sequences, desc="characterize", unit="seq", disable=not progress):
        records.append({"sequence": seq.name, **sequence_characteristics(seq, frame_step)})
    df = pd.DataFrame.from_records(records, columns=["sequence", *COLUMNS]).set_index("sequence")
    return df


def characterize(data_dir: str | Path, frame_step: int = 1, progress: bool = True):
    """Characteristics of a split folder (``sequences/`` + ``annotations/``), or of every split directly below
    ``data_dir`` (e.g. a benchmark root with ``train/`` and ``val/``; then a ``split`` column says which)."""
    import pandas as pd

    data_dir = Path(data_dir)
    if (data_dir / "sequences").is_dir():
        return characterize_split(data_dir, frame_step, progress)
    if not data_dir.is_dir():
        raise InputError("expected a folder (a VisDrone split, or a folder of splits)", data_dir)
    splits = sorted(p for p in data_dir.iterdir() if (p / "sequences").is_dir())
    if not splits:
        raise InputError("expected a VisDrone split folder (with 'sequences/' and 'annotations/') or a folder of "
                         "such splits (e.g. train/, val/); found neither", data_dir)
    frames = []
    for p in splits:
        df = characterize_split(p, frame_step, progress)
        df.insert(0, "split", p.name)
        frames.append(df)
    return pd.concat(frames)

"""The 12 VisDrone2019 object categories (annotation column 8) and the class sets used for training and evaluation.

Annotation category ids are 0..11. The detector predicts the 10 real categories 1..10 as model class indices
0..9 (``model_class = category - 1``). Category 0 ("ignored regions") and 11 ("others") are never trained on or
scored; both act as ignored regions in the official evaluation.
"""

from __future__ import annotations

CATEGORY_NAMES: tuple[str, ...] = (
    "ignored-regions",  # 0
    "pedestrian",  # 1
    "people",  # 2
    "bicycle",  # 3
    "car",  # 4
    "van",  # 5
    "truck",  # 6
    "tricycle",  # 7
    "awning-tricycle",  # 8
    "bus",  # 9
    "motor",  # 10
    "others",  # 11
)

IGNORED_CATEGORY = 0
OTHERS_CATEGORY = 11
#: The 10 categories the paper detects, tracks and reports ("--classes all").
ALL_CLASSES: tuple[int, ...] = tuple(range(1, 11))
#: The official toolkit's evaluation set (evalMOT.m): pedestrian, car, van, truck, bus ("--classes challenge").
CHALLENGE_CLASSES: tuple[int, ...] = (1, 4, 5, 6, 9)
NUM_MODEL_CLASSES = 10

#: People-type categories and vehicle-type categories (for the paper's "people"/"vehicles" shares).
PEOPLE_CLASSES: tuple[int, ...] = (1, 2)
VEHICLE_CLASSES: tuple[int, ...] = (3, 4, 5, 6, 7, 8, 9, 10)

#: One RGB colour per category id, for plots and the Rerun annotation context.
CATEGORY_COLORS: tuple[tuple[int, int, int], ...] = (
    (128, 128, 128),
    (230, 25, 75),
    (245, 130, 48),
    (255, 225, 25),
    (60, 180, 75),
    (70, 240, 240),
    (0, 130, 200),
    (145, 30, 180),
    (240, 50, 230),
    (210, 245, 60),
    (250, 190, 212),
    (170, 110, 40),
)


def category_name(category: int) -> str:
    """Name of a category id 0..11; raises ``ValueError`` for anything else."""
    if not 0 <= int(category) < len(CATEGORY_NAMES):
        raise ValueError(f"unknown VisDrone category {category}: expected 0..11")
    return CATEGORY_NAMES[int(category)]


def class_set(name: str) -> tuple[int, ...]:
    """``"all"`` -> the 10 categories, ``"challenge"`` -> the toolkit's 5."""
    if name == "all":
        return ALL_CLASSES
    if name == "challenge":
        return CHALLENGE_CLASSES
    raise ValueError(f"unknown class set {name!r}: expected 'all' or 'challenge'")

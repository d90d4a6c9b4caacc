"""Data layer: VisDrone2019-MOT and MOTChallenge I/O, the synthetic UAV benchmark, dataset characteristics.

Importing ``mttjdt.data`` is light (numpy only): torch-based modules (``mttjdt.data.pairs``) and image codecs are
imported where they are used, never here.
"""

from mttjdt.data.categories import (
    ALL_CLASSES,
    CATEGORY_NAMES,
    CHALLENGE_CLASSES,
    IGNORED_CATEGORY,
    OTHERS_CATEGORY,
    PEOPLE_CLASSES,
    VEHICLE_CLASSES,
    category_name,
)
from mttjdt.data.characteristics import characterize, characterize_split
from mttjdt.data.synth import PRESETS, SynthConfig, generate_split, make_benchmark
from mttjdt.data.visdrone import (
    FrameAnnotations,
    SequenceAnnotations,
    VisDroneSequence,
    VisDroneSplit,
    annotations_from_rows,
    load_annotations,
    open_split,
    read_annotation_rows,
    read_result_rows,
    write_annotations,
    write_results,
)

__all__ = [
    "ALL_CLASSES",
    "CATEGORY_NAMES",
    "CHALLENGE_CLASSES",
    "IGNORED_CATEGORY",
    "OTHERS_CATEGORY",
    "PEOPLE_CLASSES",
    "VEHICLE_CLASSES",
    "category_name",
    "characterize",
    "characterize_split",
    "PRESETS",
    "SynthConfig",
    "generate_split",
    "make_benchmark",
    "FrameAnnotations",
    "SequenceAnnotations",
    "VisDroneSequence",
    "VisDroneSplit",
    "annotations_from_rows",
    "load_annotations",
    "open_split",
    "read_annotation_rows",
    "read_result_rows",
    "write_annotations",
    "write_results",
]

"""mttjdt: a workbench for real-time UAV multi-object tracking with joint detection and tracking (MTTJDT).

The public API, importable from the top level::

    from mttjdt import ChainingXTracker, preset, evaluate, read_detections
    tracker = ChainingXTracker()                         # the shipped `mttjdt` preset
    out = tracker.update(boxes_xyxy, scores, classes)    # FrameTracks: ids, boxes_xyxy, scores, classes, det_index

Importing the package is cheap: every name below is loaded on first use (PEP 562), so ``import mttjdt`` pulls in
neither torch nor rerun nor cv2. The stages live in subpackages and import one way: ``geometry``/``config`` <-
``data`` <- ``model``, ``postprocess`` <- ``tracking`` <- ``eval`` <- ``infer`` (the engine) <- ``cli``; only
``viewer`` imports rerun.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

from mttjdt.errors import InputError, MttjdtError  # noqa: E402  (light, no dependencies)

#: Public name -> the module that defines it (imported when the name is first used).
_LAZY = {
    # tracking (numpy / scipy only)
    "ChainingXTracker": "mttjdt.tracking", "TrackerConfig": "mttjdt.tracking", "preset": "mttjdt.tracking",
    "PRESETS": "mttjdt.tracking", "FrameTracks": "mttjdt.tracking", "TrackEvent": "mttjdt.tracking",
    "events_to_frame": "mttjdt.tracking",
    # evaluation
    "evaluate": "mttjdt.eval", "evaluate_sequence": "mttjdt.eval",
    # readers and writers of the supported formats
    "read_detections": "mttjdt.data.detections", "open_split": "mttjdt.data.visdrone",
    "read_result_rows": "mttjdt.data.visdrone", "write_results": "mttjdt.data.visdrone",
    "read_gmc_file": "mttjdt.data.camera_motion",
    # other detectors' outputs (supervision Detections, ultralytics Results), duck-typed
    "track_detections": "mttjdt.adapters",
    # the model (torch)
    "load_checkpoint": "mttjdt.model", "resolve_weights": "mttjdt.model.zoo", "list_models": "mttjdt.model.zoo",
}

__all__ = ["__version__", "MttjdtError", "InputError", *_LAZY]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'mttjdt' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later uses skip this hook
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))

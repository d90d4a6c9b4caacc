"""Entity paths of an mttjdt recording (one sequence per recording), all on the ``frame`` sequence timeline.

======================================  =======================  ==================================================
entity path                             archetype                what
======================================  =======================  ==================================================
``video``                               AnnotationContext (st.)  the 12 VisDrone categories: names and colours
``video/image``                         EncodedImage / Image     the frame (downscaled, JPEG; static 2D scale
                                                                 transform back to original pixel coordinates)
``video/ignored``                       Boxes2D                  ignored regions (category 0) and "others" (11)
``video/gt``                            Boxes2D                  ground truth, coloured by category, label
                                                                 ``class#id``
``video/detections/t``                  Boxes2D                  the detector's boxes at t (class colour, score)
``video/detections/prev``               Boxes2D                  their paired boxes in frame t-1
``video/detections/arrows``             Arrows2D                 centre of the t-1 box -> centre of the t box
``video/tracks``                        Boxes2D                  tracker output (the result file's rows), one
                                                                 stable colour per id, label ``class#id``
``video/trajectories``                  LineStrips2D             each live track's last N centres, where they
                                                                 were in their own frames (raw; hidden at first)
``video/trajectories_ground``           LineStrips2D             the same centres moved into the current frame
                                                                 by the camera motion (given, or read off the
                                                                 chain): trails that stay on the ground in a pan
``video/events/<kind>``                 Boxes2D                  tracker events: born, matched, recovered_low,
                                                                 chain_linked, lost, refound, removed; label
                                                                 ``kind class#id s=score``
``video/errors/fp``                     Boxes2D                  evaluator: false positives (result boxes)
``video/errors/miss``                   Boxes2D                  evaluator: missed GT boxes
``video/errors/idsw``                   Boxes2D                  evaluator: ID switches, label
                                                                 ``gt#g old->new``
``video/causes/<kind>/<cause>``         Boxes2D                  why each error happened (``mttjdt analyze
                                                                 --errors``): one entity per cause, e.g.
                                                                 ``video/causes/FN/never_detected/tiny``,
                                                                 ``video/causes/IDSW/after_occlusion``; toggle each
``log/events``                          TextLog                  one line per tracker event
``log/errors``                          TextLog                  one line per ID switch
``stats/counts/{detections,tracks,gt}`` Scalars                  per-frame counts
``stats/errors/{fp,fn,idsw}``           Scalars                  cumulative FP, FN (misses), IDSW up to the frame
======================================  =======================  ==================================================

Every per-frame entity is logged at every recorded frame, empty where there is nothing (so that a box of frame
t never lingers on frame t+1 and the instance count at a frame is exactly that frame's data).
"""

from __future__ import annotations

ROOT = "video"
IMAGE = "video/image"
IGNORED = "video/ignored"
GT = "video/gt"
DETECTIONS = "video/detections/t"
DETECTIONS_PREV = "video/detections/prev"
DETECTION_ARROWS = "video/detections/arrows"
TRACKS = "video/tracks"
TRAJECTORIES = "video/trajectories"
TRAJECTORIES_GROUND = "video/trajectories_ground"
EVENTS = "video/events"
ERRORS = "video/errors"
CAUSES = "video/causes"
EVENT_LOG = "log/events"
ERROR_LOG = "log/errors"
STATS = "stats"
STATS_COUNTS = "stats/counts"
STATS_ERRORS = "stats/errors"

#: Time line of every per-frame entity.
TIMELINE = "frame"


def event_path(kind: str) -> str:
    """``video/events/<kind>`` (the kind made into one safe path part)."""
    return f"{EVENTS}/{_part(kind)}"


def error_path(kind: str) -> str:
    """``video/errors/<kind>`` for ``fp``, ``miss``, ``idsw``."""
    return f"{ERRORS}/{_part(kind)}"


def cause_path(kind: str, cause: str) -> str:
    """``video/causes/<kind>/<cause>``; a cause's ``/`` parts (``never_detected/tiny``) become path levels."""
    return "/".join([CAUSES, _part(kind)] + [_part(c) for c in str(cause).split("/") if c])


def count_path(name: str) -> str:
    return f"{STATS_COUNTS}/{_part(name)}"


def error_count_path(name: str) -> str:
    return f"{STATS_ERRORS}/{_part(name)}"


def _part(name: str) -> str:
    text = "".join(c if c.isalnum() or c in "_-" else "_" for c in str(name).strip())
    if not text:
        raise ValueError(f"cannot make an entity path part from {name!r}")
    return text

"""The factors a sweep varies, one at a time, and what each level means as synthetic-benchmark settings.

Every level of every factor is a set of :class:`~mttjdt.data.synth_config.SynthConfig` overrides on top of the same
base settings, seed and split name. The generator draws the camera path, the scene and the objects from separate
random streams (``mttjdt.data.synth_sequence``), so whatever a level does not change is drawn from the same random
numbers; scenes are alike in kind rather than pixel-identical, though (the world is sized to the camera's path, night
adds street lamps, more occluders shift the later scene draws), which is why every level is measured over several
seeds. ``stride`` changes no setting: it keeps every k-th frame of a k times longer sequence (the same scene seen at
30/k frames per second).

A level is written as text on the command line (``--levels 4,8,12``) and parsed by its factor; the text is the
level's label in every table. What each factor's number means:

``size``   ground resolution in px per metre at 960 px width (the default range is 5-11: a car is 22-50 px long);
           lower = a higher flight, tinier objects. The level sets ``pixels_per_metre`` to level x (0.9, 1.1).
``density`` annotated objects per frame (the real test-dev sequences span 9-110). Sets ``densities=(level,)``,
           ``density_jitter=0``.
``light``  ``day``, ``dusk``, ``night``, optionally ``@EXPOSURE`` (``day@0.5``: day light at half exposure; the
           default exposure of a named level is 1.0, where the benchmark draws 0.85-1.15).
``camera`` ``hover``, ``slow_pan``, ``fast_pan``, ``forward`` (the four regimes of the camera model, whose speeds,
           zoom and rotation were calibrated on the real VisDrone test-dev motion, docs/data.md), or ``jerky``: slow
           pan with :data:`JERKY_RATE_FACTOR` times the jerk rate (the jerks themselves keep the real ones'
           magnitudes).
``occlusion`` a multiplier of the occluders: park trees (``tree_density``), the share of roads lined with street
           trees and their spacing; 0 = no occluders, 1 = the benchmark's defaults. The occluded share of the objects
           that results is measured and reported beside it.
``stride`` keep every k-th frame (k = the level): the sequence at 30/k frames per second; the tracker's frame rate
           (which scales its lost-track buffer) follows.

Controlled levels (:func:`controls`, the sweep's default): the benchmark draws ground resolution (5-11 px/m), objects
per frame (9-110), light (day / dusk / night) and the camera regime per sequence, so with a handful of sequences a
level of one factor also lands on a different mix of the others (measured: mean box area -55% at stride 4, objects
per frame -18% at hover, with nothing else changed). Every level therefore starts from the *base level of every
other factor* (:data:`CONTROL_LEVELS`: 8 px/m, 50 objects per frame, day light at exposure 1, the slow pan, the
default occluders), with the population scaled to hit its objects-per-frame target (``density_match``), and
sets only its own factor's fields on top.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from typing import Any, Callable

from mttjdt.data.camera_motion import REGIMES, CameraMotionConfig
from mttjdt.data.synth_config import SynthConfig
from mttjdt.errors import InputError

__all__ = ["Level", "Factor", "FACTORS", "factor", "parse_levels", "JERKY_RATE_FACTOR", "SIZE_SPREAD",
           "CONTROL_LEVELS", "controls"]

#: ``size``: a level L draws each sequence's ground resolution from L x (1 - SIZE_SPREAD, 1 + SIZE_SPREAD).
SIZE_SPREAD = 0.1
#: ``camera=jerky``: the slow-pan regime with this many times its jerk rate (0.004 -> 0.04 jerks a frame, about one
#: every 25 frames; each jerk as in the real footage: median peak 22 px/frame over 8-40 frames).
JERKY_RATE_FACTOR = 10.0
#: ``occlusion``: the benchmark's default share of roads lined with street trees (SynthConfig.street_tree_share).
_STREET_TREE_SHARE = SynthConfig().street_tree_share
_STREET_TREE_SPACING = SynthConfig().street_tree_spacing_m
_LIGHTS = ("day", "dusk", "night")  # the order of SynthConfig.light_weights


@dataclass(frozen=True)
class Level:
    """One level of a factor: its label, the SynthConfig overrides that make it, and the frame stride."""

    #: The text the level was given as (its name in tables and folders).
    label: str
    #: A number for plotting the level on an axis (its index where the levels are names).
    x: float
    #: ``SynthConfig`` field -> value (``camera`` -> a whole CameraMotionConfig).
    overrides: dict[str, Any] = field(default_factory=dict)
    #: Keep every ``stride``-th frame (1 = all).
    stride: int = 1


@dataclass(frozen=True)
class Factor:
    """A factor of the sweep: its name, what it varies, its default levels and the parser of one level."""

    name: str
    description: str
    default_levels: tuple[str, ...]
    #: ``(text, index) -> Level``; raises InputError for a level this factor does not know.
    parse: Callable[[str, int], Level]
    #: The x-axis title of its plots.
    axis: str
    #: True when the levels are names (plotted as categories, in the order given).
    categorical: bool = False


def _number(factor_name: str, text: str, lo: float, hi: float, integer: bool = False) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"sweep {factor_name}: level {text!r} is not a number") from None
    if not math.isfinite(v) or not lo <= v <= hi or (integer and v != int(v)):
        kind = "a whole number" if integer else "a number"
        raise InputError(f"sweep {factor_name}: level {text!r} must be {kind} in [{lo:g}, {hi:g}]")
    return v


def _size(text: str, i: int) -> Level:
    v = _number("size", text, 1.0, 40.0)
    return Level(text, v, {"pixels_per_metre": (v * (1 - SIZE_SPREAD), v * (1 + SIZE_SPREAD))})


def _density(text: str, i: int) -> Level:
    v = _number("density", text, 1.0, 400.0)
    return Level(text, v, {"densities": (v,), "density_jitter": 0.0})


def _light(text: str, i: int) -> Level:
    m = re.fullmatch(r"(day|dusk|night)(?:@(\d+(?:\.\d+)?))?", text.strip().lower())
    if not m:
        raise InputError(f"sweep light: level {text!r}; expected day, dusk or night, optionally @EXPOSURE "
                         "(e.g. night@0.5)")
    exposure = float(m.group(2)) if m.group(2) else 1.0
    if not 0.05 <= exposure <= 3.0:
        raise InputError(f"sweep light: exposure {exposure:g} of level {text!r} must be in [0.05, 3]")
    weights = tuple(1.0 if name == m.group(1) else 0.0 for name in _LIGHTS)
    return Level(text, float(i), {"light_weights": weights, "exposure_range": (exposure, exposure)})


def _camera(text: str, i: int) -> Level:
    name = text.strip().lower()
    base = CameraMotionConfig()
    if name == "jerky":
        k = REGIMES.index("slow_pan")
        rates = tuple(r * JERKY_RATE_FACTOR if j == k else r for j, r in enumerate(base.jerk_rate))
        cam = dataclasses.replace(base, regime_weights=_one_hot(k), jerk_rate=rates)
    elif name in REGIMES:
        cam = dataclasses.replace(base, regime_weights=_one_hot(REGIMES.index(name)))
    else:
        raise InputError(f"sweep camera: level {text!r}; expected one of {list(REGIMES) + ['jerky']}")
    return Level(text, float(i), {"camera": cam})


def _occlusion(text: str, i: int) -> Level:
    v = _number("occlusion", text, 0.0, 5.0)
    spacing = tuple(s / max(v, 1.0) for s in _STREET_TREE_SPACING)
    return Level(text, v, {"tree_density": SynthConfig().tree_density * v,
                           "street_tree_share": min(1.0, _STREET_TREE_SHARE * v),
                           "street_tree_spacing_m": spacing})


def _stride(text: str, i: int) -> Level:
    v = _number("stride", text, 1, 10, integer=True)
    return Level(text, v, {}, stride=int(v))


def _one_hot(k: int) -> tuple[float, ...]:
    return tuple(1.0 if j == k else 0.0 for j in range(len(REGIMES)))


FACTORS: dict[str, Factor] = {
    f.name: f
    for f in (
        Factor("size", "object size (flight altitude): ground resolution", ("4", "6", "8", "11", "15"), _size,
               "ground resolution (px per metre at 960 px width)"),
        Factor("density", "objects per frame", ("10", "25", "50", "100"), _density, "annotated objects per frame"),
        Factor("light", "light and exposure", ("day", "day@0.5", "dusk", "night", "night@0.5"), _light,
               "light", categorical=True),
        Factor("camera", "camera motion", ("hover", "slow_pan", "fast_pan", "forward", "jerky"), _camera,
               "camera motion", categorical=True),
        Factor("occlusion", "occluders (trees, shelters)", ("0", "1", "2", "4"), _occlusion,
               "occluder multiplier (1 = benchmark default)"),
        Factor("stride", "frame stride (a lower frame rate)", ("1", "2", "3", "4"), _stride,
               "frame stride (30/k frames per second)"),
    )
}


#: The level every *other* factor is held at while one factor is swept (its base level: the centre of the benchmark's
#: size range, the density level nearest its mean objects per frame, day light, its most common camera regime, the
#: default occluders). ``stride`` has no fields: every frame is the base.
CONTROL_LEVELS: dict[str, str] = {"size": "8", "density": "50", "light": "day", "camera": "slow_pan",
                                  "occlusion": "1"}


def controls(swept: str) -> dict[str, Any]:
    """The SynthConfig overrides that hold every factor but ``swept`` at its base level (:data:`CONTROL_LEVELS`);
    the swept factor's own level is applied on top of these."""
    out: dict[str, Any] = {"density_match": True}  # every level hits its objects-per-frame target
    for name, text in CONTROL_LEVELS.items():
        if name != swept:
            out.update(FACTORS[name].parse(text, 0).overrides)
    return out


def factor(name: str) -> Factor:
    """The factor called ``name``; InputError listing the known ones otherwise."""
    try:
        return FACTORS[name]
    except KeyError:
        raise InputError(f"unknown sweep factor {name!r}; expected one of {sorted(FACTORS)}") from None


def parse_levels(f: Factor, levels: str | tuple[str, ...] | list[str] | None) -> tuple[Level, ...]:
    """``"4,8,12"`` (or a list, or None for the factor's defaults) -> its Levels, in the order given. A level
    given twice, or fewer than one level, is an InputError."""
    items = f.default_levels if levels is None else (
        levels.split(",") if isinstance(levels, str) else list(levels))
    items = [str(t).strip() for t in items if str(t).strip()]
    if not items:
        raise InputError(f"sweep {f.name}: no levels given")
    parsed = tuple(f.parse(t, i) for i, t in enumerate(items))
    labels = [p.label for p in parsed]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise InputError(f"sweep {f.name}: level(s) given twice: {dup}")
    return parsed

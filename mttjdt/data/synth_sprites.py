"""Object sprites for the synthetic UAV benchmark: the look of each VisDrone category, drawn from a
``numpy.random.Generator``.

Sprites are RGBA arrays in a canonical pose: vehicles point along +x (length along x), people stand upright (height
along y); :mod:`mttjdt.data.synth_sequence` rotates and places them. Shape legend: h, w = sprite size (px).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["Sprite", "render_sprite", "CLOTHES"]

# Category ids (VisDrone) used by the sprite painter.
PEDESTRIAN, PEOPLE, BICYCLE, CAR, VAN, TRUCK, TRICYCLE, AWNING_TRICYCLE, BUS, MOTOR = range(1, 11)

_CAR_COLOURS = np.array([  # RGB, weighted towards the white/black/silver of real traffic
    (235, 235, 232), (240, 240, 240), (20, 20, 22), (35, 35, 40), (165, 168, 172), (125, 128, 132),
    (175, 30, 30), (30, 60, 150), (60, 90, 60), (200, 170, 120), (90, 20, 25), (230, 200, 40),
], np.float64)
_CAR_WEIGHTS = np.array([3, 2, 2.5, 1.5, 2.5, 1.5, 1, 1, 0.4, 0.4, 0.4, 0.3])
_BUS_COLOURS = np.array([(230, 190, 30), (200, 40, 35), (40, 140, 70), (30, 90, 170), (235, 235, 235)], np.float64)
CLOTHES = np.array([
    (30, 30, 35), (220, 220, 220), (170, 40, 40), (40, 70, 150), (60, 110, 60), (200, 170, 60), (120, 80, 50),
    (150, 150, 155), (210, 100, 140), (90, 60, 130), (230, 120, 40),
], np.float64)



@dataclass(frozen=True)
class Sprite:
    """An object's look: RGBA poses in canonical orientation and the half extents of its body box (sprite px)."""

    poses: tuple[np.ndarray, ...]  # each (h, w, 4) uint8
    half_extent: tuple[float, float]  # (hx, hy): the annotated box is anchor +- these, before rotation
    anchor: tuple[float, float]  # (x, y) sprite px of the body centre (the object's position)
    upright: bool  # people: never rotated with the heading


def render_sprite(category: int, rng: np.random.Generator, ppm: float, along_m: float, across_m: float,
                  light_rgb: np.ndarray, night: bool, supersample: int = 3) -> Sprite:
    """Paint one object of ``category`` (1..10) with its size in metres (``along_m``: vehicle length or person
    height; ``across_m``: width) at ``ppm`` px/m, lit by ``light_rgb``; at ``night`` moving vehicles get lights.

    Drawn ``supersample`` times larger and shrunk with area averaging so tiny objects keep smooth edges.
    """
    s = supersample * ppm
    upright = category in (PEDESTRIAN, PEOPLE)
    L, Wd = along_m * s, across_m * s
    pad = int(math.ceil(0.25 * max(L, Wd) + 2 * supersample))
    if upright:
        h, w = int(math.ceil(L)) + 2 * pad, int(math.ceil(Wd * 1.6)) + 2 * pad
    else:
        h, w = int(math.ceil(Wd)) + 2 * pad, int(math.ceil(L)) + 2 * pad
        if night:
            w += int(math.ceil(1.2 * L))  # room for the headlight beam in front
    cx, cy = w / 2.0, h / 2.0
    if not upright and night:
        cx = pad + L / 2
    poses = []
    n_poses = 2 if category == PEDESTRIAN else 1
    palette = _palette(category, rng)
    for k in range(n_poses):
        img = np.zeros((h, w, 4), np.float32)
        if upright:
            _paint_person(img, cx, cy, L, Wd, palette, category, k, s)
        else:
            _paint_vehicle(img, cx, cy, L, Wd, palette, category, s, rng, night)
        # texture: per-pixel shading noise on the body
        tex = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), supersample * 0.8)
        img[..., :3] *= (0.88 + 0.24 * tex)[..., None]
        img[..., :3] *= light_rgb[None, None, :].astype(np.float32)
        if not upright and night:
            _paint_lights(img, cx, cy, L, Wd, s)
        sw, sh = max(1, round(w / supersample)), max(1, round(h / supersample))
        small = cv2.resize(np.clip(img, 0, 255), (sw, sh), interpolation=cv2.INTER_AREA)
        poses.append(small.astype(np.uint8))
    fx, fy = sw / w, sh / h
    if upright:
        half = (0.5 * Wd * fx * 1.15, 0.5 * L * fy)
    else:
        half = (0.5 * L * fx, 0.5 * Wd * fy)
    return Sprite(tuple(poses), half, (cx * fx, cy * fy), upright)


def _palette(category, rng) -> dict[str, np.ndarray]:
    pick = lambda arr: arr[rng.integers(len(arr))] * rng.uniform(0.85, 1.1)  # noqa: E731
    car = _CAR_COLOURS[rng.choice(len(_CAR_COLOURS), p=_CAR_WEIGHTS / _CAR_WEIGHTS.sum())] * rng.uniform(0.9, 1.05)
    return {
        "car": car,
        "bus": pick(_BUS_COLOURS),
        "shirt": pick(CLOTHES),
        "trousers": pick(CLOTHES[:5]) * 0.7,
        "cargo": pick(np.array([(190, 190, 190), (230, 230, 225), (60, 110, 70), (170, 130, 80), (60, 80, 140)],
                               np.float64)),
        "cab": pick(np.array([(40, 80, 170), (190, 40, 40), (230, 230, 230), (220, 150, 40)], np.float64)),
        "awning": pick(np.array([(210, 40, 40), (40, 90, 190), (40, 150, 70), (230, 180, 30)], np.float64)),
        "skin": np.array(rng.choice([(225, 185, 150), (190, 140, 100), (140, 95, 65)]), np.float64),
        "hair": np.array(rng.choice([(25, 20, 18), (60, 40, 25), (120, 110, 100)]), np.float64),
    }


def _c(col) -> tuple[float, float, float, float]:
    return float(col[0]), float(col[1]), float(col[2]), 255.0


def _rrect(img, cx, cy, hl, hw, col, radius=0.0) -> None:
    """Axis-aligned (rounded) rectangle centred at (cx, cy) with half sizes (hl along x, hw along y)."""
    r = int(max(0, min(radius, hl, hw)))
    x0, y0, x1, y1 = int(round(cx - hl)), int(round(cy - hw)), int(round(cx + hl)), int(round(cy + hw))
    if r <= 1:
        cv2.rectangle(img, (x0, y0), (x1, y1), _c(col), -1)
        return
    cv2.rectangle(img, (x0 + r, y0), (x1 - r, y1), _c(col), -1)
    cv2.rectangle(img, (x0, y0 + r), (x1, y1 - r), _c(col), -1)
    for px, py in ((x0 + r, y0 + r), (x1 - r, y0 + r), (x0 + r, y1 - r), (x1 - r, y1 - r)):
        cv2.circle(img, (px, py), r, _c(col), -1, cv2.LINE_AA)


def _halo(img, cx, cy, hl, hw, s) -> None:
    """A soft dark contact shadow under a vehicle (semi-transparent)."""
    sh = np.zeros(img.shape[:2], np.float32)
    cv2.rectangle(sh, (int(cx - hl), int(cy - hw)), (int(cx + hl + 0.3 * s), int(cy + hw + 0.3 * s)), 1.0, -1)
    sh = cv2.GaussianBlur(sh, (0, 0), max(1.0, 0.25 * s))
    a = 0.45 * sh
    img[..., :3] *= 1 - a[..., None]
    img[..., 3] = np.maximum(img[..., 3], 255 * a)


def _paint_vehicle(img, cx, cy, L, Wd, pal, cat, s, rng, night) -> None:
    hl, hw = L / 2, Wd / 2
    _halo(img, cx, cy, hl, hw, s)
    dark_glass = np.array([30, 38, 48], np.float64)
    if cat == CAR:
        body = pal["car"]
        _rrect(img, cx, cy, hl, hw, body * 0.8, radius=0.35 * hw)
        _rrect(img, cx, cy, hl * 0.94, hw * 0.86, body, radius=0.3 * hw)
        _rrect(img, cx + 0.28 * hl, cy, 0.13 * hl, hw * 0.78, dark_glass)  # windshield
        _rrect(img, cx - 0.5 * hl, cy, 0.09 * hl, hw * 0.72, dark_glass)  # rear window
        _rrect(img, cx - 0.1 * hl, cy, 0.26 * hl, hw * 0.7, np.minimum(body * 1.08 + 8, 255))  # roof
    elif cat == VAN:
        body = pal["car"] if rng.random() < 0.3 else np.array([225, 225, 222]) * rng.uniform(0.8, 1.05)
        _rrect(img, cx, cy, hl, hw, body * 0.78, radius=0.15 * hw)
        _rrect(img, cx - 0.05 * hl, cy, hl * 0.9, hw * 0.88, body)
        _rrect(img, cx + 0.78 * hl, cy, 0.1 * hl, hw * 0.8, dark_glass)  # short nose windshield
        for k in range(3):  # roof ribs
            x = cx - 0.6 * hl + k * 0.45 * hl
            cv2.line(img, (int(x), int(cy - 0.8 * hw)), (int(x), int(cy + 0.8 * hw)), _c(body * 0.85), max(1, int(0.06 * s)))
    elif cat == TRUCK:
        cab = pal["cab"]
        cargo = pal["cargo"]
        _rrect(img, cx + 0.82 * hl, cy, 0.18 * hl, hw * 0.95, cab * 0.85)
        _rrect(img, cx + 0.83 * hl, cy, 0.14 * hl, hw * 0.85, cab)
        _rrect(img, cx + 0.93 * hl, cy, 0.04 * hl, hw * 0.8, dark_glass)
        _rrect(img, cx - 0.18 * hl, cy, 0.8 * hl, hw, cargo * 0.75)
        _rrect(img, cx - 0.18 * hl, cy, 0.76 * hl, hw * 0.9, cargo)
        for k in range(7):
            x = cx - 0.9 * hl + k * 0.24 * hl
            cv2.line(img, (int(x), int(cy - 0.85 * hw)), (int(x), int(cy + 0.85 * hw)), _c(cargo * 0.8), max(1, int(0.05 * s)))
    elif cat == BUS:
        body = pal["bus"]
        _rrect(img, cx, cy, hl, hw, body * 0.75, radius=0.2 * hw)
        _rrect(img, cx, cy, hl * 0.97, hw * 0.92, body, radius=0.2 * hw)
        # window bands along both sides
        _rrect(img, cx, cy - 0.72 * hw, 0.9 * hl, 0.14 * hw, dark_glass)
        _rrect(img, cx, cy + 0.72 * hw, 0.9 * hl, 0.14 * hw, dark_glass)
        _rrect(img, cx + 0.95 * hl, cy, 0.04 * hl, 0.8 * hw, dark_glass)
        for k in range(2):  # roof AC units
            _rrect(img, cx - 0.4 * hl + k * 0.6 * hl, cy, 0.12 * hl, 0.4 * hw, np.array([200, 200, 205]))
    elif cat in (TRICYCLE, AWNING_TRICYCLE):
        cab = pal["cab"]
        _rrect(img, cx + 0.6 * hl, cy, 0.35 * hl, hw * 0.7, cab, radius=0.3 * hw)  # cab / driver seat
        cv2.circle(img, (int(cx + 0.55 * hl), int(cy)), max(1, int(0.2 * s)), _c(pal["hair"]), -1, cv2.LINE_AA)
        if cat == TRICYCLE:
            bed = np.array([120, 100, 80]) * rng.uniform(0.8, 1.2)
            _rrect(img, cx - 0.3 * hl, cy, 0.6 * hl, hw, bed * 0.7)
            _rrect(img, cx - 0.3 * hl, cy, 0.54 * hl, hw * 0.85, bed)
            for _ in range(3):  # cargo lumps
                cv2.circle(img, (int(cx - 0.3 * hl + rng.uniform(-0.4, 0.4) * hl), int(cy + rng.uniform(-0.5, 0.5) * hw)),
                           max(1, int(0.25 * s)), _c(pal["cargo"]), -1, cv2.LINE_AA)
        else:  # striped awning over the rear
            x0, x1 = int(cx - 0.95 * hl), int(cx + 0.3 * hl)
            n_str = 6
            for k in range(n_str):
                col = pal["awning"] if k % 2 == 0 else np.array([235, 235, 230])
                y0 = int(cy - hw + k * 2 * hw / n_str)
                y1 = int(cy - hw + (k + 1) * 2 * hw / n_str)
                cv2.rectangle(img, (x0, y0), (x1, y1), _c(col), -1)
    elif cat in (MOTOR, BICYCLE):
        if cat == MOTOR:  # a thick dark body with a light seat, a rider with a helmet
            body = np.array([25, 25, 28]) if rng.random() < 0.6 else pal["cab"] * 0.8
            _rrect(img, cx, cy, hl, 0.45 * hw, body, radius=0.4 * hw)
            _rrect(img, cx - 0.45 * hl, cy, 0.3 * hl, 0.35 * hw, np.array([70, 60, 55]))
            helmet = np.array(rng.choice([(230, 230, 230), (200, 40, 40), (30, 30, 30), (240, 200, 40)]), np.float64)
        else:  # a thin light frame between two dark wheels, a rider without a helmet
            wheel = np.array([20, 20, 22])
            for x in (cx - 0.62 * hl, cx + 0.62 * hl):
                cv2.ellipse(img, (int(x), int(cy)), (max(1, int(0.36 * hl)), max(1, int(0.22 * hw))), 0, 0, 360,
                            _c(wheel), max(1, int(0.07 * s)), cv2.LINE_AA)
            cv2.line(img, (int(cx - 0.62 * hl), int(cy)), (int(cx + 0.62 * hl), int(cy)), _c(pal["cab"]),
                     max(1, int(0.07 * s)), cv2.LINE_AA)
            helmet = pal["hair"]
        # the rider: shoulders wider than the vehicle (the cue that tells two-wheelers from cars) and a head
        cv2.ellipse(img, (int(cx - 0.08 * hl), int(cy)), (max(1, int(0.2 * s)), max(1, int(0.32 * s))), 0, 0, 360,
                    _c(pal["shirt"]), -1, cv2.LINE_AA)
        cv2.circle(img, (int(cx + 0.02 * hl), int(cy)), max(1, int(0.15 * s)), _c(helmet), -1, cv2.LINE_AA)


def _paint_lights(img, cx, cy, L, Wd, s) -> None:
    """Night: headlight beams in front (additive, partly transparent) and red tail lights."""
    hl, hw = L / 2, Wd / 2
    beam = np.zeros(img.shape[:2], np.float32)
    tri = np.array([[cx + hl, cy - 0.6 * hw], [cx + hl, cy + 0.6 * hw], [cx + hl + 1.1 * L, cy + 1.4 * hw],
                    [cx + hl + 1.1 * L, cy - 1.4 * hw]], np.int32)
    cv2.fillConvexPoly(beam, tri, 1.0)
    beam = cv2.GaussianBlur(beam, (0, 0), max(1.0, 0.5 * s))
    beam *= np.clip(1 - (np.arange(img.shape[1]) - (cx + hl)) / (1.2 * L), 0, 1)[None, :]
    add = beam * 150
    outside = img[..., 3] < 128
    img[..., 0] += add * 1.0
    img[..., 1] += add * 0.95
    img[..., 2] += add * 0.7
    img[..., 3] = np.where(outside, np.maximum(img[..., 3], beam * 140), img[..., 3])
    for side in (-1, 1):
        cv2.circle(img, (int(cx + hl), int(cy + side * 0.6 * hw)), max(1, int(0.25 * s)), (255, 250, 220, 255), -1)
        cv2.circle(img, (int(cx - hl), int(cy + side * 0.6 * hw)), max(1, int(0.2 * s)), (230, 30, 30, 255), -1)


def _paint_person(img, cx, cy, Hh, Wd, pal, cat, pose, s) -> None:
    """An upright figure seen obliquely from above: shadow, legs, torso, arms, head."""
    top, bot = cy - Hh / 2, cy + Hh / 2
    hw = Wd / 2
    # shadow on the ground, to the lower right
    cv2.ellipse(img, (int(cx + 0.6 * hw), int(bot - 0.05 * Hh)), (max(1, int(1.1 * hw)), max(1, int(0.12 * Hh))), 0,
                0, 360, (0, 0, 0, 90), -1, cv2.LINE_AA)
    if cat == PEDESTRIAN:
        legs = pal["trousers"]
        step = (0.25 if pose == 0 else -0.25) * hw
        lt = max(1, int(0.35 * hw))
        hip = cy + 0.1 * Hh
        cv2.line(img, (int(cx - 0.3 * hw), int(hip)), (int(cx - 0.3 * hw + step), int(bot)), _c(legs), lt, cv2.LINE_AA)
        cv2.line(img, (int(cx + 0.3 * hw), int(hip)), (int(cx + 0.3 * hw - step), int(bot)), _c(legs), lt, cv2.LINE_AA)
        cv2.ellipse(img, (int(cx), int(cy - 0.1 * Hh)), (max(1, int(hw)), max(1, int(0.24 * Hh))), 0, 0, 360,
                    _c(pal["shirt"]), -1, cv2.LINE_AA)
        cv2.circle(img, (int(cx), int(top + 0.1 * Hh)), max(1, int(0.65 * hw)), _c(pal["skin"]), -1, cv2.LINE_AA)
        cv2.ellipse(img, (int(cx), int(top + 0.08 * Hh)), (max(1, int(0.65 * hw)), max(1, int(0.05 * Hh))), 0, 180,
                    360, _c(pal["hair"]), -1, cv2.LINE_AA)
    else:  # "people": sitting / squatting, compact, often with a bag or stool
        cv2.ellipse(img, (int(cx), int(bot - 0.2 * Hh)), (max(1, int(1.05 * hw)), max(1, int(0.2 * Hh))), 0, 0, 360,
                    _c(pal["trousers"]), -1, cv2.LINE_AA)
        cv2.ellipse(img, (int(cx), int(cy - 0.02 * Hh)), (max(1, int(0.9 * hw)), max(1, int(0.3 * Hh))), 0, 0, 360,
                    _c(pal["shirt"]), -1, cv2.LINE_AA)
        cv2.circle(img, (int(cx), int(top + 0.15 * Hh)), max(1, int(0.55 * hw)), _c(pal["hair"]), -1, cv2.LINE_AA)

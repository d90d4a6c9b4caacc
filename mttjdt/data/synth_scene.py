"""Drawing for the synthetic UAV benchmark: the textured ground of a city block grid (object sprites:
:mod:`mttjdt.data.synth_sprites`).

Everything here is deterministic given a ``numpy.random.Generator``. The ground is drawn in *world* coordinates, in
world pixels (``ppm`` world pixels per metre), with roads axis-aligned; the camera (``mttjdt.data.synth``) sees it
rotated, zoomed and panned.

Shape legend: Hw, Ww = world size (px).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from mttjdt.data.synth_sprites import CLOTHES

__all__ = ["Road", "Block", "Scene", "build_scene", "value_noise"]

_ROOF_COLOURS = np.array([
    (150, 150, 148), (120, 118, 112), (170, 95, 70), (140, 70, 55), (95, 115, 135), (185, 180, 170),
    (105, 100, 92), (200, 198, 190), (80, 110, 95),
], np.float64)


def value_noise(rng: np.random.Generator, height: int, width: int, cells: tuple[int, ...],
                weights: tuple[float, ...]) -> np.ndarray:
    """Multi-octave value noise ``(height, width)`` float32 in about [0, 1]: one bicubic-upsampled random grid per
    cell size (px), summed with ``weights``."""
    out = np.zeros((height, width), np.float32)
    for cell, wgt in zip(cells, weights):
        gh, gw = max(2, height // cell + 2), max(2, width // cell + 2)
        grid = rng.random((gh, gw)).astype(np.float32)
        up = cv2.resize(grid, (gw * cell, gh * cell), interpolation=cv2.INTER_CUBIC)
        out += wgt * up[:height, :width]
    return out / float(sum(weights))


@dataclass(frozen=True)
class Road:
    """An axis-aligned road: ``axis`` 0 runs along x (centre line at y = ``centre``), 1 along y (x = ``centre``)."""

    axis: int
    centre: float  # world px
    lanes_per_direction: int
    lane_width: float  # world px
    sidewalk: float  # world px

    @property
    def half_width(self) -> float:
        return self.lanes_per_direction * self.lane_width


@dataclass(frozen=True)
class Block:
    """A city block between roads (world px, x0 < x1, y0 < y1) and what fills it."""

    x0: float
    y0: float
    x1: float
    y1: float
    kind: str  # "buildings", "parking", "park", "plaza"


@dataclass
class Scene:
    """The static world of one sequence."""

    ground: np.ndarray  # (Hw, Ww, 3) uint8 RGB, lit
    occluder: np.ndarray  # (Hw, Ww, 4) uint8 RGBA, lit: tree canopies and shelters drawn over the objects
    blocked: np.ndarray  # (Hw // 4, Ww // 4) bool: buildings and ignored regions (people may not walk there)
    road_mask: np.ndarray  # (Hw // 4, Ww // 4) bool: carriageway
    roads: list[Road]
    blocks: list[Block]
    ignored_xyxy: np.ndarray  # (K, 4) world px: ignored regions (dense unannotated crowds / parked rows)
    parking_slots: np.ndarray  # (P, 3) world px + heading (rad): free parking stalls for annotated vehicles
    sidewalk_points: np.ndarray  # (S, 2) world px: where people may be placed
    ppm: float  # world px per metre


def build_scene(
    rng: np.random.Generator,
    world_w: int,
    world_h: int,
    ppm: float,
    light_rgb: np.ndarray,
    night: bool,
    num_ignored: int,
    crowd_people: int,
    block_kinds: tuple[str, ...],
    block_weights: tuple[float, ...],
    tree_density: float,
    road_spacing_m: tuple[float, float] = (38.0, 75.0),
    lanes_per_direction: tuple[int, ...] = (1, 1, 2, 2, 3),
    lane_width_m: float = 3.3,
    sidewalk_m: tuple[float, float] = (2.0, 4.0),
    street_tree_share: float = 0.55,
    street_tree_spacing_m: tuple[float, float] = (7.0, 16.0),
) -> Scene:
    """Draw the ground, the occluder layer and the masks of one world.

    ``light_rgb`` (3,) are the sequence's light gains (day ~1, night ~0.3); at ``night`` street lamps add pools of
    light. ``num_ignored`` blocks get an ignored region with a dense crowd of ``crowd_people`` unannotated figures
    (or rows of parked scooters). ``tree_density`` = expected trees per 100 m^2 of park. Roads: the gap between
    neighbouring parallel roads is drawn from ``road_spacing_m``, lanes per direction from ``lanes_per_direction``,
    sidewalk width from ``sidewalk_m``. A road is lined with street trees with probability ``street_tree_share``,
    spaced ``street_tree_spacing_m`` apart.
    """
    W, H = int(world_w), int(world_h)
    m = ppm  # px per metre
    # --- base terrain: grass / dry grass / soil from noise ------------------------------------------------------
    n1 = value_noise(rng, H, W, (max(8, int(40 * m)), max(4, int(8 * m)), 3), (0.6, 0.3, 0.1))
    n2 = value_noise(rng, H, W, (max(4, int(4 * m)), 2), (0.7, 0.3))
    grass = np.array([78, 110, 52], np.float32)
    dry = np.array([140, 135, 85], np.float32)
    soil = np.array([125, 100, 75], np.float32)
    t1 = np.clip((n1 - 0.35) * 3, 0, 1)[..., None]
    t2 = np.clip((n1 - 0.65) * 4, 0, 1)[..., None]
    ground = grass * (1 - t1) + dry * t1
    ground = ground * (1 - t2) + soil * t2
    ground *= (0.85 + 0.3 * n2)[..., None]  # (H, W, 3) fine texture
    ground = ground.astype(np.float32)

    blocked = np.zeros((H, W), np.uint8)
    road_mask = np.zeros((H, W), np.uint8)
    occ = np.zeros((H, W, 4), np.float32)
    # --- road grid ------------------------------------------------------------------------------------------------
    roads: list[Road] = []
    for axis, extent in ((0, H), (1, W)):
        pos = float(rng.uniform(-20, 20) * m)
        while pos < extent + 60 * m:
            lanes = int(rng.choice(np.asarray(lanes_per_direction)))
            road = Road(axis, pos, lanes, lane_width_m * m, float(rng.uniform(*sidewalk_m)) * m)
            if pos > -road.half_width:
                roads.append(road)
            pos += float(rng.uniform(*road_spacing_m) * m) + 2 * road.half_width
    asphalt_noise = value_noise(rng, H, W, (max(3, int(2 * m)), 2), (0.5, 0.5))
    asphalt = np.array([88, 88, 92], np.float32)
    pavement = np.array([168, 165, 158], np.float32)
    for r in roads:  # sidewalks first, then carriageways over them
        hw, sw = r.half_width, r.sidewalk
        _fill_band(ground, r, hw + sw, pavement * rng.uniform(0.9, 1.05))
    for r in roads:
        _fill_band(road_mask, r, r.half_width, 1)
    rm = road_mask.astype(bool)
    ground[rm] = asphalt * (0.8 + 0.35 * asphalt_noise[rm])[:, None]
    _draw_markings(ground, roads, m, W, H, rng)

    # --- blocks between roads ---------------------------------------------------------------------------------------
    xs = sorted(r.centre for r in roads if r.axis == 1)
    ys = sorted(r.centre for r in roads if r.axis == 0)
    half = {(r.axis, r.centre): r.half_width + r.sidewalk for r in roads}
    xb = [-1e9] + xs + [1e9]
    yb = [-1e9] + ys + [1e9]
    blocks: list[Block] = []
    kinds = np.asarray(block_kinds)
    kw = np.asarray(block_weights, np.float64)
    for i in range(len(xb) - 1):
        for j in range(len(yb) - 1):
            x0 = max(0.0, xb[i] + half.get((1, xb[i]), 0.0))
            x1 = min(float(W), xb[i + 1] - half.get((1, xb[i + 1]), 0.0))
            y0 = max(0.0, yb[j] + half.get((0, yb[j]), 0.0))
            y1 = min(float(H), yb[j + 1] - half.get((0, yb[j + 1]), 0.0))
            if x1 - x0 < 4 * m or y1 - y0 < 4 * m:
                continue
            blocks.append(Block(x0, y0, x1, y1, str(rng.choice(kinds, p=kw / kw.sum()))))
    # ignored regions: inside plazas / parkings, preferably
    cand = [b for b in blocks if b.kind in ("plaza", "parking")] or blocks
    ignored = []
    for b in [cand[k] for k in rng.permutation(len(cand))[:num_ignored]]:
        ww = min(b.x1 - b.x0, rng.uniform(12, 30) * m)
        hh = min(b.y1 - b.y0, rng.uniform(10, 22) * m)
        x0 = rng.uniform(b.x0, b.x1 - ww)
        y0 = rng.uniform(b.y0, b.y1 - hh)
        ignored.append((x0, y0, x0 + ww, y0 + hh))
    ignored_xyxy = np.asarray(ignored, np.float64).reshape(-1, 4)  # (K, 4)

    slots: list[tuple[float, float, float]] = []
    sidewalk_pts: list[tuple[float, float]] = []
    tile = value_noise(rng, H, W, (max(2, int(1.5 * m)),), (1.0,))
    for b in blocks:
        sl = (slice(int(b.y0), int(math.ceil(b.y1))), slice(int(b.x0), int(math.ceil(b.x1))))
        if b.kind == "buildings":
            _draw_buildings(ground, blocked, occ, b, m, rng)
        elif b.kind == "parking":
            ground[sl] = asphalt * (0.85 + 0.3 * asphalt_noise[sl])[..., None]
            slots += _draw_parking(ground, b, m, rng)
        elif b.kind == "plaza":
            col = np.array(rng.choice([(180, 170, 150), (160, 150, 140), (190, 185, 175), (150, 120, 100)]),
                           np.float32)
            grid = ((np.indices(tile[sl].shape).sum(0) // max(2, int(1.2 * m))) % 2) * 0.06
            ground[sl] = col * (0.9 + 0.15 * tile[sl] - grid)[..., None]
            for _ in range(int((b.x1 - b.x0) * (b.y1 - b.y0) / (m * m) / 40)):
                sidewalk_pts.append((rng.uniform(b.x0, b.x1), rng.uniform(b.y0, b.y1)))
            _draw_trees(ground, occ, b, m, rng, tree_density * 0.3, shelter=True)
        else:  # park
            _draw_paths(ground, b, m, rng, pavement)
            _draw_trees(ground, occ, b, m, rng, tree_density)
    # street trees along some sidewalks overhang the road edge: the main occluders of traffic
    for r in roads:
        if rng.random() < street_tree_share:
            _street_trees(occ, ground, r, m, rng, W, H, street_tree_spacing_m)
        for along in np.arange(0, W if r.axis == 0 else H, 6 * m):
            for side in (-1, 1):
                off = r.centre + side * (r.half_width + 0.5 * r.sidewalk)
                p = (along + rng.uniform(0, 6 * m), off) if r.axis == 0 else (off, along + rng.uniform(0, 6 * m))
                if 0 <= p[0] < W and 0 <= p[1] < H:
                    sidewalk_pts.append(p)
    _draw_clutter(ground, blocks, m, rng)

    # ignored regions: dense crowd (or scooter rows) baked into the ground; blocked for annotated walkers
    for (x0, y0, x1, y1) in ignored_xyxy:
        _draw_crowd(ground, (x0, y0, x1, y1), m, rng, crowd_people)
        blocked[int(y0):int(math.ceil(y1)), int(x0):int(math.ceil(x1))] = 1
    # drop parking slots and sidewalk points that fall into ignored regions or buildings
    slots_arr = np.asarray(slots, np.float64).reshape(-1, 3)  # (P, 3)
    pts = np.asarray(sidewalk_pts, np.float64).reshape(-1, 2)  # (S, 2)
    slots_arr = slots_arr[~_in_boxes(slots_arr[:, :2], ignored_xyxy, pad=3 * m)]
    pts = pts[~_in_boxes(pts, ignored_xyxy, pad=2 * m)]
    if len(pts):
        pi = np.clip(pts.astype(np.int64), 0, [W - 1, H - 1])
        pts = pts[blocked[pi[:, 1], pi[:, 0]] == 0]

    if night:
        lamp_light = _street_lamps(roads, m, rng, W, H)
        ground = ground * light_rgb[None, None, :] * (1 + lamp_light[..., None])
        occ[..., :3] *= light_rgb[None, None, :] * (1 + 0.5 * lamp_light[..., None])
    else:
        ground = ground * light_rgb[None, None, :]
        occ[..., :3] *= light_rgb[None, None, :]
    return Scene(
        ground=np.clip(ground, 0, 255).astype(np.uint8),
        occluder=np.clip(occ, 0, 255).astype(np.uint8),
        blocked=blocked[::4, ::4].astype(bool),
        road_mask=road_mask[::4, ::4].astype(bool),
        roads=roads,
        blocks=blocks,
        ignored_xyxy=ignored_xyxy,
        parking_slots=slots_arr,
        sidewalk_points=pts,
        ppm=float(ppm),
    )


def _in_boxes(pts: np.ndarray, boxes: np.ndarray, pad: float) -> np.ndarray:
    if len(boxes) == 0 or len(pts) == 0:
        return np.zeros(len(pts), bool)
    inside = ((pts[:, None, 0] > boxes[None, :, 0] - pad) & (pts[:, None, 0] < boxes[None, :, 2] + pad)
              & (pts[:, None, 1] > boxes[None, :, 1] - pad) & (pts[:, None, 1] < boxes[None, :, 3] + pad))
    return inside.any(axis=1)


def _fill_band(img: np.ndarray, r: Road, half: float, value) -> None:
    a, b = int(round(r.centre - half)), int(round(r.centre + half))
    a = max(a, 0)
    if r.axis == 0:
        img[a:max(a, b)] = value
    else:
        img[:, a:max(a, b)] = value


def _draw_markings(ground, roads, m, W, H, rng) -> None:
    white = (225, 225, 215)
    thick = max(1, int(round(0.15 * m)))
    dash, gap = 3 * m, 6 * m
    for r in roads:
        length = W if r.axis == 0 else H
        lines = [(r.centre, "solid" if r.lanes_per_direction > 1 else "dash")]
        for k in range(1, r.lanes_per_direction):
            lines += [(r.centre + k * r.lane_width, "dash"), (r.centre - k * r.lane_width, "dash")]
        for off, style in lines:
            if style == "solid":
                p0, p1 = ((0, off), (length, off)) if r.axis == 0 else ((off, 0), (off, length))
                cv2.line(ground, _pt(p0), _pt(p1), (230, 200, 60), thick, cv2.LINE_AA)
                continue
            s = rng.uniform(0, gap)
            while s < length:
                p0, p1 = ((s, off), (s + dash, off)) if r.axis == 0 else ((off, s), (off, s + dash))
                cv2.line(ground, _pt(p0), _pt(p1), white, thick, cv2.LINE_AA)
                s += dash + gap
        # zebra crossings at a few spots
        for _ in range(int(length / (60 * m)) + 1):
            s = rng.uniform(0, length)
            for k in range(int(2 * r.half_width / (0.9 * m))):
                o = r.centre - r.half_width + (k + 0.5) * 0.9 * m
                if r.axis == 0:
                    cv2.rectangle(ground, _pt((s, o - 0.2 * m)), _pt((s + 3 * m, o + 0.2 * m)), white, -1)
                else:
                    cv2.rectangle(ground, _pt((o - 0.2 * m, s)), _pt((o + 0.2 * m, s + 3 * m)), white, -1)


def _pt(p) -> tuple[int, int]:
    return int(round(p[0])), int(round(p[1]))


def _draw_buildings(ground, blocked, occ, b: Block, m, rng) -> None:
    """One to four buildings per block: roof colour and texture, parapet, rooftop units, a cast shadow."""
    n = int(rng.integers(2, 7))
    split_x = rng.random() < 0.5
    edges = np.sort(rng.uniform(0, 1, n - 1)) if n > 1 else np.zeros(0)
    cuts = np.concatenate([[0.0], edges, [1.0]])
    for k in range(n):
        if split_x:
            x0 = b.x0 + cuts[k] * (b.x1 - b.x0) + 0.6 * m
            x1 = b.x0 + cuts[k + 1] * (b.x1 - b.x0) - 0.6 * m
            y0, y1 = b.y0 + rng.uniform(0.5, 4) * m, b.y1 - rng.uniform(0.5, 4) * m
        else:
            y0 = b.y0 + cuts[k] * (b.y1 - b.y0) + 0.6 * m
            y1 = b.y0 + cuts[k + 1] * (b.y1 - b.y0) - 0.6 * m
            x0, x1 = b.x0 + rng.uniform(0.5, 4) * m, b.x1 - rng.uniform(0.5, 4) * m
        if x1 - x0 < 3 * m or y1 - y0 < 3 * m:
            continue
        sh = rng.uniform(1.5, 5) * m  # shadow offset (sun from the upper left)
        sl_sh = (slice(int(y0 + sh), int(y1 + sh)), slice(int(x0 + sh), int(x1 + sh)))
        ground[sl_sh] *= 0.55
        roof = _ROOF_COLOURS[rng.integers(len(_ROOF_COLOURS))].astype(np.float32) * rng.uniform(0.85, 1.1)
        sl = (slice(int(y0), int(y1)), slice(int(x0), int(x1)))
        hh, ww = ground[sl].shape[:2]
        tex = value_noise(rng, hh, ww, (max(2, int(2 * m)), 2), (0.6, 0.4))
        ground[sl] = roof * (0.85 + 0.25 * tex)[..., None]
        if rng.random() < 0.5:  # pitched roof: one half darker
            if ww > hh:
                ground[int(y0):int((y0 + y1) / 2), int(x0):int(x1)] *= 0.82
            else:
                ground[int(y0):int(y1), int(x0):int((x0 + x1) / 2)] *= 0.82
        else:  # flat roof: parapet and rooftop units (small light boxes, the detector's distractors)
            cv2.rectangle(ground, _pt((x0, y0)), _pt((x1, y1)), tuple(float(c) for c in roof * 0.6),
                          max(1, int(0.4 * m)))
            for _ in range(int(rng.integers(0, 6))):
                ux, uy = rng.uniform(x0 + m, max(x0 + m, x1 - 3 * m)), rng.uniform(y0 + m, max(y0 + m, y1 - 3 * m))
                uw, uh = rng.uniform(1, 3) * m, rng.uniform(1, 2.5) * m
                cv2.rectangle(ground, _pt((ux, uy)), _pt((ux + uw, uy + uh)), (190, 192, 195), -1)
                cv2.rectangle(ground, _pt((ux + uw, uy + 0.3 * m)), _pt((ux + uw + 0.5 * m, uy + uh + 0.5 * m)),
                              (60, 60, 60), -1)
        blocked[sl] = 1


def _draw_parking(ground, b: Block, m, rng) -> list[tuple[float, float, float]]:
    """Stall lines in rows; returns the stall centres (x, y, heading)."""
    slots = []
    stall_w, stall_l, aisle = 2.6 * m, 5.2 * m, 6.5 * m
    horizontal_rows = rng.random() < 0.5
    line = (215, 215, 205)
    t = max(1, int(0.12 * m))
    if horizontal_rows:  # cars point along y, rows along x
        y = b.y0 + 0.5 * m
        while y + stall_l <= b.y1:
            x = b.x0 + 0.5 * m
            while x + stall_w <= b.x1:
                cv2.line(ground, _pt((x, y)), _pt((x, y + stall_l)), line, t)
                slots.append((x + stall_w / 2, y + stall_l / 2, math.pi / 2 * rng.choice([1, -1])))
                x += stall_w
            y += stall_l + (aisle if (len(slots) // 7) % 2 == 0 else 0.3 * m)
    else:
        x = b.x0 + 0.5 * m
        while x + stall_l <= b.x1:
            y = b.y0 + 0.5 * m
            while y + stall_w <= b.y1:
                cv2.line(ground, _pt((x, y)), _pt((x + stall_l, y)), line, t)
                slots.append((x + stall_l / 2, y + stall_w / 2, float(rng.choice([0.0, math.pi]))))
                y += stall_w
            x += stall_l + aisle
    return slots


def _draw_paths(ground, b: Block, m, rng, pavement) -> None:
    for _ in range(int(rng.integers(1, 3))):
        p0 = (rng.uniform(b.x0, b.x1), b.y0)
        p1 = (rng.uniform(b.x0, b.x1), b.y1)
        cv2.line(ground, _pt(p0), _pt(p1), tuple(float(c) for c in pavement * 0.95), max(1, int(2 * m)))


def _tree(occ, ground, c, radius, rng) -> None:
    """A canopy in the occluder layer (noisy green disc, darker rim) and its shadow on the ground."""
    x, y = c
    r = radius
    x0, y0 = int(x - r - 2), int(y - r - 2)
    x1, y1 = int(x + r + 3), int(y + r + 3)
    H, W = occ.shape[:2]
    if x1 <= 0 or y1 <= 0 or x0 >= W or y0 >= H:
        return
    xa, ya = max(x0, 0), max(y0, 0)
    xb, yb = min(x1, W), min(y1, H)
    yy, xx = np.mgrid[ya:yb, xa:xb].astype(np.float32)
    ang = np.arctan2(yy - y, xx - x)
    wobble = 1 + 0.12 * np.sin(5 * ang + rng.uniform(0, 6)) + 0.07 * np.sin(9 * ang + rng.uniform(0, 6))
    d = np.hypot(xx - x, yy - y) / (r * wobble)
    inside = d < 1
    if not inside.any():
        return
    leaf = np.array(rng.choice([(55, 95, 40), (40, 80, 35), (70, 110, 50), (85, 105, 45)]), np.float32)
    tex = rng.random(d.shape).astype(np.float32)
    tex = cv2.GaussianBlur(tex, (0, 0), max(0.6, r / 8))
    shade = (1.15 - 0.45 * d) * (0.75 + 0.5 * tex)
    col = leaf[None, None, :] * shade[..., None]
    sub = occ[ya:yb, xa:xb]
    alpha = np.clip((1 - d) * 6, 0, 1) * 255
    upd = alpha > sub[..., 3]
    sub[..., :3][upd] = col[upd]
    sub[..., 3][upd] = alpha[upd]
    # shadow towards the lower right
    sx, sy = int(0.5 * r), int(0.5 * r)
    gsub = ground[min(H, ya + sy):min(H, yb + sy), min(W, xa + sx):min(W, xb + sx)]
    msk = inside[: gsub.shape[0], : gsub.shape[1]]
    gsub[msk] *= 0.62


def _draw_trees(ground, occ, b: Block, m, rng, density, shelter: bool = False) -> None:
    area = (b.x1 - b.x0) * (b.y1 - b.y0) / (m * m)
    for _ in range(int(rng.poisson(density * area / 100))):
        _tree(occ, ground, (rng.uniform(b.x0, b.x1), rng.uniform(b.y0, b.y1)), rng.uniform(2.0, 4.5) * m, rng)
    if shelter and rng.random() < 0.6:  # a roofed shelter / market canopy: a rectangular occluder
        w, h = rng.uniform(4, 10) * m, rng.uniform(3, 6) * m
        x, y = rng.uniform(b.x0, max(b.x0, b.x1 - w)), rng.uniform(b.y0, max(b.y0, b.y1 - h))
        col = rng.choice([(200, 60, 50), (60, 110, 170), (220, 220, 210), (90, 140, 90)])
        cv2.rectangle(occ, _pt((x, y)), _pt((x + w, y + h)), (float(col[0]), float(col[1]), float(col[2]), 255.0),
                      -1)
        cv2.rectangle(occ, _pt((x, y)), _pt((x + w, y + h)), (40.0, 40.0, 40.0, 255.0), max(1, int(0.2 * m)))


def _street_trees(occ, ground, r: Road, m, rng, W, H, spacing_m: tuple[float, float] = (7.0, 16.0)) -> None:
    length = W if r.axis == 0 else H
    side = rng.choice([-1, 1])
    s = rng.uniform(0, 10 * m)
    while s < length:
        off = r.centre + side * (r.half_width + rng.uniform(-0.5, 1.0) * r.sidewalk)
        c = (s, off) if r.axis == 0 else (off, s)
        _tree(occ, ground, c, rng.uniform(2.2, 4.0) * m, rng)
        s += rng.uniform(*spacing_m) * m


def _draw_clutter(ground, blocks, m, rng) -> None:
    """Small static things on the ground (bins, boxes, manholes, kiosks): texture and false-positive bait."""
    for b in blocks:
        if b.kind == "buildings":
            continue
        area = (b.x1 - b.x0) * (b.y1 - b.y0) / (m * m)
        for _ in range(int(rng.poisson(area / 120))):
            x, y = rng.uniform(b.x0, b.x1), rng.uniform(b.y0, b.y1)
            w, h = rng.uniform(0.5, 2.5) * m, rng.uniform(0.5, 2.0) * m
            col = CLOTHES[rng.integers(len(CLOTHES))] * rng.uniform(0.6, 1.0)
            if rng.random() < 0.5:
                cv2.rectangle(ground, _pt((x, y)), _pt((x + w, y + h)), tuple(float(c) for c in col), -1)
            else:
                cv2.circle(ground, _pt((x, y)), max(1, int(w / 2)), tuple(float(c) for c in col * 0.7), -1,
                           cv2.LINE_AA)


def _draw_crowd(ground, box, m, rng, n) -> None:
    """A dense unannotated crowd of tiny figures (or rows of scooters) inside an ignored region."""
    x0, y0, x1, y1 = box
    if rng.random() < 0.65:
        for _ in range(int(n)):
            x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
            c = CLOTHES[rng.integers(len(CLOTHES))]
            h = rng.uniform(1.0, 1.6) * m
            cv2.ellipse(ground, _pt((x, y)), (max(1, int(0.25 * m)), max(1, int(h / 2))), 0, 0, 360,
                        tuple(float(v) for v in c), -1, cv2.LINE_AA)
            cv2.circle(ground, _pt((x, y - h / 2)), max(1, int(0.18 * m)), (30, 25, 20), -1, cv2.LINE_AA)
    else:
        y = y0 + m
        while y < y1 - m:
            x = x0 + 0.5 * m
            while x < x1 - 0.5 * m:
                c = CLOTHES[rng.integers(len(CLOTHES))] * 0.6
                cv2.rectangle(ground, _pt((x, y)), _pt((x + 0.6 * m, y + 1.8 * m)), tuple(float(v) for v in c), -1)
                x += rng.uniform(0.7, 1.1) * m
            y += 2.4 * m


def _street_lamps(roads, m, rng, W, H) -> np.ndarray:
    """A light map (Hw, Ww) float32 >= 0 of street-lamp pools along the roads, for night scenes."""
    small = np.zeros((H // 4 + 1, W // 4 + 1), np.float32)
    for r in roads:
        length = W if r.axis == 0 else H
        s = rng.uniform(0, 25 * m)
        side = 1
        while s < length:
            off = r.centre + side * (r.half_width + 0.3 * r.sidewalk)
            c = (s, off) if r.axis == 0 else (off, s)
            cv2.circle(small, _pt((c[0] / 4, c[1] / 4)), max(1, int(5 * m / 4)), 1.0, -1)
            s += rng.uniform(18, 30) * m
            side = -side
    small = cv2.GaussianBlur(small, (0, 0), max(1.0, 3 * m / 4))
    big = cv2.resize(small, (W, H), interpolation=cv2.INTER_LINEAR)
    return 2.2 * big / max(1e-6, float(big.max()))

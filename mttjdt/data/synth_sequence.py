"""One synthetic sequence: the world (scene, objects, camera), its simulation frame by frame, rendering and annotation.

Everything is drawn from ``numpy.random.Generator`` streams seeded by ``(seed, split name, sequence index, stream)``
(:func:`_seq_rng`), so a sequence is a pure function of its config, seed and index. Settings:
:class:`mttjdt.data.synth_config.SynthConfig`; splits: :mod:`mttjdt.data.synth`.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mttjdt.data.camera_motion import compose_world_to_image, simulate_camera_motion
from mttjdt.data.synth_config import SynthConfig


@dataclass
class _Objects:
    """World state of all objects of a sequence (struct of arrays). N objects."""

    ids: np.ndarray  # (N,) int64
    cats: np.ndarray  # (N,) int64 1..10
    pos: np.ndarray  # (N, 2) world px
    heading: np.ndarray  # (N,) rad, world frame
    speed: np.ndarray  # (N,) px/frame (current)
    desired: np.ndarray  # (N,) px/frame (cruise)
    mode: np.ndarray  # (N,) int8: 0 parked/static, 1 on road, 2 walking
    road_axis: np.ndarray  # (N,) int8 road family (0 along x, 1 along y) for mode 1
    lane_off: np.ndarray  # (N,) float: lane offset (px) from the road centre, signed
    road_centre: np.ndarray  # (N,) float: centre coordinate of the current road
    target_heading: np.ndarray  # (N,) rad: heading aimed at (turns)
    alive: np.ndarray  # (N,) bool
    wait: np.ndarray  # (N,) int64: frames blocked (> 0), or frames left of pushing through (< 0)
    sprite: list  # N Sprite objects


def _concat(a: _Objects, b: _Objects) -> _Objects:
    kw = {f.name: (getattr(a, f.name) + getattr(b, f.name) if f.name == "sprite"
                   else np.concatenate([getattr(a, f.name), getattr(b, f.name)]))
          for f in dataclasses.fields(_Objects)}
    return _Objects(**kw)


_MODE_STATIC, _MODE_ROAD, _MODE_WALK = 0, 1, 2
#: ``density_match``: cameras (spread over the sequence) the objects in view are counted through, the relative miss
#: of the target that is accepted, and the most rounds of culling / spawning.
_DENSITY_VIEWS, _DENSITY_TOLERANCE, _DENSITY_ROUNDS = 5, 0.03, 4
_ON_ROAD = {3, 4, 5, 6, 7, 8, 9, 10}


def _seq_rng(seed: int, split_name: str, index: int, stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(split_name.encode()), index, stream]))


def _light(cfg: SynthConfig, rng: np.random.Generator) -> tuple[str, np.ndarray, float]:
    w = np.asarray(cfg.light_weights, np.float64)
    k = int(rng.choice(3, p=w / w.sum()))
    gains = (cfg.light_gain_day, cfg.light_gain_dusk, cfg.light_gain_night)[k]
    gain = np.asarray(gains, np.float64) * rng.uniform(*cfg.exposure_range)
    return ("day", "dusk", "night")[k], gain, cfg.noise_sd[k]


class _Sequence:
    """Simulates and renders one sequence."""

    def __init__(self, cfg: SynthConfig, seed: int, index: int, density: float):
        from mttjdt.data.synth_scene import build_scene

        self.cfg = cfg
        self.index = index
        W, H = cfg.width, cfg.height
        rng_cam = _seq_rng(seed, cfg.split_name, index, 0)
        rng_scene = _seq_rng(seed, cfg.split_name, index, 1)
        self.rng = _seq_rng(seed, cfg.split_name, index, 2)  # objects and per-frame randomness
        self.light_name, self.light, self.noise_sd = _light(cfg, rng_scene)
        self.ppm = float(rng_scene.uniform(*cfg.pixels_per_metre)) * W / 960.0
        motion, self.regime = simulate_camera_motion(cfg.num_frames, W, H, rng_cam, cfg.camera)
        self.motion = motion  # (T, 2, 3) frame-to-frame
        # Initial world->image: rotation theta (roads at an angle), scale normalised so the geometric-mean zoom is 1.
        theta = float(rng_cam.uniform(-math.pi, math.pi))
        rel = compose_world_to_image(motion, np.array([[1.0, 0, 0], [0, 1.0, 0]]))  # (T, 2, 3)
        log_s = np.log(np.sqrt(np.abs(np.linalg.det(rel[:, :, :2]))))  # (T,)
        s0 = float(np.exp(-log_s.mean()))
        rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
        init = np.zeros((2, 3))
        init[:, :2] = s0 * rot
        cams = compose_world_to_image(motion, init)  # (T, 2, 3) world -> image, world origin arbitrary
        # World extent: every frame's view corners mapped back to the world, plus a margin.
        corners = np.array([[0, 0], [W, 0], [W, H], [0, H]], np.float64)  # (4, 2)
        pts = []
        for M in cams:
            A, t = M[:, :2], M[:, 2]
            pts.append((corners - t) @ np.linalg.inv(A).T)  # (4, 2)
        pts = np.concatenate(pts)  # (4T, 2)
        margin = cfg.world_margin_m * self.ppm
        lo = pts.min(0) - margin
        hi = pts.max(0) + margin
        self.world_w, self.world_h = int(math.ceil(hi[0] - lo[0])), int(math.ceil(hi[1] - lo[1]))
        shift = np.array([[1.0, 0, lo[0]], [0, 1.0, lo[1]], [0, 0, 1]])  # world' = world - lo
        self.cams = np.stack([np.vstack([M, [0, 0, 1]]) @ shift for M in cams])[:, :2]  # (T, 2, 3)
        view_area = float(np.mean([W * H / abs(np.linalg.det(M[:, :2])) for M in self.cams]))
        self.scene = build_scene(
            rng_scene, self.world_w, self.world_h, self.ppm, self.light, self.light_name == "night",
            num_ignored=int(rng_scene.integers(cfg.ignored_regions[0], cfg.ignored_regions[1] + 1)),
            crowd_people=int(rng_scene.integers(*cfg.crowd_figures)),
            block_kinds=cfg.block_kinds, block_weights=cfg.block_weights, tree_density=cfg.tree_density,
            road_spacing_m=cfg.road_spacing_m, lanes_per_direction=cfg.lanes_per_direction,
            lane_width_m=cfg.lane_width_m, sidewalk_m=cfg.sidewalk_m, street_tree_share=cfg.street_tree_share,
            street_tree_spacing_m=cfg.street_tree_spacing_m,
        )
        self.density = density
        n_world = int(round(density * cfg.population_margin * self.world_w * self.world_h / view_area))
        self.next_id = len(self.scene.ignored_xyxy)  # ignored regions take ids 0..K-1
        self.obj = self._spawn(max(1, n_world))
        # objects cluster on roads and sidewalks, so the view may see fewer than the target: top up once
        in_view = self._count_in_view(0)
        if in_view < 0.9 * density:
            extra = int(round(len(self.obj.ids) * (density / max(in_view, 1.0) - 1)))
            self.obj = _concat(self.obj, self._spawn(min(extra, 3 * len(self.obj.ids) + 10)))
        if cfg.density_match:
            self._match_density(density)
        # the occluder layer, premultiplied (RGB * alpha) and as 255 - alpha, for fast uint8 compositing
        occ_alpha = self.scene.occluder[..., 3:4].astype(np.uint16)  # (Hw, Ww, 1)
        self.occ_premul = (self.scene.occluder[..., :3].astype(np.uint16) * occ_alpha // 255).astype(np.uint8)
        # ground RGB and 255 - occluder alpha packed in one 4-channel image: one warp per frame for both
        self.ground_inv = np.dstack([self.scene.ground, (255 - occ_alpha[..., 0]).astype(np.uint8)])  # (Hw, Ww, 4)
        # sensor noise: a small bank of frames, split into positive and negative parts for saturating uint8 adds
        noise = [self.rng.normal(0, self.noise_sd, (H, W, 3)).astype(np.float32) for _ in range(3)]
        self.noise_bank = [(np.clip(n, 0, 255).astype(np.uint8), np.clip(-n, 0, 255).astype(np.uint8)) for n in noise]

    # ---------------------------------------------------------------- population
    def _spawn(self, n: int) -> _Objects:
        cfg = self.cfg
        shares = np.asarray(cfg.class_shares, np.float64)
        cats = self.rng.choice(np.arange(1, 11), size=n, p=shares / shares.sum())
        cols = {k: [] for k in ("ids", "cats", "pos", "heading", "speed", "desired", "mode", "road_axis",
                                "lane_off", "road_centre", "target_heading", "sprite")}
        if not hasattr(self, "slots"):
            self.slots = self.scene.parking_slots.copy()
            self.slot_used = np.zeros(len(self.slots), bool)
        slots, slot_used = self.slots, self.slot_used
        for c in cats:
            st = self._new_object(int(c), slots, slot_used)
            if st is None:
                continue
            for k, v in st.items():
                cols[k].append(v)
        return _Objects(
            ids=np.asarray(cols["ids"], np.int64), cats=np.asarray(cols["cats"], np.int64),
            pos=np.asarray(cols["pos"], np.float64).reshape(-1, 2), heading=np.asarray(cols["heading"], np.float64),
            speed=np.asarray(cols["speed"], np.float64), desired=np.asarray(cols["desired"], np.float64),
            mode=np.asarray(cols["mode"], np.int8), road_axis=np.asarray(cols["road_axis"], np.int8),
            lane_off=np.asarray(cols["lane_off"], np.float64), road_centre=np.asarray(cols["road_centre"], np.float64),
            target_heading=np.asarray(cols["target_heading"], np.float64),
            alive=np.ones(len(cols["ids"]), bool), wait=np.zeros(len(cols["ids"]), np.int64), sprite=cols["sprite"],
        )

    def _new_object(self, c: int, slots, slot_used, moving: bool | None = None):
        """State of a new object of category ``c`` (moving or parked as drawn, or as ``moving`` says); ``None``
        when there is nowhere to put it."""
        from mttjdt.data.synth_sprites import render_sprite

        cfg, rng, sc = self.cfg, self.rng, self.scene
        i = c - 1
        parked = rng.random() < cfg.parked_share[i] if moving is None else not moving
        mps = rng.uniform(cfg.speed_min_mps[i], cfg.speed_max_mps[i])
        v = mps * self.ppm / cfg.fps
        mode, axis, lane_off, centre = _MODE_WALK, 0, 0.0, 0.0
        if c in _ON_ROAD and not parked:
            if not sc.roads:
                return None
            r = sc.roads[int(rng.integers(len(sc.roads)))]
            k = int(rng.integers(r.lanes_per_direction))
            direction = 1 if rng.random() < 0.5 else -1
            small = c in (3, 10)  # two-wheelers keep to the kerb side, where cars pass them
            off = (r.half_width - 0.15 * r.lane_width) if small else (k + 0.5) * r.lane_width
            length = self.world_w if r.axis == 0 else self.world_h
            along = rng.uniform(0, length)
            if r.axis == 0:
                heading = 0.0 if direction > 0 else math.pi
                pos = (along, r.centre + direction * off)  # right-hand traffic: +x drives at +y
            else:
                heading = math.pi / 2 if direction > 0 else -math.pi / 2
                pos = (r.centre - direction * off, along)
            mode, axis, lane_off, centre = _MODE_ROAD, r.axis, direction * off, r.centre
            speed = v
        elif c in _ON_ROAD:  # parked: a free stall, else the kerb; scooters and bikes on the sidewalk
            free = np.flatnonzero(~slot_used)
            if c in (4, 5, 6, 7, 8) and len(free) and rng.random() < 0.8:
                j = int(free[rng.integers(len(free))])
                slot_used[j] = True
                pos, heading = tuple(slots[j, :2]), float(slots[j, 2])
            elif c in (3, 10) and len(sc.sidewalk_points):
                pos = tuple(sc.sidewalk_points[rng.integers(len(sc.sidewalk_points))])
                heading = float(rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2]) + rng.normal(0, 0.15))
            elif sc.roads:
                r = sc.roads[int(rng.integers(len(sc.roads)))]
                side = 1 if rng.random() < 0.5 else -1
                length = self.world_w if r.axis == 0 else self.world_h
                along = rng.uniform(0, length)
                off = r.half_width + 0.3 * r.lane_width  # half on the kerb, clear of the traffic lanes
                pos = (along, r.centre + side * off) if r.axis == 0 else (r.centre + side * off, along)
                heading = (0.0 if side > 0 else math.pi) if r.axis == 0 else (math.pi / 2 if side < 0 else -math.pi / 2)
            else:
                return None
            mode, speed, v = _MODE_STATIC, 0.0, 0.0
        else:  # people
            if not len(sc.sidewalk_points):
                return None
            base = sc.sidewalk_points[rng.integers(len(sc.sidewalk_points))]
            pos = tuple(base + rng.normal(0, 1.0 * self.ppm, 2))
            heading = float(rng.uniform(-math.pi, math.pi))
            if c == 2 or parked:
                mode, speed, v = _MODE_STATIC, 0.0, 0.0
            else:
                speed = v
        jit = float(np.clip(rng.normal(1.0, cfg.size_jitter), 0.7, 1.3))
        sprite = render_sprite(c, rng, self.ppm, cfg.size_along_m[i] * jit, cfg.size_across_m[i] * jit, self.light,
                               night=(self.light_name == "night" and mode == _MODE_ROAD))
        oid = self.next_id
        self.next_id += 1
        return {"ids": oid, "cats": c, "pos": pos, "heading": heading, "speed": speed, "desired": v, "mode": mode,
                "road_axis": axis, "lane_off": lane_off, "road_centre": centre, "target_heading": heading,
                "sprite": sprite}

    def _count_in_view(self, t: int) -> int:
        M = self.cams[t]
        q = self.obj.pos @ M[:, :2].T + M[:, 2]  # (N, 2)
        return int(np.sum(self.obj.alive & (q[:, 0] >= 0) & (q[:, 1] >= 0) & (q[:, 0] < self.cfg.width)
                          & (q[:, 1] < self.cfg.height)))

    def _match_density(self, density: float) -> None:
        """``SynthConfig.density_match``: scale the population (a random share culled, or more spawned) until the
        objects in view, counted through :data:`_DENSITY_VIEWS` cameras spread over the sequence, average the target
        within :data:`_DENSITY_TOLERANCE` (at most :data:`_DENSITY_ROUNDS` rounds)."""
        views = np.unique(np.linspace(0, len(self.cams) - 1, _DENSITY_VIEWS).round().astype(int))
        for _ in range(_DENSITY_ROUNDS):
            seen = float(np.mean([self._count_in_view(int(t)) for t in views]))
            if seen <= 0 or abs(density / seen - 1) <= _DENSITY_TOLERANCE:
                return
            ratio = density / seen
            if ratio < 1:
                self.obj.alive &= self.rng.random(len(self.obj.ids)) < ratio
            else:
                alive = int(self.obj.alive.sum())
                self.obj = _concat(self.obj, self._spawn(min(int(round(alive * (ratio - 1))), 3 * alive + 10)))

    # ---------------------------------------------------------------- motion
    def _step(self) -> None:
        o, cfg, rng, sc = self.obj, self.cfg, self.rng, self.scene
        n = len(o.ids)
        if n == 0:
            return
        road = (o.mode == _MODE_ROAD) & o.alive
        walk = (o.mode == _MODE_WALK) & o.alive
        # car following: slow down behind the nearest object ahead in the same lane
        if road.any():
            idx = np.flatnonzero(road)
            veh = idx  # queue only behind moving traffic (parked cars stand clear of the lanes)
            d = np.stack([np.cos(o.heading[idx]), np.sin(o.heading[idx])], 1)  # (R, 2)
            rel = o.pos[veh][None, :, :] - o.pos[idx][:, None, :]  # (R, V, 2)
            ahead = (rel * d[:, None, :]).sum(-1)  # (R, V)
            lateral = np.abs(rel[..., 0] * d[:, None, 1] - rel[..., 1] * d[:, None, 0])  # (R, V)
            lens = np.array([s.half_extent[0] for s in o.sprite])  # half lengths (world px)
            half_w = np.array([s.half_extent[1] for s in o.sprite])  # half widths
            reach = lens[idx][:, None] + lens[veh][None, :] + cfg.following_gap_m * self.ppm
            overlap = 0.8 * (half_w[idx][:, None] + half_w[veh][None, :])  # lateral distance that would collide
            blocking = (ahead > 0.5) & (lateral < overlap) & (ahead < reach + 6 * o.speed[idx][:, None] + 1)
            blocking &= veh[None, :] != idx[:, None]
            same_way = np.cos(o.heading[veh][None, :] - o.heading[idx][:, None]) > 0.7  # (R, V) same direction
            blocking &= same_way
            gap = np.where(blocking, ahead - reach, np.inf).min(1)  # (R,)
            target = np.clip(np.minimum(o.desired[idx], np.maximum(gap, 0) / 3.0), 0, None)
            # patience: a vehicle blocked for long (a knot at an intersection) pushes through for a while
            pushing = o.wait[idx] < 0
            target = np.where(pushing, o.desired[idx], target)
            stuck = target < 0.1 * o.desired[idx]
            o.wait[idx] = np.where(pushing, o.wait[idx] + 1, np.where(stuck, o.wait[idx] + 1, 0))
            o.wait[idx[o.wait[idx] > cfg.patience_frames]] = -cfg.push_frames
            o.speed[idx] += np.clip(target - o.speed[idx], -0.3 * self.ppm / cfg.fps * 3, 0.1 * self.ppm / cfg.fps)
            o.speed[idx] = np.maximum(o.speed[idx], 0)
            self._steer(idx)
        if walk.any():
            idx = np.flatnonzero(walk)
            k = len(idx)
            o.heading[idx] += rng.normal(0, cfg.walk_heading_sd, k)
            sharp = rng.random(k) < cfg.walk_turn_chance
            o.heading[idx[sharp]] += rng.choice([-1.0, 1.0], sharp.sum()) * rng.uniform(0.8, 2.0, sharp.sum())
            flip = rng.random(k) < cfg.walk_stop_chance
            o.speed[idx[flip]] = np.where(o.speed[idx[flip]] > 0, 0.0, o.desired[idx[flip]])
            step = o.speed[idx][:, None] * np.stack([np.cos(o.heading[idx]), np.sin(o.heading[idx])], 1)  # (k, 2)
            new = o.pos[idx] + step
            gx = np.clip((new[:, 0] / 4).astype(np.int64), 0, sc.blocked.shape[1] - 1)
            gy = np.clip((new[:, 1] / 4).astype(np.int64), 0, sc.blocked.shape[0] - 1)
            bad = sc.blocked[gy, gx] | (sc.road_mask[gy, gx] & (rng.random(k) > cfg.walk_cross_road_chance))
            # a walker on a road already (crossing) keeps going; one that would step onto it turns back
            gx0 = np.clip((o.pos[idx, 0] / 4).astype(np.int64), 0, sc.blocked.shape[1] - 1)
            gy0 = np.clip((o.pos[idx, 1] / 4).astype(np.int64), 0, sc.blocked.shape[0] - 1)
            bad &= ~(sc.road_mask[gy0, gx0] & ~sc.blocked[gy, gx])
            o.pos[idx[~bad]] = new[~bad]
            o.heading[idx[bad]] += math.pi + rng.normal(0, 0.5, bad.sum())
        # objects that leave the world are replaced by new ones (new ids) outside the current view
        out = ((o.pos[:, 0] < 0) | (o.pos[:, 1] < 0) | (o.pos[:, 0] >= self.world_w) | (o.pos[:, 1] >= self.world_h))
        for j in np.flatnonzero(out & o.alive):
            self._respawn(j)

    def _steer(self, idx: np.ndarray) -> None:
        """Lane keeping, turning at intersections, moving along the heading."""
        o, cfg, rng, sc = self.obj, self.cfg, self.rng, self.scene
        crosses = {0: np.array([r.centre for r in sc.roads if r.axis == 1]),
                   1: np.array([r.centre for r in sc.roads if r.axis == 0])}
        roads_by = {(r.axis, r.centre): r for r in sc.roads}
        max_rate = 1.0 / (cfg.turn_radius_m * self.ppm)  # rad per px travelled
        for j in idx:
            h, tgt, v = o.heading[j], o.target_heading[j], o.speed[j]
            diff = (tgt - h + math.pi) % (2 * math.pi) - math.pi
            turning = abs(diff) > 1e-9
            if turning:  # turn towards the new road's direction, at most 1 / turn_radius per px travelled
                step = max_rate * max(v, 0.1)
                h = tgt if abs(diff) <= step else h + math.copysign(step, diff)
                course = h
            else:  # lane keeping: steer the course (not the body heading) towards the lane centre
                axis = o.road_axis[j]
                lat = o.pos[j, 1] if axis == 0 else o.pos[j, 0]
                err = o.road_centre[j] + o.lane_off[j] - lat
                sgn = math.cos(tgt) if axis == 0 else -math.sin(tgt)
                course = tgt + float(np.clip(cfg.lane_keep_gain * err * sgn, -cfg.lane_keep_max_rad,
                                             cfg.lane_keep_max_rad))
            new = o.pos[j] + v * np.array([math.cos(course), math.sin(course)])
            axis = int(o.road_axis[j])
            along_old, along_new = (o.pos[j, 0], new[0]) if axis == 0 else (o.pos[j, 1], new[1])
            cs = crosses[axis]
            hit = cs[(cs - along_old) * (cs - along_new) <= 0] if len(cs) and not turning else []
            if len(hit) and rng.random() < cfg.turn_probability:
                c = float(hit[0])
                r = roads_by[(1 - axis, c)]
                direction = 1 if rng.random() < 0.5 else -1
                small = int(o.cats[j]) in (3, 10)
                k = int(rng.integers(r.lanes_per_direction))
                off = (r.half_width - 0.15 * r.lane_width) if small else (k + 0.5) * r.lane_width
                if r.axis == 0:
                    o.target_heading[j] = 0.0 if direction > 0 else math.pi
                    o.lane_off[j] = direction * off
                else:
                    o.target_heading[j] = math.pi / 2 if direction > 0 else -math.pi / 2
                    o.lane_off[j] = -direction * off
                o.road_axis[j] = r.axis
                o.road_centre[j] = c
            o.heading[j] = h
            o.pos[j] = new

    def _respawn(self, j: int) -> None:
        o = self.obj
        st = None
        for _ in range(5):
            # only moving objects leave the world: their replacements move too (the parked share stays put)
            st = self._new_object(int(o.cats[j]), self.slots, self.slot_used, moving=True)
            if st is None:
                break
            if not self._in_view(np.asarray(st["pos"], np.float64)):
                break
        if st is None:
            o.alive[j] = False
            return
        o.ids[j] = st["ids"]
        o.pos[j] = st["pos"]
        for k in ("heading", "speed", "desired", "mode", "road_axis", "lane_off", "road_centre", "target_heading"):
            getattr(o, k)[j] = st[k]
        o.wait[j] = 0
        o.sprite[j] = st["sprite"]

    def _in_view(self, p: np.ndarray) -> bool:
        M = self.cams[min(self.t, len(self.cams) - 1)]
        q = M[:, :2] @ p + M[:, 2]
        pad = 20 * self.ppm
        return -pad < q[0] < self.cfg.width + pad and -pad < q[1] < self.cfg.height + pad

    # ---------------------------------------------------------------- rendering
    def render(self, t: int) -> tuple[np.ndarray, list[list[float]]]:
        """Frame ``t`` (0-based) as ``(H, W, 3)`` uint8 RGB and its annotation rows (VisDrone columns)."""
        import cv2

        cfg, o, sc = self.cfg, self.obj, self.scene
        W, H = cfg.width, cfg.height
        M = self.cams[t]  # (2, 3) world -> image
        # the world covers every view (plus a margin) by construction, so the border value is never seen
        packed = cv2.warpAffine(self.ground_inv, M, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        frame = np.ascontiguousarray(packed[..., :3])  # (H, W, 3)
        occ_inv = np.ascontiguousarray(packed[..., 3])  # (H, W)
        occ_premul = cv2.warpAffine(self.occ_premul, M, (W, H), flags=cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
        A = M[:, :2]
        cam_scale = math.sqrt(abs(np.linalg.det(A)))
        img_pos = o.pos @ A.T + M[:, 2]  # (N, 2)
        lens = np.array([max(s.half_extent) for s in o.sprite]) * cam_scale * 1.5 + 4  # (N,)
        vis = o.alive & (img_pos[:, 0] > -lens) & (img_pos[:, 1] > -lens) & (img_pos[:, 0] < W + lens) & (
            img_pos[:, 1] < H + lens)
        order = np.flatnonzero(vis)
        order = order[np.lexsort((img_pos[order, 1], o.cats[order] >= 3))]  # people first, then by y
        rows: list[list[float]] = []
        boxes = []
        for j in order:
            sp = o.sprite[j]
            pose = sp.poses[(t // 6 + j) % len(sp.poses)] if o.speed[j] > 0 else sp.poses[0]
            ph, pw = pose.shape[:2]
            if sp.upright:
                L = cam_scale * np.eye(2)
            else:
                c, s = math.cos(o.heading[j]), math.sin(o.heading[j])
                L = A @ np.array([[c, -s], [s, c]])
            anchor = np.asarray(sp.anchor)
            T = np.zeros((2, 3))
            T[:, :2] = L
            T[:, 2] = img_pos[j] - L @ anchor
            cs = np.array([[0, 0], [pw, 0], [pw, ph], [0, ph]], np.float64) @ L.T + T[:, 2]  # (4, 2)
            x0, y0 = np.floor(cs.min(0)).astype(int)
            x1, y1 = np.ceil(cs.max(0)).astype(int) + 1
            bx0, by0, bx1, by1 = max(x0, 0), max(y0, 0), min(x1, W), min(y1, H)
            if bx1 > bx0 and by1 > by0:
                T2 = T.copy()
                T2[:, 2] -= (bx0, by0)
                patch = cv2.warpAffine(pose, T2, (bx1 - bx0, by1 - by0), flags=cv2.INTER_LINEAR,
                                       borderMode=cv2.BORDER_CONSTANT).astype(np.float32)
                a = patch[..., 3:4] * (1.0 / 255)
                roi = frame[by0:by1, bx0:bx1].astype(np.float32)
                roi *= 1 - a
                roi += patch[..., :3] * a
                frame[by0:by1, bx0:bx1] = roi
            # the annotated box: the body rectangle, rotated, axis-aligned
            hx, hy = sp.half_extent
            body = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ L.T + img_pos[j]  # (4, 2)
            boxes.append((j, body.min(0), body.max(0)))
        # occluders over everything
        frame = cv2.add(cv2.multiply(frame, cv2.merge([occ_inv, occ_inv, occ_inv]), scale=1.0 / 255), occ_premul)
        occ_mask = occ_inv < 128
        # annotations
        for j, lo, hi in boxes:
            full = (hi[0] - lo[0]) * (hi[1] - lo[1])
            cx0, cy0 = max(lo[0], 0.0), max(lo[1], 0.0)
            cx1, cy1 = min(hi[0], float(W)), min(hi[1], float(H))
            if cx1 - cx0 < cfg.min_box_px or cy1 - cy0 < cfg.min_box_px or full <= 0:
                continue
            trunc = 1 - (cx1 - cx0) * (cy1 - cy0) / full
            if trunc > cfg.max_truncation:
                continue
            xi0, yi0, xi1, yi1 = int(round(cx0)), int(round(cy0)), int(round(cx1)), int(round(cy1))
            if xi1 - xi0 < 1 or yi1 - yi0 < 1:
                continue
            covered = float(occ_mask[yi0:yi1, xi0:xi1].mean())
            if 1 - covered < cfg.min_visible_fraction:
                continue
            occl = 2 if covered >= cfg.occlusion_heavy else (1 if covered >= cfg.occlusion_partial else 0)
            rows.append([t + 1, int(o.ids[j]), xi0, yi0, xi1 - xi0, yi1 - yi0, 1, int(o.cats[j]),
                         1 if trunc >= cfg.truncation_partial else 0, occl])
        # ignored regions: their image-space bounding boxes
        for k, (x0, y0, x1, y1) in enumerate(sc.ignored_xyxy):
            cs = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]) @ A.T + M[:, 2]
            lo, hi = np.maximum(cs.min(0), 0), np.minimum(cs.max(0), (W, H))
            xi0, yi0, xi1, yi1 = (int(round(v)) for v in (lo[0], lo[1], hi[0], hi[1]))
            if xi1 - xi0 >= 2 and yi1 - yi0 >= 2:
                rows.append([t + 1, k, xi0, yi0, xi1 - xi0, yi1 - yi0, 0, 0, 0, 0])
        # sensor: motion blur from the camera shift, noise
        if t > 0:
            shift = self.motion[t] @ np.array([W / 2, H / 2, 1.0]) - np.array([W / 2, H / 2])
            length = min(cfg.blur_max_px, cfg.blur_exposure * float(np.hypot(*shift)))
            if length >= cfg.blur_min_px:
                frame = cv2.filter2D(frame, -1, _line_kernel(length, math.atan2(shift[1], shift[0])))
        plus, minus = self.noise_bank[t % len(self.noise_bank)]
        return cv2.subtract(cv2.add(frame, plus), minus), rows

    def run(self, seq_dir: Path, progress=None) -> tuple[list[list[float]], dict]:
        import cv2

        seq_dir.mkdir(parents=True, exist_ok=True)
        rows: list[list[float]] = []
        for t in range(self.cfg.num_frames):
            self.t = t
            if t > 0:
                self._step()
            img, r = self.render(t)
            rows += r
            ok, buf = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR),
                                   [cv2.IMWRITE_JPEG_QUALITY, int(self.cfg.jpeg_quality)])
            if not ok:  # pragma: no cover - cv2 always encodes a uint8 image
                raise RuntimeError("JPEG encoding failed")
            (seq_dir / f"{t + 1:07d}.jpg").write_bytes(buf.tobytes())
            if progress is not None:
                progress.update(1)
        return rows, {"regime": self.regime, "light": self.light_name, "pixels_per_metre": round(self.ppm, 3),
                      "target_density": round(self.density, 2), "world_size": [self.world_w, self.world_h]}


def _line_kernel(length: float, angle: float) -> np.ndarray:
    import cv2

    k = int(math.ceil(length)) | 1
    ker = np.zeros((k, k), np.float32)
    c = k // 2
    dx, dy = math.cos(angle) * length / 2, math.sin(angle) * length / 2
    cv2.line(ker, (int(round(c - dx)), int(round(c - dy))), (int(round(c + dx)), int(round(c + dy))), 1.0, 1,
             cv2.LINE_AA)
    return ker / max(float(ker.sum()), 1e-6)



"""Settings of the synthetic UAV benchmark (:class:`SynthConfig`, every behaviour a named field) and its presets.

Used by :mod:`mttjdt.data.synth` (splits and the benchmark) and :mod:`mttjdt.data.synth_sequence` (one sequence).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from mttjdt.data.camera_motion import CameraMotionConfig
from mttjdt.errors import InputError

__all__ = ["SynthConfig", "PRESETS", "preset_configs", "sequence_names"]



@dataclass(frozen=True)
class SynthConfig:
    """Everything that shapes a synthetic split. Per-class tuples are indexed by category 1..10 (10 values)."""

    #: Number of sequences, frames per sequence, frame size (px).
    num_sequences: int = 2
    num_frames: int = 100
    width: int = 960
    height: int = 540
    #: Prefix of the sequence names: ``<split_name>_s<seed>_<index>`` (e.g. ``train_s0_003``).
    split_name: str = "synth"
    #: Frame rate the motion is simulated at (frames per second).
    fps: float = 30.0
    #: Ground resolution range (px per metre at 960 px width; scales with width). Lower = higher altitude, tinier
    #: objects. A car (4.5 m) is 22-50 px long at the defaults, a pedestrian 10-24 px tall.
    pixels_per_metre: tuple[float, float] = (5.0, 11.0)
    #: Share of each category among objects (VisDrone2019-DET train instance counts, normalised).
    class_shares: tuple[float, ...] = (0.231, 0.079, 0.031, 0.422, 0.073, 0.038, 0.014, 0.0095, 0.017, 0.086)
    #: Size (m) along the object: vehicle length, person apparent height in the oblique view.
    size_along_m: tuple[float, ...] = (2.1, 1.3, 1.75, 4.5, 5.2, 8.0, 2.9, 3.0, 11.0, 1.95)
    #: Size (m) across the object: vehicle width, person apparent width.
    size_across_m: tuple[float, ...] = (0.6, 0.75, 0.6, 1.85, 2.0, 2.5, 1.25, 1.35, 2.55, 0.8)
    #: Relative standard deviation of an object's size around its class size.
    size_jitter: float = 0.1
    #: Speed range (m/s) of moving objects of each class.
    speed_min_mps: tuple[float, ...] = (0.8, 0.0, 2.5, 4.0, 4.0, 3.0, 2.5, 2.0, 3.0, 4.0)
    speed_max_mps: tuple[float, ...] = (1.7, 0.2, 5.0, 12.0, 11.0, 9.0, 5.5, 5.0, 9.0, 11.0)
    #: Share of each class that is parked / standing still.
    parked_share: tuple[float, ...] = (0.0, 1.0, 0.35, 0.45, 0.45, 0.4, 0.3, 0.35, 0.15, 0.45)
    #: Per-sequence density target (annotated objects per frame) is drawn, stratified over the sequences, from these
    #: (the real VisDrone2019-MOT test-dev densities: GT objects of the paper's Table 3 / frames), times a jitter.
    densities: tuple[float, ...] = (42.7, 73.9, 30.2, 24.7, 74.1, 23.6, 110.1, 102.9, 57.2, 33.0, 9.3, 43.6, 34.9,
                                    30.0, 61.0, 30.4, 78.7)
    density_jitter: float = 0.15
    #: Hit each sequence's density target: the population is scaled until the objects in view (counted through five
    #: cameras spread over the sequence) average the target within 3%. Off (the benchmark's default): the world is
    #: populated for the target and topped up once if frame 0 sees under 90% of it, so scenes whose roads cluster
    #: the objects in or out of view land 30% above or below it (measured on the camera sweep). The sweeps turn it
    #: on so that a level of another factor does not change the objects per frame.
    density_match: bool = False
    #: Light conditions and their probabilities; gains per channel (R, G, B) of each, and sensor noise (uint8 sd).
    light_weights: tuple[float, float, float] = (0.6, 0.2, 0.2)  # day, dusk, night
    light_gain_day: tuple[float, float, float] = (1.0, 1.0, 1.0)
    light_gain_dusk: tuple[float, float, float] = (0.72, 0.58, 0.48)
    light_gain_night: tuple[float, float, float] = (0.3, 0.32, 0.4)
    #: Random overall brightness factor range applied on top of the light gains (exposure).
    exposure_range: tuple[float, float] = (0.85, 1.15)
    noise_sd: tuple[float, float, float] = (2.5, 3.5, 5.0)
    #: Motion blur: kernel length = ``blur_exposure`` x camera shift of the frame (px); none under ``blur_min_px``,
    #: capped at ``blur_max_px``.
    blur_exposure: float = 0.5
    blur_min_px: float = 2.0
    blur_max_px: float = 15.0
    #: Occlusion levels (VisDrone): >= ``occlusion_partial`` of the box covered -> 1, >= ``occlusion_heavy`` -> 2.
    occlusion_partial: float = 0.01
    occlusion_heavy: float = 0.5
    #: An object whose box is covered more than ``1 - min_visible_fraction`` is not annotated in that frame.
    min_visible_fraction: float = 0.25
    #: Truncation: a box more than ``truncation_partial`` outside the image gets truncation 1; more than
    #: ``max_truncation`` outside it is not annotated (VisDrone annotates up to 50 % truncation).
    truncation_partial: float = 0.01
    max_truncation: float = 0.5
    #: Boxes smaller than this (px, either side) after clipping are not annotated.
    min_box_px: float = 2.0
    #: Ignored regions per sequence (uniform integer range) and figures of the crowd inside each.
    ignored_regions: tuple[int, int] = (0, 2)
    crowd_figures: tuple[int, int] = (40, 160)
    #: What fills a city block, with probabilities.
    block_kinds: tuple[str, ...] = ("buildings", "parking", "park", "plaza")
    block_weights: tuple[float, ...] = (0.4, 0.17, 0.23, 0.2)
    #: Trees per 100 m^2 of park.
    tree_density: float = 1.0
    #: Share of roads lined with street trees on one side (the main occluders of traffic); raising it occludes more
    #: vehicles. Their spacing (m) along the road is drawn from ``street_tree_spacing_m``: lower = denser rows.
    street_tree_share: float = 0.55
    street_tree_spacing_m: tuple[float, float] = (7.0, 16.0)
    #: Road grid: gap (m) between neighbouring parallel roads, lanes per direction (drawn uniformly from the tuple),
    #: lane width (m), sidewalk width range (m).
    road_spacing_m: tuple[float, float] = (38.0, 75.0)
    lanes_per_direction: tuple[int, ...] = (1, 1, 2, 2, 3)
    lane_width_m: float = 3.3
    sidewalk_m: tuple[float, float] = (2.0, 4.0)
    #: Lane keeping: steering (rad) per px of lateral error, and its limit (rad).
    lane_keep_gain: float = 0.08
    lane_keep_max_rad: float = 0.15
    #: Probability that a vehicle turns at an intersection it crosses; turning radius (m).
    turn_probability: float = 0.35
    turn_radius_m: float = 6.0
    #: Car following: gap (m) kept to the vehicle ahead in the same lane.
    following_gap_m: float = 2.5
    #: A vehicle blocked for ``patience_frames`` drives on regardless for ``push_frames`` (unties traffic knots).
    patience_frames: int = 45
    push_frames: int = 20
    #: Pedestrians: heading random-walk sd (rad/frame), chance per frame of a sharp turn, of stopping / starting.
    walk_heading_sd: float = 0.04
    walk_turn_chance: float = 0.006
    walk_stop_chance: float = 0.004
    #: Chance per frame that a walker about to step onto the carriageway does so (crosses) rather than turning back.
    walk_cross_road_chance: float = 0.03
    #: World margin (m) simulated around everything the camera ever sees (objects enter the view from there).
    world_margin_m: float = 15.0
    #: Extra population factor: objects in the world per target object in view (covers the hidden ones).
    population_margin: float = 1.15
    #: JPEG quality of the frames.
    jpeg_quality: int = 90
    #: Camera-motion model.
    camera: CameraMotionConfig = field(default_factory=CameraMotionConfig)

    def __post_init__(self):
        if self.num_sequences < 1 or self.num_frames < 1:
            raise ValueError(f"expected >= 1 sequences and frames, got {self.num_sequences}, {self.num_frames}")
        if self.width < 64 or self.height < 64:
            raise ValueError(f"expected a frame size of at least 64x64, got {self.width}x{self.height}")
        for name in ("class_shares", "size_along_m", "size_across_m", "speed_min_mps", "speed_max_mps",
                     "parked_share"):
            if len(getattr(self, name)) != 10:
                raise ValueError(f"{name}: expected 10 values (categories 1..10)")
        if not self.split_name or any(c in self.split_name for c in "/\\ ,"):
            raise ValueError(f"split_name: expected a plain name, got {self.split_name!r}")
        if len(self.block_kinds) != len(self.block_weights):
            raise ValueError("block_kinds and block_weights: expected the same length")
        if not self.densities or min(self.densities) <= 0:
            raise ValueError("densities: expected positive values")
        if not 0.0 <= self.street_tree_share <= 1.0:
            raise ValueError(f"street_tree_share: expected a share in [0, 1], got {self.street_tree_share}")
        lo, hi = self.street_tree_spacing_m
        if not 0.5 <= lo <= hi:
            raise ValueError(f"street_tree_spacing_m: expected 0.5 <= low <= high (m), got {self.street_tree_spacing_m}")


# --------------------------------------------------------------------------------------------------------------
# Presets: the benchmark every other part of the project trains and evaluates on
# --------------------------------------------------------------------------------------------------------------

#: ``name -> (train config, val config)``. ``demo``: the main job's benchmark; ``ci``: notebooks in CI; ``tiny``:
#: unit tests. The demo's training split is many short sequences (48 x 15 frames) rather than a few long ones
#: (6 x 120, the same 720 frames): a detector trained from scratch mostly needs to see many scenes; with the same
#: 1,869 training steps the held-out MOTA rose from -31.8% (6 x 120) to -18.4% (24 x 30) and -15.0% (48 x 15),
#: false positives fell 10,150 -> 7,224. The held-out split (3 x 120 frames) does not depend on the training split.
PRESETS: dict[str, tuple[SynthConfig, SynthConfig]] = {
    "demo": (
        SynthConfig(num_sequences=48, num_frames=15, width=960, height=540, split_name="train"),
        SynthConfig(num_sequences=3, num_frames=120, width=960, height=540, split_name="val"),
    ),
    "ci": (
        SynthConfig(num_sequences=2, num_frames=40, width=640, height=384, split_name="train"),
        SynthConfig(num_sequences=1, num_frames=40, width=640, height=384, split_name="val"),
    ),
    "tiny": (
        SynthConfig(num_sequences=1, num_frames=12, width=320, height=192, split_name="train",
                    pixels_per_metre=(7.0, 11.0)),
        SynthConfig(num_sequences=1, num_frames=12, width=320, height=192, split_name="val",
                    pixels_per_metre=(7.0, 11.0)),
    ),
}


def preset_configs(preset: str) -> tuple[SynthConfig, SynthConfig]:
    """The (train, val) configs of a preset; an unknown name is an InputError listing the known ones."""
    if preset not in PRESETS:
        raise InputError(f"unknown synthetic benchmark preset {preset!r}; known: {sorted(PRESETS)}")
    return PRESETS[preset]


def sequence_names(cfg: SynthConfig, seed: int) -> list[str]:
    """The sequence folder names a split of ``cfg`` with ``seed`` gets."""
    return [f"{cfg.split_name}_s{seed}_{i:03d}" for i in range(cfg.num_sequences)]


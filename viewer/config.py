"""The viewer's settings: one frozen dataclass, no module-level state.

Every number the recording depends on (image size and encoding, trajectory length, line widths, draw order)
is a named field here, so a recording is reproducible from its config.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: Image encodings a recording can store.
IMAGE_ENCODINGS = ("jpeg", "raw")

#: Tracker event kinds (from ``mttjdt.tracking``), in the order the blueprint and the legend list them.
#: A kind not listed here still gets its own entity ``video/events/<kind>``.
TRACKER_EVENT_KINDS = ("born", "matched", "recovered_low", "chain_linked", "lost", "refound", "removed")

#: Evaluator error kinds (from ``mttjdt.eval.event_log``) that get an entity ``video/errors/<kind>``.
#: ``match`` rows are counted but not drawn (the tracks already show them).
EVAL_ERROR_KINDS = ("fp", "miss", "idsw")


@dataclass(frozen=True)
class ViewerConfig:
    """How a sequence is logged to Rerun.

    Image size and encoding (what keeps large sequences responsive): a frame whose longer side exceeds
    ``max_image_side`` is downscaled (``cv2.INTER_AREA``) so its longer side is ``max_image_side``; with
    ``image_encoding="jpeg"`` it is then stored as a JPEG of quality ``jpeg_quality`` (``rr.EncodedImage``,
    about 10-20x smaller than raw RGB), with ``"raw"`` as an uncompressed ``rr.Image``. Boxes are always logged in
    the *original* pixel coordinates: the image entity carries a static 2D scale transform that maps the
    downscaled image back onto the original pixel grid, so hovering a box shows the coordinates of the result
    file. ``max_image_side=0`` keeps the full resolution.
    """

    app_id: str = "mttjdt"
    #: Longer image side in the recording, in pixels (0 = no downscaling). Lower it for long 4K sequences.
    max_image_side: int = 960
    #: "jpeg" (rr.EncodedImage, small) or "raw" (rr.Image, lossless, ~3 bytes per pixel).
    image_encoding: str = "jpeg"
    #: JPEG quality 1..100 (higher = larger files, fewer artefacts on tiny objects).
    jpeg_quality: int = 80
    #: Trajectories show each track's last ``trajectory_length`` frames (centres, as a line strip).
    trajectory_length: int = 30
    #: Also log ``video/trajectories_ground``: each trail moved into the current frame's coordinates by the camera
    #: motion of every frame since (the tracker's ``FrameTracks.camera_affine``: given, or read off the chain; from
    #: files, read off the result boxes and the paired detections), so that under a pan a trail shows where the
    #: object went on the ground instead of sweeping across the image. The default layout then shows it and hides
    #: the raw ``video/trajectories`` (toggle either in the blueprint panel). False: raw trails only, shown.
    ground_trails: bool = True
    #: Line radii in (original) pixels; 0 < radius. Larger values read better on 4K frames.
    box_radius: float = 1.0
    gt_box_radius: float = 0.75
    trajectory_radius: float = 1.0
    arrow_radius: float = 0.75
    event_box_radius: float = 2.0
    #: Draw labels (``class#id``) on tracks; GT labels are off by default (dense scenes get unreadable). Hidden
    #: labels still show when hovering a box.
    show_track_labels: bool = True
    show_gt_labels: bool = False
    show_detection_labels: bool = False
    #: Event and error boxes carry labels (``recovered_low car#7 s=0.21``, ``gt#3 5->9``), shown on hover; drawing
    #: them all at once clutters dense scenes. True draws them.
    show_event_labels: bool = False
    #: Draw order (larger = on top).
    draw_order_image: float = -10.0
    draw_order_ignored: float = 0.0
    draw_order_gt: float = 1.0
    draw_order_detections: float = 2.0
    draw_order_tracks: float = 3.0
    draw_order_trajectories: float = 3.5
    draw_order_errors: float = 4.0
    draw_order_events: float = 5.0
    #: Log the Rerun ``log_time`` / ``log_tick`` timelines too (off: recordings are smaller and reproducible).
    log_wall_clock: bool = False
    #: Frames to record: ``None`` = all, otherwise at most this many from the first.
    max_frames: int | None = None
    #: Tracker event kinds that get an entity even in frames without such events (so toggling works at once).
    event_kinds: tuple[str, ...] = field(default=TRACKER_EVENT_KINDS)
    error_kinds: tuple[str, ...] = field(default=EVAL_ERROR_KINDS)
    #: Event kinds also written as lines to ``log/events``. "matched" and "chain_linked" happen to most tracks in
    #: most frames: they are drawn (``video/events/<kind>``) but kept out of the text log.
    text_log_event_kinds: tuple[str, ...] = ("born", "recovered_low", "lost", "refound", "removed")
    #: Event kinds the default layout hides (tick them in the blueprint panel to show them).
    hidden_event_kinds: tuple[str, ...] = ("matched",)

    def __post_init__(self) -> None:
        if self.image_encoding not in IMAGE_ENCODINGS:
            raise ValueError(f"image_encoding: expected one of {IMAGE_ENCODINGS}, got {self.image_encoding!r}")
        if not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality: expected 1..100, got {self.jpeg_quality}")
        if self.max_image_side < 0:
            raise ValueError(f"max_image_side: expected >= 0 (0 = full size), got {self.max_image_side}")
        if self.trajectory_length < 1:
            raise ValueError(f"trajectory_length: expected >= 1 frame, got {self.trajectory_length}")
        if self.max_frames is not None and self.max_frames < 1:
            raise ValueError(f"max_frames: expected None or >= 1, got {self.max_frames}")

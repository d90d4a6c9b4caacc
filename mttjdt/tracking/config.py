"""Tracker settings: one frozen dataclass, two presets (``mttjdt`` from the paper, ``bytetrack`` = the reference).

Every threshold is a named field. Association thresholds are **cost limits** in ByteTrack's sense: a track and a
detection may be paired when ``cost = 1 - similarity <= limit`` (``similarity`` = IoU, or IoU x score where scores
are fused), and among the admissible pairs the assignment maximises ``sum(limit - cost)`` (an optimal assignment
over costs capped at the limit, as ``lap.lapjv(..., cost_limit=limit)`` solves it).

How the paper's "IoU thresholds 0.80 / 0.50 / 0.65" are read: MTTJDT's tracking stage is ByteTrack's association,
whose three thresholds are exactly these cost limits (defaults 0.8 / 0.5 / 0.7). The paper keeps the first two and
changes the third to 0.65. So 0.80 means "accept a first-stage pair when 1 - IoU x score <= 0.80", i.e. fused
similarity >= 0.20 -- *not* "IoU >= 0.80", which would drop nearly every match of small, fast UAV objects.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

__all__ = ["TrackerConfig", "preset", "PRESETS", "CHAIN_MODES", "ChainMode"]

ChainMode = Literal["none", "chain_only", "max", "mean", "product", "weighted", "motion"]
#: The ways the Kalman cue (IoU of the predicted box with the detection at t) and the chain cue (IoU of the track's
#: box at t-1 with the detection's paired box at t-1) are combined into one similarity; see ``TrackerConfig.chain_mode``.
CHAIN_MODES: tuple[str, ...] = ("none", "chain_only", "max", "mean", "product", "weighted", "motion")


@dataclass(frozen=True)
class TrackerConfig:
    """All settings of :class:`~mttjdt.tracking.ChainingXTracker`. Build one with :func:`preset`, change it with
    ``dataclasses.replace`` or :func:`mttjdt.config.apply_overrides` (``--set name=value``)."""

    high_score_thresh: float = 0.3
    """Detections with score strictly above this are "high" and take part in the first association (ByteTrack's
    ``track_thresh``; paper: 0.3, the minimum detection score for tracking). Raising it sends more detections to
    the second, low-score stage, which can only continue existing tracks."""

    low_score_thresh: float = 0.1
    """Detections with ``low_score_thresh < score < high_score_thresh`` are "low" and only used to recover
    tracked objects in the second association; anything at or below is discarded. Raising it discards more."""

    new_track_thresh: float = 0.3
    """An unmatched high detection starts a track only if its score is >= this (ByteTrack: track_thresh + 0.1 =
    0.6; paper: 0.3, its detection threshold). Raising it starts fewer tracks (fewer false tracks, later births)."""

    match_thresh: float = 0.8
    """Cost limit of the first association (confirmed and lost tracks vs high detections); cost is
    ``1 - similarity x score`` when ``fuse_score``. Paper and ByteTrack: 0.8. Raising it accepts weaker overlaps."""

    second_match_thresh: float = 0.5
    """Cost limit ``1 - similarity`` of the second association (still-unmatched tracked tracks vs low detections).
    Paper and ByteTrack: 0.5. Raising it lets low-score detections recover tracks from weaker overlaps."""

    confirm_match_thresh: float = 0.65
    """Cost limit of the third association: tentative tracks (born the previous frame) vs the high detections left
    over, fused like the first. Paper: 0.65, ByteTrack: 0.7. Raising it confirms new tracks more easily."""

    track_buffer: int = 10
    """Frames (at 30 fps; scaled by frame_rate / 30) a lost track is kept and can be re-found. Paper: 10 (the
    default), ByteTrack and the ``mttjdt`` preset: 30. Raising it bridges longer occlusions but risks re-attaching a
    lost id to another object."""

    fuse_score: bool = True
    """Multiply the similarity by the detection score in the first and third associations (ByteTrack's default,
    off in its MOT20 mode). Turning it off treats a 0.31 and a 0.99 detection alike."""

    duplicate_max_cost: float = 0.15
    """After each frame, a tracked and a lost track whose boxes have ``1 - IoU`` below this (IoU > 0.85) are
    duplicates and the one with the shorter history is dropped (on a tie, the tracked one: the reference's rule).
    Raising it merges more near-coincident tracks."""

    keep_removed_one_frame: bool = False
    """Reference quirk: a lost track removed at frame t (past the buffer) stays in ByteTrack's lost list one more
    frame, so frame t+1's first association can still re-find it (in effect a buffer one frame longer); a track
    re-found that way and later lost again is dropped at once. On in the ``bytetrack`` preset for exactness, off
    in ``mttjdt`` (a track unmatched for more than the buffer is gone)."""

    iou_plus_one: bool = True
    """Use the +1 pixel convention ``(x2 - x1 + 1) * (y2 - y1 + 1)`` in every IoU, as the reference (cython_bbox)
    does. It raises the IoU of small boxes; turn it off for the continuous convention of the rest of the project."""

    chain_mode: ChainMode = "none"
    """How a detection's paired box (its box in frame t-1, predicted by the joint detector) enters the association,
    when paired boxes are given. With ``k`` = IoU(Kalman-predicted track box, detection at t) and ``c`` = IoU(track's
    box at t-1, detection's paired box at t-1) the similarity is:
    ``none``: k (plain ByteTrack, paired boxes ignored); ``chain_only``: c (CTracker's node chaining);
    ``max``: max(k, c) (either cue suffices); ``mean``: (k + c) / 2; ``product``: sqrt(k * c) (geometric mean:
    both cues must agree); ``weighted``: (1 - chain_weight) * k + chain_weight * c;
    ``motion`` (the ``mttjdt`` preset): the chain corrects the Kalman cue instead of competing with it -- the sure
    chain links of the frame (``chain_motion_*``) give the camera's motion since t-1 (a similarity: zoom, roll,
    pan), every confirmed and lost track's prediction is moved by it, and the first two stages then associate by
    the corrected k alone; in a frame with too few sure links, and for tentative tracks (born at t-1, no velocity
    yet), max(k, c). Why: per pair, a noisy c can override a good k, which in smooth or static scenes only adds
    wrong links (``max`` lost up to 0.01 IDF1 to ``none`` there on ``bench tracker --camera-motion``), while one
    motion fitted to all links is as good as the true camera motion (``mttjdt.tracking.chain_motion``).
    A detection without a paired box (None, or a row of NaN) uses k alone. The track's box at t-1 is the
    detection it was matched to at t-1, or, when it was not matched at t-1, its Kalman state at t-1."""

    chain_recenter: bool = True
    """When the chain decides a match (event "chain_linked": IoU of the Kalman prediction alone would not have made
    it), move the predicted centre onto the detection's before the Kalman update, keeping the velocity. The chain
    has just shown the prediction to be wrong (typically a camera jerk), so the output box should not lag behind
    for several frames. No effect with ``chain_mode="none"``; turn it off for the plain Kalman posterior."""

    chain_motion_min_iou: float = 0.5
    """``chain_mode="motion"``: a track's box at t-1 (the detection it matched at t-1) and a detection's paired box
    form a *link* of the frame's motion estimate only when their IoU is at least this and each is the other's best.
    Raising it fits the motion to fewer, surer links; lowering it lets neighbours in a crowd pose as links."""

    chain_motion_min_links: int = 3
    """``chain_mode="motion"``: fewest links the frame's motion is fitted from; with fewer (a sparse scene, the
    first frames) the predictions stay as they are and the stage combines the cues by ``max``. Raising it makes
    the correction rarer but harder to fool."""

    chain_motion_outlier: float = 3.0
    """``chain_mode="motion"``: links whose centre misses the fitted motion by more than this many robust standard
    deviations (objects moving on their own, wrong links) are dropped and the fit repeated. Raising it keeps more
    links in the fit."""

    chain_motion_max_scale: float = 0.1
    """``chain_mode="motion"``: a fitted zoom of more than this (relative, per frame: 0.1 = 10%) is not believed,
    and the frame is left uncorrected. Raising it accepts faster zooms (real UAV footage: 99% of frames under 2.5%)."""

    detection_motion: bool = False
    """Plain detections (no paired boxes) and no camera motion given: estimate the frame's camera motion from the
    boxes alone (:mod:`mttjdt.tracking.box_motion`: the shift every confirmed track's prediction needs to reach its
    detection, found by voting, fitted as a similarity) and move the Kalman states by it before the association, as a
    given motion would be. Frames where too few boxes agree (``detection_motion_min_agree``) keep the last estimate
    for ``detection_motion_hold`` frames, then move nothing. What makes ChainingX work for any detector under a moving
    camera. Off in the paper and in ByteTrack; on in the ``mttjdt`` preset. Acts only on frames given without paired
    boxes and without a camera motion (the chain and a given motion are better sources)."""

    detection_motion_radius: float = 100.0
    """``detection_motion``: the largest camera shift per frame and axis looked for (px). Real UAV jerks peak at about
    22 px/frame (median, VisDrone test-dev at 1344 px wide) and up to ~60; raising it finds faster motion at the cost
    of more candidate pairs (time) and more chance of a wrong vote in a sparse frame."""

    detection_motion_tolerance: float = 12.0
    """``detection_motion``: how far (px) a prediction may miss its detection after the frame's shift and still count
    as agreeing (detection noise, a Kalman prediction's error, and at first the zoom's spread across the frame).
    Chosen on scene seed 2 of ``bench tracker --camera-motion``'s sequences (4 / 6 / 9 / 12 / 16 px: mean IDF1 of
    its five hardest 0.770 / 0.843 / 0.873 / 0.875 / 0.875; the fast zooming pans need >= 9). Lowering it drops the
    true pairs of a zooming frame's corners; raising it admits wrong pairs near the right shift."""

    detection_motion_max_tracks: int = 32
    """``detection_motion``: the most tracks the motion is voted and fitted from (an even subset of a denser frame).
    The motion is one for the whole frame, so more tracks add time, not accuracy: at 400 detections a frame, 64
    tracks cost 0.4 ms a frame against 3.4 ms for all of them (``bench tracker``'s whole-process scene)."""

    detection_motion_hold: int = 2
    """``detection_motion``: frames the last estimate is reused for when a frame's own cannot be made (too few
    agreeing pairs): the camera keeps moving as it did. 0 = such a frame moves nothing. Chosen on scene seed 2 (0 / 2
    / 5 / 10: 0.846 / 0.876 / 0.875 / 0.874 on the five hardest sequences, the sparse uav0000370_00001_v 0.70 at 0)."""

    detection_motion_min_agree: int = 4
    """``detection_motion``: fewest agreeing (prediction, detection) pairs a frame's motion is fitted from; with fewer
    the frame is left unmoved. Raising it trusts only well-supported estimates (more frames unmoved in sparse scenes)."""

    chain_weight: float = 0.5
    """Weight of the chain cue in ``chain_mode="weighted"`` (0 = Kalman only, 1 = chain only)."""

    class_aware: bool = False
    """Only pair a track with detections of its own class (the class of the detection it was last matched to), and
    only treat tracks of one class as duplicates. Turning it on prevents id swaps between nearby objects of
    different classes; off by default (ByteTrack is class-agnostic)."""

    class_vote: bool = False
    """A track reports the class with the largest sum of matched detection scores so far (one object, one class)
    instead of the class of its latest detection. Off by default (ByteTrack and the paper keep the latest). On, a
    track whose detections flicker between two similar classes (car / van) is not split by class-split
    evaluation, and ``class_aware`` matching compares against the voted class; a track whose class really is
    the minority at first keeps the wrong one until the votes turn."""

    refind_buffer_rate: float = 0.0
    """Re-finding lost tracks with a *buffered* IoU (an extra stage after the first): the lost tracks still
    unmatched and the high detections no track took are paired by the IoU of both boxes grown on every side by
    ``e = min(refind_buffer_max, refind_buffer_rate * (frames lost - 1))`` of their width and height (C-BIoU's
    buffer, Yang et al. 2023), with the first stage's cost limit. Why: a lost track's prediction drifts from the
    object frame by frame (its own motion is extrapolated, the camera's is read off the chain), and a small
    object re-appearing after 10-15 frames no longer overlaps it, so it starts a new id although it is within the
    buffer. Run after the first stage, it only takes detections that would otherwise start a new track. 0 (the
    field default; the paper has no such stage) = off; raising it re-finds lost tracks farther from their
    prediction, and risks re-attaching a lost id to a neighbour."""

    refind_buffer_max: float = 0.3
    """Largest buffer of ``refind_buffer_rate`` (relative to the box size, per side). Raising it lets a track lost
    for long re-find a detection farther away."""

    report_new_min_score: float | None = None
    """Report a track in the frame it is born (still tentative, not yet confirmed by a second detection) when its
    detection's score is at least this; None = never (ByteTrack and the paper: a track is reported from its second
    frame on, so every object's first frame is a miss). The original BoT-SORT reports every new track at once, born
    only from detections scoring at least its ``new_track_thresh`` (0.7). Lowering it reports more first frames and
    more one-frame tracks of false detections (a birth that is not confirmed is removed the next frame)."""

    def __post_init__(self):
        if self.chain_mode not in CHAIN_MODES:
            raise ValueError(f"chain_mode: expected one of {list(CHAIN_MODES)}, got {self.chain_mode!r}")
        if not 0.0 < self.chain_motion_min_iou <= 1.0:
            raise ValueError(f"chain_motion_min_iou: expected a number in (0, 1], got {self.chain_motion_min_iou}")
        if self.chain_motion_min_links < 1:
            raise ValueError(f"chain_motion_min_links: expected >= 1, got {self.chain_motion_min_links}")
        if not self.chain_motion_outlier > 0:
            raise ValueError(f"chain_motion_outlier: expected > 0, got {self.chain_motion_outlier}")
        if not self.detection_motion_radius > 0 or not self.detection_motion_tolerance > 0:
            raise ValueError(f"detection_motion_radius and detection_motion_tolerance: expected > 0, got "
                             f"{self.detection_motion_radius}, {self.detection_motion_tolerance}")
        if self.detection_motion_max_tracks < self.detection_motion_min_agree:
            raise ValueError(f"detection_motion_max_tracks ({self.detection_motion_max_tracks}) must be at least "
                             f"detection_motion_min_agree ({self.detection_motion_min_agree})")
        if self.detection_motion_hold < 0:
            raise ValueError(f"detection_motion_hold: expected >= 0, got {self.detection_motion_hold}")
        if self.detection_motion_min_agree < 1:
            raise ValueError(f"detection_motion_min_agree: expected >= 1, got {self.detection_motion_min_agree}")
        if not self.chain_motion_max_scale >= 0:
            raise ValueError(f"chain_motion_max_scale: expected >= 0, got {self.chain_motion_max_scale}")
        if not self.refind_buffer_rate >= 0:
            raise ValueError(f"refind_buffer_rate: expected >= 0, got {self.refind_buffer_rate}")
        if not self.refind_buffer_max >= 0:
            raise ValueError(f"refind_buffer_max: expected >= 0, got {self.refind_buffer_max}")
        if self.report_new_min_score is not None and not 0.0 <= self.report_new_min_score <= 1.0:
            raise ValueError(
                f"report_new_min_score: expected None or a score in [0, 1], got {self.report_new_min_score}")
        if not 0.0 <= self.chain_weight <= 1.0:
            raise ValueError(f"chain_weight: expected a number in [0, 1], got {self.chain_weight}")
        if self.track_buffer < 0:
            raise ValueError(f"track_buffer: expected >= 0, got {self.track_buffer}")
        if not self.low_score_thresh <= self.high_score_thresh:
            raise ValueError(
                f"low_score_thresh ({self.low_score_thresh}) must not exceed high_score_thresh ({self.high_score_thresh})")
        for name in ("match_thresh", "second_match_thresh", "confirm_match_thresh", "duplicate_max_cost"):
            v = getattr(self, name)
            if not 0.0 <= v:
                raise ValueError(f"{name}: expected a cost limit >= 0, got {v}")


#: The named presets. ``mttjdt``: the paper's thresholds (the field defaults) with ``chain_mode="motion"`` (the chain
#: corrects the Kalman predictions by the camera motion it reads off the frame's sure links, see ``chain_mode``),
#: ``track_buffer=30`` instead of the paper's 10 and ``class_vote=True`` (our addition: on the demo's held-out split
#: it halved the ID switches, 109 -> 69, and moved MOTA +0.4 and IDF1 +0.3 points). Both changes were measured on
#: ``mttjdt bench tracker --camera-motion`` (17 real camera motions): against the reference ByteTrack's best of
#: four settings, ``max`` with the paper's buffer gained +0.040 IDF1 on average but lost on 6 sequences -- static
#: or smooth ones with dense traffic, where occlusions longer than 10 frames cost new ids (ByteTrack's own 10-frame
#: setting loses as much there) and ``max`` adds wrong links; ``motion`` with 30 frames wins on all 17.
#: ``report_new_min_score=0.8`` (tenth session): a birth scoring at least 0.8 is reported in its first frame, as the
#: original BoT-SORT reports its births (from 0.7); chosen on scene seeds 2 and 3 of that benchmark (0.7 / 0.8 / 0.9:
#: +0.0022 / +0.0031 / +0.0014 IDF1, 0.8 better on 34 of 34 runs) and +0.0031 on seeds 0 and 1; on the packaged
#: model's detections, whose scores seldom reach 0.8, -0.02 / +0.01 / +0.01 IDF1 points on the three held-out splits.
#: ``refind_buffer_rate=0.05`` (tenth session): lost tracks re-found by buffered IoU after the first stage. The
#: remaining loss to the true-motion BoT-SORT was lost tracks not re-found after 12-16 frame gaps (the sparse
#: uav0000370_00001_v); chosen on seeds 2-3 (0.03 / 0.05 / 0.08 with the birth report: +0.0102 / +0.0096 / +0.0091
#: IDF1 over the preset before both, ahead on 33 / 33 / 32 of 34 runs; 0.05 over the birth report alone +0.0065,
#: ahead on 28) and the packaged model's three held-out splits (0.05: IDF1 +0.77 / +0.73 / +0.83 points, MOTA
#: -0.25 / +0.03 / +0.43).
#: ``bytetrack`` reproduces ifzhang/ByteTrack's BYTETracker with its demo defaults (track_thresh 0.5, track_buffer
#: 30, match_thresh 0.8, mot20 False).
PRESETS: dict[str, TrackerConfig] = {
    "mttjdt": TrackerConfig(chain_mode="motion", track_buffer=30, class_vote=True, report_new_min_score=0.8,
                            refind_buffer_rate=0.05, detection_motion=True),
    "bytetrack": TrackerConfig(
        high_score_thresh=0.5,
        low_score_thresh=0.1,
        new_track_thresh=0.5 + 0.1,  # the reference computes track_thresh + 0.1 in floating point: 0.6
        match_thresh=0.8,
        second_match_thresh=0.5,
        confirm_match_thresh=0.7,
        track_buffer=30,
        fuse_score=True,
        duplicate_max_cost=0.15,
        keep_removed_one_frame=True,
        iou_plus_one=True,
        chain_mode="none",
        class_aware=False,
    ),
}


def preset(name: str, **overrides) -> TrackerConfig:
    """The preset ``name`` ("mttjdt" or "bytetrack"), with keyword overrides applied via ``dataclasses.replace``."""
    try:
        cfg = PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown tracker preset {name!r}; known: {sorted(PRESETS)}") from None
    return dataclasses.replace(cfg, **overrides) if overrides else cfg

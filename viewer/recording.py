"""Recordings of one sequence: :class:`Recorder` (frame by frame, live or from files) and :func:`record_sequence`.

A recording is an ``rr.RecordingStream`` of its own (never the global one), so several can exist in one
process. Where it goes is the ``target``:

- a path (``str`` / ``Path``): streamed into that ``.rrd`` file while logging;
- ``"spawn"``: a native Rerun viewer is started (or reused) and receives the data live;
- ``"memory"``: kept in memory (for :meth:`Recorder.notebook_show` or tests);
- an ``rr.RecordingStream`` already set up by the caller.
"""

from __future__ import annotations

import uuid
from collections import deque
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import pandas as pd
import rerun as rr

from viewer import entities as ent
from viewer import frames as fr
from viewer.blueprint import build_blueprint
from viewer.config import ViewerConfig

COUNT_SERIES = ("detections", "tracks", "gt")
ERROR_SERIES = ("fp", "fn", "idsw")
#: Evaluator kind -> cumulative error series.
_ERROR_SERIES_OF_KIND = {"fp": "fp", "miss": "fn", "idsw": "idsw"}


def _tracks_parts(tracks) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(ids, boxes_xyxy, classes, scores)`` from a FrameTracks-like object or a dict with those keys."""
    get = (lambda k: tracks[k]) if isinstance(tracks, Mapping) else (lambda k: getattr(tracks, k))
    ids = np.asarray(get("ids"), dtype=np.int64).reshape(-1)
    boxes = np.asarray(get("boxes_xyxy"), dtype=np.float64).reshape(len(ids), 4)
    classes = np.asarray(get("classes"), dtype=np.int64).reshape(-1)
    try:
        scores = np.asarray(get("scores"), dtype=np.float64).reshape(-1)
    except (KeyError, AttributeError):
        scores = np.ones(len(ids))
    return ids, boxes, classes, scores


def _detection_parts(dets) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
    """``(boxes_t, prev_boxes or None, scores, classes)`` from PairedDetections (``boxes_xyxy`` (N, 2, 4), axis 1 =
    (t-1, t)), :class:`viewer.frames.FrameDetections` ((N, 4) + ``prev_boxes_xyxy``) or a dict with those keys."""
    get = (lambda k, d=None: dets.get(k, d)) if isinstance(dets, Mapping) else (lambda k, d=None: getattr(dets, k, d))
    boxes = np.asarray(get("boxes_xyxy"), dtype=np.float64)
    scores = get("scores")
    classes = get("classes")
    prev = get("prev_boxes_xyxy")
    if boxes.ndim == 3:  # (N, 2, 4) paired
        prev, boxes = boxes[:, 0, :], boxes[:, 1, :]
    boxes = boxes.reshape(-1, 4)
    n = len(boxes)
    scores = np.ones(n) if scores is None else np.asarray(scores, dtype=np.float64).reshape(-1)
    classes = np.zeros(n, np.int64) if classes is None else np.asarray(classes, dtype=np.int64).reshape(-1)
    prev = None if prev is None else np.asarray(prev, dtype=np.float64).reshape(-1, 4)
    return boxes, prev, scores, classes


def _gt_parts(gt) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(boxes_xyxy, ids, classes, ignored_xyxy)`` from a FrameAnnotations-like object or a dict."""
    get = (lambda k, d=None: gt.get(k, d)) if isinstance(gt, Mapping) else (lambda k, d=None: getattr(gt, k, d))
    boxes = np.asarray(get("boxes_xyxy"), dtype=np.float64).reshape(-1, 4)
    ids = np.asarray(get("ids"), dtype=np.int64).reshape(-1)
    classes = np.asarray(get("classes"), dtype=np.int64).reshape(-1)
    ignored = get("ignore_regions_xyxy")
    if ignored is None:
        ignored = get("ignored_xyxy", np.zeros((0, 4)))
    return boxes, ids, classes, np.asarray(ignored, dtype=np.float64).reshape(-1, 4)


def new_stream(target: Any, app_id: str, recording_id: str | None = None, cfg: ViewerConfig | None = None):
    """An ``rr.RecordingStream`` for ``target`` (see the module docstring) and the ``.rrd`` path if any."""
    if isinstance(target, rr.RecordingStream):
        return target, None
    rec = rr.RecordingStream(app_id, recording_id=recording_id or f"{app_id}-{uuid.uuid4().hex[:12]}")
    cfg = cfg or ViewerConfig()
    if not cfg.log_wall_clock:
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
    if target == "spawn":
        rec.spawn()
        return rec, None
    if target == "memory" or target is None:
        return rec, None
    path = Path(target)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec.save(path)
    return rec, path


class Recorder:
    """Logs one sequence frame by frame (``track --rrd`` live, or :func:`record_sequence` from files).

    ``target``: an ``.rrd`` path, ``"spawn"``, ``"memory"`` or an ``rr.RecordingStream``. ``name``: the
    sequence name (recording name and blueprint title). State kept across frames, and nothing else: each track's
    recent centres (trajectories), the class of each track id (event labels), cumulative FP/FN/IDSW.
    """

    def __init__(
        self,
        target: Any = "memory",
        name: str = "sequence",
        config: ViewerConfig | None = None,
        blueprint: bool = True,
        recording_id: str | None = None,
    ):
        self.config = config or ViewerConfig()
        self.name = name
        recording_id = recording_id or f"{name}-{uuid.uuid4().hex[:8]}"
        self.rec, self.path = new_stream(target, self.config.app_id, recording_id, self.config)
        self.rec.send_recording_name(name)
        self._trails: dict[int, deque] = {}
        self._ground: dict[int, deque] = {}  # id -> (frame, x, y) centres in the current frame's coordinates
        self._last_seen: dict[int, int] = {}
        self._classes: dict[int, int] = {}
        self._errors = {k: 0 for k in ERROR_SERIES}
        self._image_scale: tuple[float, float] | None = None
        self._event_kinds: list[str] = list(self.config.event_kinds)
        #: (kind, cause) -> entity path of the cause layer, logged (empty where nothing) at every frame
        self.cause_paths: dict[tuple[str, str], str] = {}
        self.frames_logged = 0
        self._closed = False
        self.rec.log(ent.ROOT, fr.annotation_context(), static=True)
        fr.log_series_styles(self.rec, COUNT_SERIES, ERROR_SERIES)
        if blueprint:
            self.rec.send_blueprint(build_blueprint(self.config, title=name), make_active=True, make_default=True)

    # ------------------------------------------------------------------------------------------------------
    def log_frame(
        self,
        frame: int,
        image: np.ndarray | None = None,
        gt: Any = None,
        detections: Any = None,
        tracks: Any = None,
        events: Any = None,
        eval_events: pd.DataFrame | None = None,
        error_causes: pd.DataFrame | None = None,
        camera_affine: np.ndarray | None = None,
    ) -> dict[str, int]:
        """Log everything of frame ``frame`` (1-based) that is given; returns the instance counts logged.

        ``image`` ``(H, W, 3)`` uint8 RGB; ``gt`` a ``FrameAnnotations`` (or dict with boxes_xyxy, ids, classes,
        ignored_xyxy); ``detections`` PairedDetections / FrameDetections; ``tracks`` FrameTracks (or dict with ids,
        boxes_xyxy, classes, scores); ``events`` this frame's tracker events (list of TrackEvent or DataFrame rows);
        ``eval_events`` this frame's evaluator events (DataFrame with ``kind`` fp/miss/idsw/match);
        ``error_causes`` this frame's attributed errors (``mttjdt.eval.attribution.attribute_errors`` rows), drawn
        under ``video/causes/<kind>/<cause>`` for every cause in :attr:`cause_paths` (set it, or
        :func:`record_sequence` does, to the causes of the whole sequence; causes first seen here are added).
        ``camera_affine`` (2, 3): the camera's motion from the previous logged frame to this one (previous pixels ->
        these) that moves the ground trails (default: ``tracks.camera_affine`` where the tracks carry one; None:
        unknown, the trails stay where they are).
        Entities not given are not logged this frame (so a live recording without GT simply has no GT).
        """
        if self._closed:
            raise RuntimeError("Recorder.log_frame after close()")
        cfg = self.config
        rec = self.rec
        rec.set_time(ent.TIMELINE, sequence=int(frame))
        out: dict[str, int] = {}
        if image is not None:
            archetype, scale = fr.prepare_image(image, cfg)
            if scale != self._image_scale:
                fr.log_image_transform(rec, scale)
                self._image_scale = scale
            rec.log(ent.IMAGE, archetype)
            out["image"] = 1
        if gt is not None:
            boxes, ids, classes, ignored = _gt_parts(gt)
            out["gt"] = fr.log_gt(rec, boxes, ids, classes, cfg)
            out["ignored"] = fr.log_ignored(rec, ignored, cfg)
            fr.log_scalar(rec, ent.count_path("gt"), out["gt"])
        if detections is not None:
            boxes, prev, scores, classes = _detection_parts(detections)
            out["detections"] = fr.log_detections(rec, boxes, scores, classes, prev, cfg)
            fr.log_scalar(rec, ent.count_path("detections"), out["detections"])
        if tracks is not None:
            ids, boxes, classes, scores = _tracks_parts(tracks)
            for i, c in zip(ids, classes):
                self._classes[int(i)] = int(c)
            out["tracks"] = fr.log_tracks(rec, ids, boxes, classes, scores, cfg)
            if camera_affine is None:
                camera_affine = getattr(tracks, "camera_affine", None)
            out["trajectories"] = self._log_trajectories(int(frame), ids, boxes, camera_affine)
            fr.log_scalar(rec, ent.count_path("tracks"), out["tracks"])
        if events is not None:
            df = fr.events_frame(events)
            for k in df["kind"].unique():
                if k not in self._event_kinds:
                    self._event_kinds.append(k)
            counts = fr.log_tracker_events(rec, df, self._event_kinds, self._classes, cfg)
            out.update({f"event:{k}": v for k, v in counts.items()})
        if eval_events is not None:
            df = fr.eval_events_frame(eval_events)
            counts = fr.log_eval_errors(rec, df, cfg)
            for kind, series in _ERROR_SERIES_OF_KIND.items():
                self._errors[series] += int((df["kind"] == kind).sum())
            for series, value in self._errors.items():
                fr.log_scalar(rec, ent.error_count_path(series), value)
            out.update({f"error:{k}": v for k, v in counts.items()})
        if error_causes is not None:
            for k, c in zip(error_causes["kind"].astype(str), error_causes["cause"].astype(str)):
                self.cause_paths.setdefault((k, c), ent.cause_path(k, c))
            counts = fr.log_error_causes(rec, error_causes, self.cause_paths, cfg)
            out.update({f"cause:{k}": v for k, v in counts.items()})
        self.frames_logged += 1
        return out

    def _log_trajectories(self, frame: int, ids: np.ndarray, boxes: np.ndarray,
                          camera_affine: np.ndarray | None = None) -> int:
        length = self.config.trajectory_length
        centers = np.stack([(boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2], axis=1) if len(ids) else np.zeros((0, 2))
        stores = [(self._trails, ent.TRAJECTORIES)]
        if self.config.ground_trails:
            if camera_affine is not None and self._ground:
                a = np.asarray(camera_affine, dtype=np.float64).reshape(2, 3)  # (2, 3) previous -> current pixels
                for i, trail in self._ground.items():
                    pts = np.array([(x, y) for (_, x, y) in trail]).reshape(-1, 2)  # (L, 2)
                    moved = pts @ a[:, :2].T + a[:, 2]
                    self._ground[i] = deque(((t, float(x), float(y)) for (t, _, _), (x, y) in zip(trail, moved)),
                                            maxlen=length)
            stores.append((self._ground, ent.TRAJECTORIES_GROUND))
        for i, c in zip(ids, centers):
            for store, _ in stores:
                store.setdefault(int(i), deque(maxlen=length)).append((frame, float(c[0]), float(c[1])))
            self._last_seen[int(i)] = frame
        # forget tracks not seen within the trajectory window; drop points older than the window
        for i in [i for i, t in self._last_seen.items() if frame - t >= length]:
            del self._last_seen[i]
            for store, _ in stores:
                store.pop(i, None)
        n = 0
        for store, entity in stores:
            strips, strip_ids = [], []
            for i, trail in store.items():
                pts = [(x, y) for (t, x, y) in trail if frame - t < length]
                if len(pts) >= 2:
                    strips.append(np.asarray(pts))
                    strip_ids.append(i)
            n = fr.log_trajectories(self.rec, strips, strip_ids, self.config, entity)
        return n

    # ------------------------------------------------------------------------------------------------------
    def notebook_show(self, width: int | None = None, height: int | None = None) -> None:
        """Show this recording in a Jupyter notebook (rerun-notebook widget)."""
        self.rec.notebook_show(width=width, height=height, blueprint=build_blueprint(self.config, title=self.name))

    def flush(self) -> None:
        self.rec.flush()

    def close(self) -> Path | None:
        """Flush and finish the recording; returns the ``.rrd`` path (None for spawn/memory targets)."""
        if not self._closed:
            self.rec.flush()
            if self.path is not None:
                self.rec.disconnect()
            self._closed = True
        return self.path

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class LiveRecorder:
    """Records while tracking, one Rerun recording per sequence (``mttjdt track --rrd FILE``).

    Use :meth:`on_frame` as the ``on_frame`` callback of :func:`mttjdt.infer.stream.track_sources` (it starts a
    new recording whenever the source changes, and logs the source's ground truth when it is a VisDrone sequence
    with annotations), or call :meth:`start_sequence` / :meth:`log_frame` yourself. ``target``: an ``.rrd`` path
    (several sequences end up as several recordings in that one file, merged with ``rerun rrd merge`` at
    :meth:`close`), ``"spawn"`` (a native viewer, live) or ``"memory"``. The evaluator's errors need the whole
    sequence; add them afterwards with ``mttjdt view``.
    """

    def __init__(self, target: Any = "memory", name: str | None = None, config: ViewerConfig | None = None):
        self.target = target
        self.config = config or ViewerConfig()
        self._current: Recorder | None = None
        self._current_name: str | None = None
        self._annotations = None
        self._parts: list[Path] = []
        self._closed = False
        self.paths: list[Path] = []
        if name is not None:
            self.start_sequence(name)

    @property
    def path(self) -> Path | None:
        return Path(self.target) if isinstance(self.target, (str, Path)) and self.target not in ("spawn", "memory") else None

    def _part_path(self, index: int) -> Path:
        final = self.path
        return final.with_name(f".{final.name}.part{index}")

    def start_sequence(self, name: str, sequence: Any = None) -> Recorder:
        """Finish the current sequence's recording (if any) and start one for ``name``. ``sequence``: a
        ``VisDroneSequence`` whose annotations (if any) are logged as GT frame by frame."""
        if self._closed:
            raise RuntimeError("LiveRecorder.start_sequence after close()")
        if self._current is not None:
            self._current.close()
        target: Any = self.target
        if self.path is not None:
            target = self._part_path(len(self._parts))
            self._parts.append(target)
        self._current = Recorder(target, name=name, config=self.config)
        self._current_name = name
        self._annotations = None
        if sequence is not None and getattr(sequence, "annotation_path", None) is not None:
            self._annotations = sequence.annotations()
        return self._current

    def log_frame(self, frame: int, image=None, gt=None, detections=None, tracks=None, events=None,
                  eval_events=None) -> dict[str, int]:
        """:meth:`Recorder.log_frame` on the current sequence (GT from its annotations when ``gt`` is None)."""
        if self._closed:
            raise RuntimeError("LiveRecorder.log_frame after close()")
        if self._current is None:
            self.start_sequence("live")
        if gt is None and self._annotations is not None:
            gt = self._annotations.frame(int(frame))
        return self._current.log_frame(frame, image, gt=gt, detections=detections, tracks=tracks, events=events,
                                       eval_events=eval_events)

    def on_frame(self, source: Any, image: np.ndarray, out: Any) -> None:
        """Callback of ``track_sources``: ``source`` a FrameSource (``.name``; ``.sequence`` for
        GT), ``out`` a FrameOutput (``.frame``, ``.detections``, ``.tracks`` with ``.events``)."""
        name = getattr(source, "name", "live")
        if name != self._current_name:
            seq = getattr(source, "sequence", None)
            self.start_sequence(name, seq)
        tracks = out.tracks
        self.log_frame(out.frame, image, detections=out.detections, tracks=tracks,
                       events=getattr(tracks, "events", None))

    def close(self) -> Path | None:
        """Finish; with a file target, write the final ``.rrd`` (one recording per sequence) and return its path."""
        if self._closed:
            return self.path
        self._closed = True
        if self._current is not None:
            self._current.close()
        final = self.path
        if final is None or not self._parts:
            return final
        final.parent.mkdir(parents=True, exist_ok=True)
        if len(self._parts) == 1:
            self._parts[0].replace(final)
        else:
            merge_rrds(self._parts, final)
            for p in self._parts:
                p.unlink(missing_ok=True)
        return final

    def __enter__(self) -> "LiveRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def merge_rrds(parts: list[Path], out: Path) -> Path:
    """``rerun rrd merge`` of several recordings into one file (each keeps its own recording id)."""
    import subprocess

    from viewer.web import rerun_executable

    res = subprocess.run([rerun_executable(), "rrd", "merge", *map(str, parts), "-o", str(out)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"rerun rrd merge failed: {res.stderr.strip().splitlines()[-1:]}")
    return out


def _group_rows(rows: np.ndarray) -> dict[int, np.ndarray]:
    rows = np.asarray(rows, dtype=np.float64)
    if rows.size == 0:
        return {}
    rows = rows.reshape(len(rows), -1)
    order = np.argsort(rows[:, 0], kind="stable")
    rows = rows[order]
    frames = rows[:, 0].astype(np.int64)
    bounds = np.flatnonzero(np.diff(frames)) + 1
    return {int(c[0, 0]): c for c in np.split(rows, bounds)}


def result_rows_to_tracks(rows: np.ndarray) -> dict:
    """Result rows ``(M', >=8)`` of one frame (``frame,id,x,y,w,h,score,category``) -> tracks dict (xyxy)."""
    rows = np.asarray(rows, dtype=np.float64)
    rows = rows.reshape(0, 10) if rows.size == 0 else rows.reshape(-1, rows.shape[-1])  # (M', C), C >= 8
    boxes = rows[:, 2:6].copy()
    boxes[:, 2] += boxes[:, 0]
    boxes[:, 3] += boxes[:, 1]
    return {"ids": rows[:, 1].astype(np.int64), "boxes_xyxy": boxes, "scores": rows[:, 6], "classes": rows[:, 7].astype(np.int64)}


def _per_frame(df: pd.DataFrame | None) -> dict[int, pd.DataFrame]:
    if df is None or len(df) == 0:
        return {}
    return {int(t): g for t, g in df.groupby("frame", sort=True)}


def _dets_by_frame(dets) -> dict[int, Any]:
    if dets is None:
        return {}
    if isinstance(dets, Mapping):
        return {int(k): v for k, v in dets.items()}
    return {int(t): d for t, d in dets}


def camera_motion_from_files(prev_tracks_xyxy: np.ndarray, detections: Any) -> np.ndarray | None:
    """The camera's motion into a frame read off the chain from files: the result boxes of the previous frame
    (``(T, 4)``) linked to this frame's detections through their paired boxes
    (:func:`mttjdt.tracking.chain_motion.chain_camera_motion`, with the tracker's default link thresholds); None
    without paired boxes or with too few sure links. The result boxes are Kalman posteriors, not detections, so this
    is a little noisier than the tracker's own estimate."""
    from mttjdt.tracking.chain_motion import chain_camera_motion
    from mttjdt.tracking.config import TrackerConfig

    boxes, prev, _, _ = _detection_parts(detections)
    if prev is None:
        return None
    c = TrackerConfig()
    return chain_camera_motion(np.asarray(prev_tracks_xyxy, dtype=np.float64).reshape(-1, 4), boxes, prev,
                               c.chain_motion_min_iou, c.chain_motion_min_links, c.chain_motion_outlier,
                               c.chain_motion_max_scale, c.iou_plus_one)


def record_sequence(
    target: Any,
    sequence: Any,
    result_rows: np.ndarray | None,
    events_df: pd.DataFrame | None = None,
    eval_events_df: pd.DataFrame | None = None,
    dets: Mapping[int, Any] | Iterable[tuple[int, Any]] | None = None,
    error_causes_df: pd.DataFrame | None = None,
    config: ViewerConfig = ViewerConfig(),
    gt: bool = True,
    frames: Iterable[int] | None = None,
) -> Path | None:
    """Record one sequence from files into ``target`` (an ``.rrd`` path, ``"spawn"``, ``"memory"``, a stream).

    ``sequence``: a ``VisDroneSequence`` (``.name``, ``.num_frames``, ``.image(t)``, ``.annotations()``, which
    may be absent). ``result_rows`` ``(M, 10)`` as :func:`mttjdt.data.visdrone.read_result_rows` gives (or None);
    ``events_df`` tracker events (``events_to_frame``); ``eval_events_df`` evaluator events (``event_log``);
    ``dets`` per-frame paired detections (``{frame: PairedDetections}`` or ``load_detection_cache``'s list);
    ``error_causes_df`` the sequence's attributed errors (``mttjdt analyze --errors``' ``errors.csv`` rows of this
    sequence), one entity per cause under ``video/causes/``.
    ``gt``: log the ground truth when the sequence has it. ``frames``: the frames to record (default: all, or
    ``config.max_frames`` from the first). Returns the ``.rrd`` path (None for other targets).
    """
    rows_by_frame = _group_rows(result_rows) if result_rows is not None else None
    events_by_frame = _per_frame(fr.events_frame(events_df)) if events_df is not None else None
    errors_by_frame = _per_frame(fr.eval_events_frame(eval_events_df)) if eval_events_df is not None else None
    dets_by_frame = _dets_by_frame(dets) if dets is not None else None
    causes_by_frame = no_causes = None
    if error_causes_df is not None:
        missing = {"frame", "kind", "cause", "x1", "y1", "x2", "y2"} - set(error_causes_df.columns)
        if missing:
            raise ValueError(f"error_causes_df: missing columns {sorted(missing)} (expected analyze --errors' errors.csv)")
        causes_by_frame = _per_frame(error_causes_df)
        no_causes = error_causes_df.iloc[:0]
    annotations = None
    if gt and getattr(sequence, "annotation_path", None) is not None:
        annotations = sequence.annotations()
    if frames is None:
        n = sequence.num_frames if config.max_frames is None else min(sequence.num_frames, config.max_frames)
        frames = range(1, n + 1)
    empty = np.zeros((0, 10))
    no_events, no_errors = fr.events_frame(None), fr.eval_events_frame(None)
    no_dets = fr.FrameDetections(np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64))
    recorder = Recorder(target, name=sequence.name, config=config, recording_id=None)
    if error_causes_df is not None:
        for k, c in sorted(set(zip(error_causes_df["kind"].astype(str), error_causes_df["cause"].astype(str)))):
            recorder.cause_paths[(k, c)] = ent.cause_path(k, c)
    with recorder:
        prev_t, prev_tracks = None, None
        for t in frames:
            tracks = result_rows_to_tracks(rows_by_frame.get(t, empty)) if rows_by_frame is not None else None
            camera = None  # the ground trails' motion: read off the result boxes of t-1 and the paired detections
            if (config.ground_trails and tracks is not None and dets_by_frame is not None and prev_t == t - 1
                    and t in dets_by_frame):
                camera = camera_motion_from_files(prev_tracks["boxes_xyxy"], dets_by_frame[t])
            prev_t, prev_tracks = t, tracks
            recorder.log_frame(
                t,
                image=sequence.image(t),
                gt=annotations.frame(t) if annotations is not None else None,
                detections=dets_by_frame.get(t, no_dets) if dets_by_frame is not None else None,
                tracks=tracks,
                events=events_by_frame.get(t, no_events) if events_by_frame is not None else None,
                eval_events=errors_by_frame.get(t, no_errors) if errors_by_frame is not None else None,
                error_causes=causes_by_frame.get(t, no_causes) if causes_by_frame is not None else None,
                camera_affine=camera,
            )
    return recorder.path

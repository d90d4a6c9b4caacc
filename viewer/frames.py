"""Per-frame logging functions: plain arrays and DataFrames in, ``rec.log`` calls out.

Each function logs one entity (see :mod:`viewer.entities`) on the recording stream ``rec`` at the time already
set on it. They hold no state; :class:`viewer.recording.Recorder` keeps what spans frames (trajectories,
cumulative error counts). Boxes are ``(N, 4)`` ``xyxy`` arrays in original image pixels; category ids are VisDrone
ids 1..10 (0 = ignored region, 11 = others).

Shape legend: N boxes, K ignored regions, E events of one frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import rerun as rr

from mttjdt.data.categories import CATEGORY_COLORS, CATEGORY_NAMES, IGNORED_CATEGORY
from viewer import entities as ent
from viewer.colors import id_colors
from viewer.config import ViewerConfig

XYXY = rr.Box2DFormat.XYXY
#: Colour of ignored regions (the category-0 colour of the annotation context).
IGNORED_COLOR = CATEGORY_COLORS[IGNORED_CATEGORY]
#: Colours of the evaluator's errors (RGB): FP red, miss orange, ID switch magenta.
ERROR_COLORS = {"fp": (255, 40, 40), "miss": (255, 160, 0), "idsw": (255, 0, 255)}
ERROR_FALLBACK_COLOR = (255, 255, 255)
#: Colours of the tracker's events.
EVENT_COLORS = {
    "born": (0, 255, 120),
    "matched": (200, 200, 200),
    "recovered_low": (0, 200, 255),
    "chain_linked": (255, 255, 0),
    "lost": (255, 90, 90),
    "refound": (120, 255, 255),
    "removed": (140, 140, 140),
}
EVENT_FALLBACK_COLOR = (255, 255, 255)
#: Colour of the t-1 -> t arrows and the paired previous-frame boxes.
PAIR_COLOR = (255, 255, 255)

EVENT_COLUMNS = ("frame", "track_id", "kind", "score", "x1", "y1", "x2", "y2", "detail")
EVAL_EVENT_COLUMNS = ("frame", "kind", "gt_id", "track_id", "prev_track_id", "category", "x1", "y1", "x2", "y2", "iou")


def category_label(category: int) -> str:
    c = int(category)
    return CATEGORY_NAMES[c] if 0 <= c < len(CATEGORY_NAMES) else f"class{c}"


def id_labels(ids, classes) -> list[str]:
    """``class#id`` labels, e.g. ``car#12``."""
    return [f"{category_label(c)}#{int(i)}" for i, c in zip(np.asarray(ids).reshape(-1), np.asarray(classes).reshape(-1))]


def _boxes(boxes, name: str) -> np.ndarray:
    arr = np.asarray(boxes, dtype=np.float32)
    if arr.size == 0:
        return np.zeros((0, 4), dtype=np.float32)
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"{name}: expected (N, 4) xyxy boxes, got shape {arr.shape}")
    return arr


def _centers(boxes_xyxy: np.ndarray) -> np.ndarray:
    return np.stack([(boxes_xyxy[:, 0] + boxes_xyxy[:, 2]) / 2, (boxes_xyxy[:, 1] + boxes_xyxy[:, 3]) / 2], axis=1)


def annotation_context() -> rr.AnnotationContext:
    """The 12 VisDrone categories (ids 0..11) with their names and colours."""
    return rr.AnnotationContext(
        [
            rr.ClassDescription(info=rr.AnnotationInfo(id=i, label=name, color=CATEGORY_COLORS[i]))
            for i, name in enumerate(CATEGORY_NAMES)
        ]
    )


# ----------------------------------------------------------------------------------------------------- image


def prepare_image(image: np.ndarray, cfg: ViewerConfig):
    """Downscale (longer side <= ``cfg.max_image_side``) and encode an ``(H, W, 3)`` uint8 RGB frame.

    Returns ``(archetype, scale)`` where ``scale = original / stored`` along each axis ``(sx, sy)``.
    """
    import cv2

    img = np.asarray(image)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or img.dtype != np.uint8:
        raise ValueError(f"image: expected (H, W, 3) uint8 RGB, got shape {img.shape} dtype {img.dtype}")
    img = img[:, :, :3]
    h, w = img.shape[:2]
    side = max(h, w)
    if cfg.max_image_side and side > cfg.max_image_side:
        f = cfg.max_image_side / side
        new_w, new_h = max(1, int(round(w * f))), max(1, int(round(h * f)))
        img = cv2.resize(img, (new_w, new_h), interpolation=cv2.INTER_AREA)
    scale = (w / img.shape[1], h / img.shape[0])
    if cfg.image_encoding == "jpeg":
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, cfg.jpeg_quality])
        if not ok:  # pragma: no cover - cv2 fails only on invalid arrays, checked above
            raise ValueError("image: JPEG encoding failed")
        return rr.EncodedImage(contents=buf.tobytes(), media_type="image/jpeg", draw_order=cfg.draw_order_image), scale
    return rr.Image(np.ascontiguousarray(img), color_model="RGB", draw_order=cfg.draw_order_image), scale


def log_image_transform(rec: rr.RecordingStream, scale: tuple[float, float]) -> None:
    """Static transform of ``video/image``: stored pixels -> original pixels (a 2D scale)."""
    rec.log(ent.IMAGE, rr.Transform3D(scale=[float(scale[0]), float(scale[1]), 1.0]), static=True)


# -------------------------------------------------------------------------------------------------- boxes


def log_ignored(rec: rr.RecordingStream, ignored_xyxy, cfg: ViewerConfig) -> int:
    boxes = _boxes(ignored_xyxy, "ignored_xyxy")  # (K, 4)
    rec.log(
        ent.IGNORED,
        rr.Boxes2D(
            array=boxes,
            array_format=XYXY,
            class_ids=np.full(len(boxes), IGNORED_CATEGORY),
            colors=np.tile(np.asarray(IGNORED_COLOR, dtype=np.uint8), (len(boxes), 1)),
            radii=cfg.gt_box_radius,
            draw_order=cfg.draw_order_ignored,
        ),
    )
    return len(boxes)


def log_gt(rec: rr.RecordingStream, boxes_xyxy, ids, classes, cfg: ViewerConfig) -> int:
    """Ground truth boxes coloured by category (annotation context), labels ``class#id``."""
    boxes = _boxes(boxes_xyxy, "gt boxes_xyxy")  # (N, 4)
    ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    classes = np.asarray(classes, dtype=np.int64).reshape(-1)
    rec.log(
        ent.GT,
        rr.Boxes2D(
            array=boxes,
            array_format=XYXY,
            class_ids=classes,
            labels=id_labels(ids, classes),
            show_labels=cfg.show_gt_labels,
            radii=cfg.gt_box_radius,
            draw_order=cfg.draw_order_gt,
        ),
    )
    return len(boxes)


def log_detections(rec: rr.RecordingStream, boxes_xyxy, scores, classes, prev_boxes_xyxy, cfg: ViewerConfig) -> int:
    """Detections at t, their paired boxes at t-1 (when given) and arrows t-1 -> t (centre to centre)."""
    boxes = _boxes(boxes_xyxy, "detection boxes_xyxy")  # (N, 4)
    n = len(boxes)
    scores = np.asarray(scores, dtype=np.float64).reshape(-1) if scores is not None else np.ones(n)
    classes = np.asarray(classes, dtype=np.int64).reshape(-1) if classes is not None else np.zeros(n, np.int64)
    labels = [f"{category_label(c)} {s:.2f}" for c, s in zip(classes, scores)]
    rec.log(
        ent.DETECTIONS,
        rr.Boxes2D(
            array=boxes,
            array_format=XYXY,
            class_ids=classes,
            labels=labels,
            show_labels=cfg.show_detection_labels,
            radii=cfg.box_radius,
            draw_order=cfg.draw_order_detections,
        ),
    )
    prev = _boxes(prev_boxes_xyxy, "prev_boxes_xyxy") if prev_boxes_xyxy is not None else np.zeros((0, 4), np.float32)
    if len(prev) not in (0, n):
        raise ValueError(f"prev_boxes_xyxy: expected {n} paired boxes (one per detection), got {len(prev)}")
    rec.log(
        ent.DETECTIONS_PREV,
        rr.Boxes2D(
            array=prev,
            array_format=XYXY,
            class_ids=classes[: len(prev)],
            labels=labels[: len(prev)],
            show_labels=False,
            radii=cfg.box_radius / 2,
            draw_order=cfg.draw_order_detections,
        ),
    )
    origins = _centers(prev) if len(prev) else np.zeros((0, 2), np.float32)
    vectors = _centers(boxes) - origins if len(prev) else np.zeros((0, 2), np.float32)
    rec.log(
        ent.DETECTION_ARROWS,
        rr.Arrows2D(
            origins=origins,
            vectors=vectors,
            class_ids=classes[: len(prev)],
            radii=cfg.arrow_radius,
            draw_order=cfg.draw_order_detections,
        ),
    )
    return n


def log_tracks(rec: rr.RecordingStream, ids, boxes_xyxy, classes, scores, cfg: ViewerConfig) -> int:
    """Tracks: one stable colour per id (:func:`viewer.colors.id_color`), labels ``class#id``."""
    boxes = _boxes(boxes_xyxy, "track boxes_xyxy")  # (N, 4)
    ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    classes = np.asarray(classes, dtype=np.int64).reshape(-1)
    if not len(ids) == len(boxes) == len(classes):
        raise ValueError(f"tracks: expected equal lengths, got ids={len(ids)} boxes={len(boxes)} classes={len(classes)}")
    rec.log(
        ent.TRACKS,
        rr.Boxes2D(
            array=boxes,
            array_format=XYXY,
            colors=id_colors(ids),
            labels=id_labels(ids, classes),
            show_labels=cfg.show_track_labels,
            class_ids=classes,
            radii=cfg.box_radius,
            draw_order=cfg.draw_order_tracks,
        ),
    )
    return len(boxes)


def log_trajectories(rec: rr.RecordingStream, strips: list[np.ndarray], ids, cfg: ViewerConfig,
                     entity: str = ent.TRAJECTORIES) -> int:
    """Line strips ``(L_i, 2)`` of track centres, one colour per id, at ``entity`` (raw or ground trails)."""
    ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    rec.log(
        entity,
        rr.LineStrips2D(
            [np.asarray(s, dtype=np.float32) for s in strips],
            colors=id_colors(ids),
            radii=cfg.trajectory_radius,
            draw_order=cfg.draw_order_trajectories,
        ),
    )
    return len(strips)


# ------------------------------------------------------------------------------------------------- events


def events_frame(events) -> pd.DataFrame:
    """Tracker events as a DataFrame with :data:`EVENT_COLUMNS`: from a DataFrame (``events_to_frame``), a CSV
    path, or a list of event objects with those attributes (``TrackEvent``: ``box_xyxy`` instead of x1..y2)."""
    if events is None:
        return pd.DataFrame({c: pd.Series(dtype=float) for c in EVENT_COLUMNS})
    if isinstance(events, pd.DataFrame):
        df = events
    elif isinstance(events, (str, bytes)) or hasattr(events, "__fspath__"):
        df = pd.read_csv(events)
    else:
        rows = []
        for e in events:
            box = getattr(e, "box_xyxy", None)
            box = np.full(4, np.nan) if box is None else np.asarray(box, dtype=np.float64).reshape(4)
            rows.append(
                {
                    "frame": int(e.frame),
                    "track_id": int(e.track_id),
                    "kind": str(e.kind),
                    "score": float(np.nan if getattr(e, "score", None) is None else e.score),
                    "x1": box[0],
                    "y1": box[1],
                    "x2": box[2],
                    "y2": box[3],
                    "detail": "" if getattr(e, "detail", None) is None else str(e.detail),
                }
            )
        df = pd.DataFrame(rows, columns=list(EVENT_COLUMNS))
    missing = [c for c in ("frame", "track_id", "kind") if c not in df.columns]
    if missing:
        raise ValueError(f"tracker events: missing columns {missing}; expected {EVENT_COLUMNS}")
    if all(c in df.columns for c in EVENT_COLUMNS):
        return df  # already complete: no copy (called once per frame)
    df = df.copy()
    for c in EVENT_COLUMNS:
        if c not in df.columns:
            df[c] = "" if c == "detail" else np.nan
    return df


def eval_events_frame(events) -> pd.DataFrame:
    """Evaluator events (``mttjdt.eval.event_log``) as a DataFrame with :data:`EVAL_EVENT_COLUMNS`."""
    if events is None:
        return pd.DataFrame({c: pd.Series(dtype=float) for c in EVAL_EVENT_COLUMNS})
    df = pd.read_csv(events) if not isinstance(events, pd.DataFrame) else events
    missing = [c for c in ("frame", "kind") if c not in df.columns]
    if missing:
        raise ValueError(f"evaluator events: missing columns {missing}; expected {EVAL_EVENT_COLUMNS}")
    if all(c in df.columns for c in EVAL_EVENT_COLUMNS):
        return df
    df = df.copy()
    for c in EVAL_EVENT_COLUMNS:
        if c not in df.columns:
            df[c] = np.nan
    return df


def _fmt_id(v) -> str:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return "?"
    return str(int(f)) if np.isfinite(f) and f >= 0 else "?"


def _columns(df: pd.DataFrame, names) -> dict[str, np.ndarray]:
    """Columns as numpy arrays (one conversion per frame, not one pandas call per event)."""
    return {n: df[n].to_numpy() for n in names}


def _xyxy(cols: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``(E, 4)`` float boxes and the ``(E,)`` mask of rows with a finite box."""
    boxes = np.stack([np.asarray(cols[k], dtype=np.float64) for k in ("x1", "y1", "x2", "y2")], axis=1).reshape(-1, 4)
    return boxes, np.isfinite(boxes).all(axis=1)


def _log_boxes(rec, path: str, boxes: np.ndarray, labels: list[str], color, cfg: ViewerConfig, radius: float,
               draw_order: float) -> None:
    rec.log(
        path,
        rr.Boxes2D(
            array=boxes.astype(np.float32).reshape(-1, 4),
            array_format=XYXY,
            labels=labels,
            show_labels=cfg.show_event_labels,
            colors=np.tile(np.asarray(color, dtype=np.uint8), (len(boxes), 1)),
            radii=radius,
            draw_order=draw_order,
        ),
    )


def log_tracker_events(
    rec: rr.RecordingStream, frame_events: pd.DataFrame, kinds, classes_by_id: dict | None, cfg: ViewerConfig
) -> dict[str, int]:
    """One ``video/events/<kind>`` entity per kind (every kind in ``kinds`` is logged, empty if absent).

    Events without a finite box are not drawn. Kinds in ``cfg.text_log_event_kinds`` (and kinds the config does
    not know) also go to ``log/events``, one line each. Returns ``{kind: number of events}`` for this frame.
    """
    cols = _columns(frame_events, ("track_id", "kind", "score", "x1", "y1", "x2", "y2", "detail"))
    all_boxes, all_finite = _xyxy(cols)
    ev_kinds = cols["kind"].astype(str)
    classes_by_id = classes_by_id or {}
    counts: dict[str, int] = {}
    for kind in list(dict.fromkeys([*kinds, *ev_kinds.tolist()])):
        sel = np.flatnonzero(ev_kinds == kind)
        labels = []
        for tid, score in zip(cols["track_id"][sel], cols["score"][sel]):
            cls = classes_by_id.get(int(tid))
            who = f"{category_label(cls)}#{int(tid)}" if cls is not None else f"#{int(tid)}"
            score = float(score) if score is not None else float("nan")
            labels.append(f"{kind} {who} s={score:.2f}" if np.isfinite(score) else f"{kind} {who}")
        finite = all_finite[sel]
        _log_boxes(rec, ent.event_path(kind), all_boxes[sel][finite], [l for l, f in zip(labels, finite) if f],
                   EVENT_COLORS.get(kind, EVENT_FALLBACK_COLOR), cfg, cfg.event_box_radius, cfg.draw_order_events)
        counts[kind] = len(sel)
        if kind in cfg.event_kinds and kind not in cfg.text_log_event_kinds:
            continue
        for label, detail in zip(labels, cols["detail"][sel]):
            extra = f" ({detail})" if isinstance(detail, str) and detail and detail != "nan" else ""
            rec.log(ent.EVENT_LOG, rr.TextLog(label + extra, level=rr.TextLogLevel.INFO))
    return counts


def log_eval_errors(rec: rr.RecordingStream, frame_events: pd.DataFrame, cfg: ViewerConfig) -> dict[str, int]:
    """``video/errors/{fp,miss,idsw}`` boxes for this frame (empty where none); returns counts per kind.

    An ID switch is labelled ``gt#<gt_id> <prev_track_id>-><track_id>`` and also written to ``log/errors``.
    """
    cols = _columns(frame_events, ("frame", "kind", "gt_id", "track_id", "prev_track_id", "category",
                                   "x1", "y1", "x2", "y2"))
    all_boxes, all_finite = _xyxy(cols)
    ev_kinds = cols["kind"].astype(str)
    counts: dict[str, int] = {}
    for kind in cfg.error_kinds:
        sel = np.flatnonzero(ev_kinds == kind)
        if kind == "idsw":
            labels = [f"gt#{_fmt_id(a)} {_fmt_id(b)}->{_fmt_id(c)}"
                      for a, b, c in zip(cols["gt_id"][sel], cols["prev_track_id"][sel], cols["track_id"][sel])]
            for label, t in zip(labels, cols["frame"][sel]):
                rec.log(ent.ERROR_LOG, rr.TextLog(f"frame {int(t)}: ID switch {label}", level=rr.TextLogLevel.WARN))
        elif kind == "miss":
            labels = [f"miss {category_label(int(c)) if np.isfinite(float(c)) else ''}#{_fmt_id(a)}"
                      for a, c in zip(cols["gt_id"][sel], cols["category"][sel])]
        else:
            labels = [f"{kind} #{_fmt_id(b)}" for b in cols["track_id"][sel]]
        finite = all_finite[sel]
        _log_boxes(rec, ent.error_path(kind), all_boxes[sel][finite], [l for l, f in zip(labels, finite) if f],
                   ERROR_COLORS.get(kind, ERROR_FALLBACK_COLOR), cfg, cfg.event_box_radius, cfg.draw_order_errors)
        counts[kind] = len(sel)
    return counts


#: Colours of the error kinds in the cause layer (``video/causes/<kind>/...``).
CAUSE_COLORS = {"FN": ERROR_COLORS["miss"], "FP": ERROR_COLORS["fp"], "IDSW": ERROR_COLORS["idsw"]}


def log_error_causes(rec: rr.RecordingStream, frame_errors: pd.DataFrame, paths: dict[tuple[str, str], str],
                     cfg: ViewerConfig) -> dict[str, int]:
    """``video/causes/<kind>/<cause>`` boxes for this frame: every path of ``paths`` ((kind, cause) -> entity path,
    the causes of the whole sequence) is logged, empty where the frame has no error of that cause. ``frame_errors``:
    this frame's rows of ``mttjdt.eval.attribution.attribute_errors`` (kind, cause, gt_id, track_id, box, detail).
    Returns counts per path."""
    counts: dict[str, int] = {}
    if len(frame_errors):
        boxes_all = frame_errors[["x1", "y1", "x2", "y2"]].to_numpy(dtype=np.float64)  # (N, 4)
        kinds = frame_errors["kind"].astype(str).to_numpy()
        causes = frame_errors["cause"].astype(str).to_numpy()
    for (kind, cause), path in paths.items():
        if len(frame_errors):
            sel = np.flatnonzero((kinds == kind) & (causes == cause))
        else:
            sel = np.zeros(0, dtype=np.int64)
        boxes = boxes_all[sel] if len(sel) else np.zeros((0, 4))
        finite = np.isfinite(boxes).all(axis=1)
        labels = []
        for i in sel[finite]:
            r = frame_errors.iloc[int(i)]
            who = f"gt#{_fmt_id(r['gt_id'])}" if kind != "FP" else f"#{_fmt_id(r['track_id'])}"
            labels.append(f"{kind} {cause} {who}")
        _log_boxes(rec, path, boxes[finite], labels, CAUSE_COLORS.get(kind, ERROR_FALLBACK_COLOR), cfg,
                   cfg.event_box_radius, cfg.draw_order_errors)
        counts[path] = int(finite.sum())
    return counts


# ------------------------------------------------------------------------------------------------ scalars


def log_series_styles(rec: rr.RecordingStream, counts: tuple[str, ...], errors: tuple[str, ...]) -> None:
    """Static series names (and colours for the error lines)."""
    for name in counts:
        rec.log(ent.count_path(name), rr.SeriesLines(names=name), static=True)
    err_colors = {"fp": ERROR_COLORS["fp"], "fn": ERROR_COLORS["miss"], "idsw": ERROR_COLORS["idsw"]}
    for name in errors:
        rec.log(
            ent.error_count_path(name),
            rr.SeriesLines(names=f"cumulative {name.upper()}", colors=[err_colors.get(name, ERROR_FALLBACK_COLOR)]),
            static=True,
        )


def log_scalar(rec: rr.RecordingStream, path: str, value: float) -> None:
    rec.log(path, rr.Scalars(float(value)))


@dataclass(frozen=True)
class FrameDetections:
    """Detections of one frame as the viewer takes them: ``(N, 4)`` boxes at t, ``(N, 4)`` paired boxes at t-1
    (or None), ``(N,)`` scores, ``(N,)`` VisDrone category ids."""

    boxes_xyxy: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    prev_boxes_xyxy: np.ndarray | None = None

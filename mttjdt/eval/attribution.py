"""Why each error happened: a cause for every miss (FN), false positive (FP) and ID switch (IDSW) of an evaluation,
on top of the evaluator's event log (:func:`mttjdt.eval.event_log`, the same matching the metrics count).

Every error gets exactly one cause, the first rule below that holds, so the causes of a kind sum to the evaluator's
total of that kind. The evidence besides the ground truth and the results is optional (:class:`SequenceEvidence`);
a rule whose evidence is missing is skipped, and the causes that need it say so in their name.

**FN** (a ground-truth box no result box matched), at frame t:

1. ``wrong_class`` - paired with a ``wrong_class`` false positive (below): an unmatched result box of another
   class covers it (IoU >= the match threshold), so relabelling that box fixes both;
2. ``mislocalised`` - paired with a ``mislocalised`` false positive: an unmatched result box of its class
   overlaps it, ``mislocalised_iou <= IoU <`` match, so moving that box onto it fixes both;
3. with the tracker's input detections at t (``detections``): one of its class covers it, and
   ``below_threshold`` - its score is under the tracker's lowest threshold; else ``birth_delay`` - the object was
   never matched before t (its track was not yet confirmed, or never was); else ``lost_track`` - it was matched
   before and its track was lost or removed and not re-associated;
4. with the network's candidates before suppression and thresholds (``candidates``): one of its class covers it, and
   ``removed_by_nms`` - that candidate passed its class threshold, so the suppression removed it; else
   ``below_threshold``;
5. otherwise the network never found it (``never_detected/<why>``; ``not_in_detections/<why>`` when there were no
   candidates to look at), ``<why>`` the first of: ``occluded`` (occlusion >= 1), ``truncated`` (truncation >= 1),
   ``tiny`` (sqrt(area) < ``tiny_side_px``), ``dark`` (its pixels' mean luminance < ``dark_luminance``), ``crowd``
   (>= ``crowd_neighbours`` other objects of its class within ``crowd_radius`` box sizes), ``other``.

**FP** (a result box matched to no ground truth), TIDE's types: ``duplicate`` (it covers a ground-truth box of its
class that another result box matched), ``wrong_class`` (it covers one of another class), ``mislocalised`` (best
IoU with any ground truth in [``mislocalised_iou``, match)), ``background``.

**Pairs.** In each frame the ``wrong_class`` false positives are paired one to one with the misses of another
class they cover, then the ``mislocalised`` ones with the misses of their class they overlap (an optimal
assignment by IoU each time, :func:`pair_errors`). A paired miss takes its partner's type; each row's
``pair`` (>= 0, shared by the two rows) and ``repair`` columns say how :mod:`mttjdt.eval.repair` fixes it:
``relabel_class`` / ``move_box`` for a pair (one edit removes the FP and the FN), ``insert`` for any other miss,
``drop`` for any other false positive, ``relabel_identity`` for an ID switch.

**IDSW** (the object is matched to another track than last time), at frame t, the object last matched at t0:

1. ``after_occlusion`` - a gap (t0 < t - 1) during which it was occluded (occlusion >= 1) or not annotated
   (fully hidden);
2. ``low_score_run`` - in the ``lookback_frames`` before t, >= ``low_score_run_frames`` frames where the tracker's best
   detection of it scored below the high threshold (only the second, low-score association could keep it);
3. ``camera_jerk`` - the camera moved more than ``max(jerk_px, jerk_factor x the sequence's median)`` px in a frame
   of the ``jerk_window`` frames up to t (``camera_shift_px``);
4. ``chain_vs_kalman`` - the new track took the object by a chain link that overruled the Kalman prediction (the
   tracker's ``chain_linked`` event at t, ``tracker_events``);
5. ``wrong_refind`` - the new track was a lost one, re-found on this object (the tracker's ``refound`` event at t):
   the buffer of lost tracks handed the object another object's identity;
6. ``same_class_neighbours`` - another object of its class within ``crowd_radius`` box sizes at t;
7. ``after_gap`` - a gap without occlusion (the detections were missed); 8. ``other``.

:mod:`mttjdt.eval.repair` fixes errors on ground-truth identity, so that each repair removes exactly its
errors; scoring the repaired results with the evaluator gives what the run would reach without them (as TIDE
reports dAP; ``mttjdt.studies.errors``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from mttjdt.errors import InputError
from mttjdt.geometry import iou_matrix, xywh_to_xyxy

__all__ = ["AttributionConfig", "SequenceEvidence", "attribute_errors", "pair_errors", "KIND_OF_EVENT",
           "ERROR_COLUMNS", "FN_CAUSES", "FP_CAUSES", "IDSW_CAUSES", "REPAIRS"]

#: Event-log kinds -> error kinds.
KIND_OF_EVENT: dict[str, str] = {"miss": "FN", "fp": "FP", "idsw": "IDSW"}
_WHY = ("occluded", "truncated", "tiny", "dark", "crowd", "other")
FN_CAUSES: tuple[str, ...] = ("wrong_class", "mislocalised", "below_threshold", "removed_by_nms", "birth_delay",
                              "lost_track") + tuple(f"never_detected/{w}" for w in _WHY) + tuple(
                              f"not_in_detections/{w}" for w in _WHY)
FP_CAUSES: tuple[str, ...] = ("duplicate", "wrong_class", "mislocalised", "background")
IDSW_CAUSES: tuple[str, ...] = ("after_occlusion", "low_score_run", "camera_jerk", "chain_vs_kalman",
                                "wrong_refind", "same_class_neighbours", "after_gap", "other")
#: Columns of the per-error table.
ERROR_COLUMNS: tuple[str, ...] = ("frame", "kind", "cause", "gt_id", "track_id", "prev_track_id", "category",
                                  "x1", "y1", "x2", "y2", "detail", "repair", "pair")
#: How :mod:`mttjdt.eval.repair` fixes an error (the ``repair`` column).
REPAIRS: tuple[str, ...] = ("relabel_identity", "insert", "relabel_class", "move_box", "drop")


@dataclass(frozen=True)
class AttributionConfig:
    """The thresholds of the rules (module docstring). Defaults: the evaluator's match IoU, TIDE's background IoU,
    the tracker preset's score thresholds."""

    #: IoU at which a box covers an object: the evaluator's match threshold (VisDrone and MOTChallenge: 0.5).
    match_iou: float = 0.5
    #: Below this IoU with every object a false positive is background (TIDE: 0.1); from it up to ``match_iou`` it
    #: is mislocalised. Raising it turns mislocalised boxes into background.
    mislocalised_iou: float = 0.1
    #: The tracker's thresholds (``mttjdt`` preset: high 0.3 / low 0.1): a detection under ``low_score_thresh`` is
    #: never used; one under ``high_score_thresh`` only in the second association.
    low_score_thresh: float = 0.1
    high_score_thresh: float = 0.3
    #: A never-detected object is tiny below this sqrt(area) (px); dark below this mean luminance (0..255).
    tiny_side_px: float = 12.0
    dark_luminance: float = 50.0
    #: Crowd / neighbours: other objects of the class whose centres lie within ``crowd_radius`` x the object's mean
    #: side; a crowd needs ``crowd_neighbours`` of them (an ID switch's neighbour test needs one).
    crowd_neighbours: int = 2
    crowd_radius: float = 2.0
    #: ID switch look-back: frames before t searched for low scores; how many low-score frames make a run.
    lookback_frames: int = 5
    low_score_run_frames: int = 2
    #: Camera jerk: a frame's camera shift above max(jerk_px, jerk_factor x the sequence median) in the jerk_window
    #: frames up to the switch. Raising either counts fewer switches as jerks.
    jerk_px: float = 8.0
    jerk_factor: float = 3.0
    jerk_window: int = 3

    def __post_init__(self):
        if not 0 < self.mislocalised_iou < self.match_iou <= 1:
            raise ValueError(f"expected 0 < mislocalised_iou < match_iou <= 1, got {self.mislocalised_iou}, "
                             f"{self.match_iou}")
        if not 0 <= self.low_score_thresh <= self.high_score_thresh <= 1:
            raise ValueError("expected 0 <= low_score_thresh <= high_score_thresh <= 1")
        for name in ("crowd_neighbours", "lookback_frames", "low_score_run_frames", "jerk_window"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1")


#: (boxes_xyxy (N, 4) at frame t, scores (N,), classes (N,)) - a frame's detections.
Detections = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass
class SequenceEvidence:
    """What is known about one sequence besides the event log. Only ``gt_rows`` is required.

    ``gt_rows`` (M, 10): VisDrone annotation rows (frame, id, x, y, w, h, score, category, truncation, occlusion).
    ``result_rows`` (R, 10): the results that were evaluated (needed by the repairs only).
    ``detections``: frame -> the tracker's input detections at that frame (after suppression and thresholds).
    ``candidates``: frame -> (boxes, scores, classes, passes) before suppression and class thresholds; ``passes``
    (N,) bool = the candidate's score reaches its class threshold.
    ``camera_shift_px``: index = frame, the camera's translation from the previous frame (px).
    ``luminance(frame, box_xyxy) -> float``: mean luminance of the box's pixels (reads the image).
    ``tracker_events``: the tracker's events (columns ``frame``, ``track_id``, ``kind``).
    """

    gt_rows: np.ndarray
    result_rows: np.ndarray | None = None
    detections: Mapping[int, Detections] | None = None
    candidates: Mapping[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] | None = None
    camera_shift_px: np.ndarray | None = None
    luminance: Callable[[int, np.ndarray], float] | None = None
    tracker_events: Any = None


def _empty_dets() -> Detections:
    return np.zeros((0, 4)), np.zeros(0), np.zeros(0, dtype=np.int64)


def _gt_index(gt_rows: np.ndarray):
    """(frame, id) -> row, and frame -> rows of objects (categories 1..10)."""
    by_key, by_frame = {}, {}
    for i, r in enumerate(gt_rows):
        f, oid, cat = int(r[0]), int(r[1]), int(r[7])
        by_key[(f, oid)] = i
        if 1 <= cat <= 10:
            by_frame.setdefault(f, []).append(i)
    return by_key, {f: np.asarray(v) for f, v in by_frame.items()}


def _neighbours(gt_rows, frame_rows, row: int, radius: float) -> int:
    """How many other objects of ``row``'s class have their centre within ``radius`` x its mean side."""
    if frame_rows is None or len(frame_rows) < 2:
        return 0
    g = gt_rows[row]
    same = frame_rows[(gt_rows[frame_rows, 7] == g[7]) & (frame_rows != row)]
    if len(same) == 0:
        return 0
    c = np.array([g[2] + g[4] / 2, g[3] + g[5] / 2])
    oc = np.stack([gt_rows[same, 2] + gt_rows[same, 4] / 2, gt_rows[same, 3] + gt_rows[same, 5] / 2], axis=1)
    side = max(0.5 * (g[4] + g[5]), 1.0)
    return int((np.hypot(*(oc - c).T) <= radius * side).sum())


def attribute_errors(events, evidence: SequenceEvidence, cfg: AttributionConfig | None = None):
    """One row per error of ``events`` (the event log of one sequence) with its cause: a DataFrame with
    :data:`ERROR_COLUMNS` (``kind`` FN / FP / IDSW; the box is the ground truth's for FN and IDSW, the result's for
    FP, ``xyxy`` pixels; ``detail`` says what decided). For an FN, ``track_id`` is the track that matched the object
    last before the miss (else first after it; -1 if none ever did): the track it was lost from or not yet handed
    to. Sorted by frame; as many FN / FP / IDSW rows as the log has misses / false positives / switches."""
    import pandas as pd

    cfg = cfg or AttributionConfig()
    gt_rows = np.asarray(evidence.gt_rows, dtype=np.float64)
    if gt_rows.ndim != 2 or (len(gt_rows) and gt_rows.shape[1] < 10):
        raise InputError(f"evidence.gt_rows: expected (M, 10) VisDrone annotation rows, got shape {gt_rows.shape}")
    missing = {"frame", "kind", "gt_id", "track_id", "prev_track_id", "category"} - set(events.columns)
    if missing:
        raise InputError(f"events: expected the event log of mttjdt.eval.event_log, missing columns {sorted(missing)}")
    by_key, by_frame = _gt_index(gt_rows)
    ev = events
    matched = ev[ev["kind"].isin(["match", "idsw"])]
    # per frame: result boxes (matched and not) with class and whether matched; matched GT ids
    res_by_frame: dict[int, list[tuple[np.ndarray, int, bool, int]]] = {}
    for r in matched.itertuples(index=False):
        tb = np.array([r.track_x1, r.track_y1, r.track_x2, r.track_y2])
        res_by_frame.setdefault(int(r.frame), []).append((tb, int(r.category), True, int(r.gt_id)))
    for r in ev[ev["kind"] == "fp"].itertuples(index=False):
        res_by_frame.setdefault(int(r.frame), []).append(
            (np.array([r.x1, r.y1, r.x2, r.y2]), int(r.category), False, -1))
    match_frames: dict[int, list[int]] = {}  # per object, sorted: [0] is its first match
    match_tracks: dict[int, list[int]] = {}
    for f, g, tr in sorted(zip(matched["frame"].to_numpy().tolist(), matched["gt_id"].to_numpy().tolist(),
                               matched["track_id"].to_numpy().tolist())):
        match_frames.setdefault(int(g), []).append(int(f))
        match_tracks.setdefault(int(g), []).append(int(tr))

    def object_track(g: int, f: int) -> int:
        frames = match_frames.get(g)
        if not frames:
            return -1
        k = int(np.searchsorted(frames, f))
        return match_tracks[g][k - 1] if k > 0 else match_tracks[g][k]
    chain_links, refinds = set(), set()
    if evidence.tracker_events is not None and len(evidence.tracker_events):
        te = evidence.tracker_events
        for kind, into in (("chain_linked", chain_links), ("refound", refinds)):
            sel = te[te["kind"] == kind]
            into.update(zip(sel["frame"].astype(int), sel["track_id"].astype(int)))
    shift = None if evidence.camera_shift_px is None else np.asarray(evidence.camera_shift_px, dtype=np.float64)
    jerk_limit = None
    if shift is not None and len(shift) > 1:
        jerk_limit = max(cfg.jerk_px, cfg.jerk_factor * float(np.median(shift[1:])))

    def dets_at(f: int) -> Detections:
        if evidence.detections is None:
            return _empty_dets()
        return evidence.detections.get(f, _empty_dets())

    def best_cover(boxes, classes, box, cat):
        """Index and IoU of the best box of class ``cat`` covering ``box`` (IoU >= match), else (-1, 0)."""
        if len(boxes) == 0:
            return -1, 0.0
        iou = iou_matrix(box[None], boxes)[0]  # (N,)
        iou = np.where(classes == cat, iou, 0.0)
        j = int(np.argmax(iou))
        return (j, float(iou[j])) if iou[j] >= cfg.match_iou else (-1, float(iou[j]))

    errs = ev[ev["kind"].isin(["miss", "fp", "idsw"])]
    fp_causes = {}  # event index -> (cause, detail); needed before the pairs
    for i, e in zip(errs.index, errs.itertuples(index=False)):
        if e.kind == "fp":
            box = np.array([e.x1, e.y1, e.x2, e.y2], dtype=np.float64)
            fp_causes[i] = _fp_cause(cfg, int(e.frame), box, int(e.category), gt_rows, by_frame,
                                     res_by_frame.get(int(e.frame), []))
    partner, pair_of = pair_errors(ev, {i: c for i, (c, _) in fp_causes.items()}, cfg)
    rows = []
    for i, e in zip(errs.index, errs.itertuples(index=False)):
        f, kind = int(e.frame), KIND_OF_EVENT[e.kind]
        box = np.array([e.x1, e.y1, e.x2, e.y2], dtype=np.float64)
        cat = int(e.category)
        if kind == "FN":
            if i in partner:
                cause = fp_causes[partner[i]][0]
                detail = f"paired with a {cause} false positive of track {int(ev.at[partner[i], 'track_id'])}"
            else:
                cause, detail = _fn_cause(cfg, evidence, f, box, cat, int(e.gt_id), dets_at, best_cover,
                                          match_frames, gt_rows, by_key, by_frame)
        elif kind == "FP":
            cause, detail = fp_causes[i]
        else:
            cause, detail = _idsw_cause(cfg, f, box, cat, int(e.gt_id), int(e.track_id), gt_rows, by_key, by_frame,
                                        match_frames, dets_at, best_cover, chain_links, refinds, shift, jerk_limit)
        track = object_track(int(e.gt_id), f) if kind == "FN" else int(e.track_id)
        if kind == "IDSW":
            repair = "relabel_identity"
        elif i in partner:
            repair = "relabel_class" if cause == "wrong_class" else "move_box"
        else:
            repair = "insert" if kind == "FN" else "drop"
        rows.append({"frame": f, "kind": kind, "cause": cause, "gt_id": int(e.gt_id), "track_id": track,
                     "prev_track_id": int(e.prev_track_id), "category": cat, "x1": box[0], "y1": box[1],
                     "x2": box[2], "y2": box[3], "detail": detail, "repair": repair, "pair": pair_of.get(i, -1)})
    if not rows:
        return pd.DataFrame({c: pd.Series(dtype=object if c in ("kind", "cause", "detail", "repair") else
                                          "float64" if c[0] in "xy" else "int64") for c in ERROR_COLUMNS})
    return pd.DataFrame(rows, columns=list(ERROR_COLUMNS))


def pair_errors(events, fp_causes: Mapping[int, str], cfg: AttributionConfig | None = None
                ) -> tuple[dict[int, int], dict[int, int]]:
    """The misses and false positives that one repair fixes together (module docstring, **Pairs**).

    ``events``: an event log (:func:`mttjdt.eval.event_log`); ``fp_causes``: its false positives' types (event
    index -> ``wrong_class`` / ``mislocalised`` / ...). Per frame, the ``wrong_class`` false positives are matched
    one to one to the misses of *another* class they cover (IoU >= ``match_iou``), then the ``mislocalised`` ones
    to the remaining misses of *their* class at ``mislocalised_iou <= IoU < match_iou``, each by an optimal
    assignment maximising the summed IoU. Returns ``(partner, pair)``: event index -> its partner's event index
    (both directions), and event index -> the pair's number (0, 1, ... in frame order)."""
    from scipy.optimize import linear_sum_assignment

    cfg = cfg or AttributionConfig()
    partner: dict[int, int] = {}
    pair: dict[int, int] = {}
    miss = events[events["kind"] == "miss"]
    fps = events[events["kind"] == "fp"]
    if len(miss) == 0 or len(fps) == 0:
        return partner, pair
    fp_frames = set(fps["frame"].to_numpy().tolist())
    for f, m in miss.groupby("frame", sort=True):
        if int(f) not in fp_frames:
            continue
        p = fps[fps["frame"] == f]
        m_box = m[["x1", "y1", "x2", "y2"]].to_numpy(np.float64)  # (M, 4) xyxy
        p_box = p[["x1", "y1", "x2", "y2"]].to_numpy(np.float64)  # (P, 4) xyxy
        iou = iou_matrix(m_box, p_box)  # (M, P)
        same = m["category"].to_numpy()[:, None] == p["category"].to_numpy()[None, :]  # (M, P)
        p_cause = np.array([fp_causes.get(i, "") for i in p.index])
        taken_m = np.zeros(len(m), dtype=bool)
        for cause, ok in (("wrong_class", ~same & (iou >= cfg.match_iou)),
                          ("mislocalised", same & (iou >= cfg.mislocalised_iou) & (iou < cfg.match_iou))):
            ok = ok & (p_cause == cause)[None, :] & ~taken_m[:, None]
            if not ok.any():
                continue
            a, b = linear_sum_assignment(np.where(ok, -iou, 1.0))
            for ia, ib in zip(a, b):
                if ok[ia, ib]:
                    mi, pi = int(m.index[ia]), int(p.index[ib])
                    partner[mi], partner[pi] = pi, mi
                    pair[mi] = pair[pi] = len(pair) // 2
                    taken_m[ia] = True
    return partner, pair


def _fn_cause(cfg, evidence, f, box, cat, gt_id, dets_at, best_cover, match_frames, gt_rows, by_key, by_frame):
    """Rules 3-5 of the module docstring (a miss without a partner false positive)."""
    if evidence.detections is not None:
        boxes, scores, classes = dets_at(f)
        j, iou = best_cover(boxes, classes, box, cat)
        if j >= 0:
            s = float(scores[j])
            if s < cfg.low_score_thresh:
                return "below_threshold", f"detected at score {s:.2f} < the tracker's low threshold"
            if not match_frames.get(gt_id) or match_frames[gt_id][0] > f:
                return "birth_delay", f"detected (score {s:.2f}), no confirmed track yet"
            return "lost_track", f"detected (score {s:.2f}), its track lost and not re-associated"
    prefix = "not_in_detections"
    if evidence.candidates is not None:
        prefix = "never_detected"
        cand = evidence.candidates.get(f)
        if cand is not None and len(cand[0]):
            boxes, scores, classes, passes = cand
            j, iou = best_cover(boxes, classes, box, cat)
            if j >= 0:
                if bool(passes[j]):
                    return "removed_by_nms", f"a candidate (score {float(scores[j]):.2f}) was suppressed"
                return "below_threshold", f"best candidate score {float(scores[j]):.2f} < its class threshold"
    row = by_key.get((f, gt_id))
    g = gt_rows[row] if row is not None else None
    if g is not None and g[9] >= 1:
        return f"{prefix}/occluded", f"occlusion {int(g[9])}"
    if g is not None and g[8] >= 1:
        return f"{prefix}/truncated", f"truncation {int(g[8])}"
    side = float(np.sqrt(max(box[2] - box[0], 0) * max(box[3] - box[1], 0)))
    if side < cfg.tiny_side_px:
        return f"{prefix}/tiny", f"{side:.1f} px"
    if evidence.luminance is not None:
        lum = float(evidence.luminance(f, box))
        if lum < cfg.dark_luminance:
            return f"{prefix}/dark", f"luminance {lum:.0f}"
    if row is not None and _neighbours(gt_rows, by_frame.get(f), row, cfg.crowd_radius) >= cfg.crowd_neighbours:
        return f"{prefix}/crowd", "neighbours of its class close by"
    return f"{prefix}/other", ""


def _fp_cause(cfg, f, box, cat, gt_rows, by_frame, results):
    rows = by_frame.get(f)
    if rows is None or len(rows) == 0:
        return "background", "no object in the frame"
    gb = xywh_to_xyxy(gt_rows[rows, 2:6])  # (G, 4)
    iou = iou_matrix(box[None], gb)[0]  # (G,)
    same = gt_rows[rows, 7] == cat
    taken = {gt_id for _, _, was_matched, gt_id in results if was_matched}  # objects matched in this frame
    covered = iou >= cfg.match_iou
    if (covered & same).any():
        ids = gt_rows[rows[covered & same], 1].astype(int)
        if any(int(i) in taken for i in ids):
            return "duplicate", f"covers an object another track matched (IoU {iou[covered & same].max():.2f})"
    if (covered & ~same).any():
        return "wrong_class", f"covers an object of another class (IoU {iou[covered & ~same].max():.2f})"
    if (covered & same).any():
        return "duplicate", "covers an object of its class (not matched: protocol constraint)"
    best = float(iou.max())
    if best >= cfg.mislocalised_iou:
        return "mislocalised", f"best IoU {best:.2f}"
    return "background", f"best IoU {best:.2f}"


def _idsw_cause(cfg, f, box, cat, gt_id, track_id, gt_rows, by_key, by_frame, match_frames, dets_at, best_cover,
                chain_links, refinds, shift, jerk_limit):
    frames = match_frames.get(gt_id, [])
    before = [t for t in frames if t < f]
    t0 = before[-1] if before else None
    if t0 is not None and t0 < f - 1:
        gap = range(t0 + 1, f)
        hidden = [t for t in gap if (t, gt_id) not in by_key or gt_rows[by_key[(t, gt_id)], 9] >= 1]
        if hidden:
            return "after_occlusion", f"unmatched {f - t0 - 1} frame(s), occluded or hidden in {len(hidden)}"
    low = 0
    for t in range(max(1, f - cfg.lookback_frames), f):
        row = by_key.get((t, gt_id))
        if row is None:
            continue
        boxes, scores, classes = dets_at(t)
        j, _ = best_cover(boxes, classes, xywh_to_xyxy(gt_rows[row:row + 1, 2:6])[0], cat)
        if j >= 0 and float(scores[j]) < cfg.high_score_thresh:
            low += 1
    if low >= cfg.low_score_run_frames:
        return "low_score_run", f"{low} low-score frame(s) in the {cfg.lookback_frames} before"
    if shift is not None and jerk_limit is not None:
        lo, hi = max(1, f - cfg.jerk_window + 1), min(f, len(shift) - 1)
        if hi >= lo and float(np.max(shift[lo:hi + 1])) > jerk_limit:
            return "camera_jerk", f"camera moved {float(np.max(shift[lo:hi + 1])):.1f} px in a frame"
    if (f, track_id) in chain_links:
        return "chain_vs_kalman", "the new track took it by a chain link over the Kalman prediction"
    if (f, track_id) in refinds:
        return "wrong_refind", "a lost track was re-found on it"
    row = by_key.get((f, gt_id))
    if row is not None and _neighbours(gt_rows, by_frame.get(f), row, cfg.crowd_radius) >= 1:
        return "same_class_neighbours", "another object of its class close by"
    if t0 is not None and t0 < f - 1:
        return "after_gap", f"unmatched {f - t0 - 1} frame(s), visible"
    return "other", ""

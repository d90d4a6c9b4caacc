"""ChainingX: ByteTrack's association of every detection box, with CTracker's node chaining as a second cue.

Per frame (``update``), with N detections and T live tracks:

1. split detections: high (score > high_score_thresh), low (low_score_thresh < score < high_score_thresh);
2. predict every confirmed and lost track with the Kalman filter (after optional camera-motion compensation);
3. first association: confirmed + lost tracks vs high detections, cost ``1 - sim x score``, limit match_thresh;
   then (``refind_buffer_rate`` > 0, the ``mttjdt`` preset) the lost tracks left vs the high detections left by
   IoU of boxes grown by a buffer that widens with the frames lost, same cost and limit;
4. second association: the still-unmatched *tracked* tracks vs low detections, cost ``1 - sim``, limit
   second_match_thresh; tracked tracks still unmatched become lost;
5. confirmation: tentative tracks (born last frame) vs the high detections left, fused cost, limit
   confirm_match_thresh; an unconfirmed tentative track is removed at once;
6. the high detections left with score >= new_track_thresh start tentative tracks (confirmed at once on frame 1);
7. lost tracks unmatched for more than the buffer are removed; tracked/lost duplicates are resolved;
8. reported: the confirmed tracked tracks, and this frame's births scoring >= ``report_new_min_score`` (when set).

``sim`` combines the Kalman IoU at t and the chain IoU at t-1 as ``TrackerConfig.chain_mode`` says; with
``chain_mode="motion"`` (the ``mttjdt`` preset) the chain first corrects step 2's predictions by the camera motion it
reads off the frame's sure links (:mod:`mttjdt.tracking.chain_motion`), and steps 3-4 then use the corrected
Kalman IoU. With ``chain_mode="none"`` and the ``bytetrack`` preset the tracker reproduces ifzhang/ByteTrack's
BYTETracker exactly, quirks included (tests compare it frame by frame with the reference's recorded output).

All track data lives in arrays (struct of arrays) so that prediction, cost and update are vectorised over tracks;
association is solved per connected component of the sparse overlap graph (``assignment.assign_sparse``).
Shape legend: N detections (H high, L low), T tracks (slots), P candidate pairs, M matches.
"""

from __future__ import annotations

import numpy as np

from mttjdt.geometry import xyxy_to_xyah
from mttjdt.tracking.assignment import assign_sparse
from mttjdt.tracking.config import TrackerConfig
from mttjdt.tracking.iou import overlapping_pairs, pair_iou
from mttjdt.tracking.kalman import KalmanFilter
from mttjdt.tracking.track import FrameTracks, IdCounter, TrackEvent, TrackState

__all__ = ["ChainingXTracker"]

_TENT, _TRK, _LOST, _REM = (int(TrackState.TENTATIVE), int(TrackState.TRACKED), int(TrackState.LOST),
                            int(TrackState.REMOVED))


def _state_to_xyxy(mean: np.ndarray) -> np.ndarray:
    """Box of each Kalman state (T, 8) -> (T, 4), with the reference's operation order (x2 = x1 + w)."""
    w = mean[:, 2] * mean[:, 3]
    h = mean[:, 3]
    x1 = mean[:, 0] - w / 2
    y1 = mean[:, 1] - h / 2
    return np.stack([x1, y1, x1 + w, y1 + h], axis=1)


def _grow(boxes_xyxy: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Boxes (P, 4) grown on every side by ``e`` (P,) of their width and height."""
    w = (boxes_xyxy[:, 2] - boxes_xyxy[:, 0]) * e
    h = (boxes_xyxy[:, 3] - boxes_xyxy[:, 1]) * e
    return np.stack([boxes_xyxy[:, 0] - w, boxes_xyxy[:, 1] - h, boxes_xyxy[:, 2] + w, boxes_xyxy[:, 3] + h], axis=1)


class _Tracks:
    """Struct of arrays of the live tracks (those in the tracked or the lost list)."""

    __slots__ = ("ids", "mean", "cov", "state", "activated", "frame_id", "start_frame", "score", "cls",
                 "last_det_xyxy", "in_tracked", "in_lost", "ever_removed", "length", "votes")

    def __init__(self):
        self.ids = np.zeros(0, np.int64)
        self.mean = np.zeros((0, 8))
        self.cov = np.zeros((0, 8, 8))
        self.state = np.zeros(0, np.int8)
        self.activated = np.zeros(0, bool)
        self.frame_id = np.zeros(0, np.int64)  # frame of the last update (the reference's end_frame)
        self.start_frame = np.zeros(0, np.int64)
        self.score = np.zeros(0)
        self.cls = np.zeros(0, np.int64)
        self.last_det_xyxy = np.zeros((0, 4))  # detection box the track was last matched to (or born from)
        self.in_tracked = np.zeros(0, bool)
        self.in_lost = np.zeros(0, bool)
        self.ever_removed = np.zeros(0, bool)  # id is in the reference's removed list
        self.length = np.zeros(0, np.int64)  # frames matched (tracklet length)
        self.votes = np.zeros((0, 0))  # (T, K) summed detection scores per class seen (class_vote)

    def __len__(self) -> int:
        return len(self.ids)

    def select(self, keep: np.ndarray) -> None:
        for name in self.__slots__:
            setattr(self, name, getattr(self, name)[keep])

    def append(self, **cols) -> None:
        for name in self.__slots__:
            setattr(self, name, np.concatenate([getattr(self, name), cols[name]], axis=0))


#: ``detection_motion``: an estimated motion that moves no point of a frame (probed at two corners of a
#: ``2 * _FRAME_PROBE_PX`` x ``_FRAME_PROBE_PX`` image) by more than ``_NEGLIGIBLE_MOTION_PX`` is a still camera
#: within the boxes' noise; the states are then left as they are (the warp of every track is the estimate's cost).
_FRAME_PROBE_PX, _NEGLIGIBLE_MOTION_PX = 1000.0, 1.0


class ChainingXTracker:
    """Online multi-object tracker; one instance per video sequence (or call :meth:`reset`).

    ``frame_rate`` scales the lost-track buffer: a lost track survives ``int(frame_rate / 30 * track_buffer)``
    frames. ``record_events=False`` skips building :class:`TrackEvent` objects (a little faster).
    """

    def __init__(self, cfg: TrackerConfig | None = None, frame_rate: float = 30, record_events: bool = True):
        if cfg is None:  # the shipped, tuned preset (what `mttjdt track` and `track-dets` run), not the bare fields
            from mttjdt.tracking.config import preset

            cfg = preset("mttjdt")
        self.cfg = cfg
        if not isinstance(self.cfg, TrackerConfig):
            raise TypeError(f"cfg: expected a TrackerConfig, got {type(self.cfg).__name__}")
        if not frame_rate > 0:
            raise ValueError(f"frame_rate: expected > 0, got {frame_rate}")
        self.frame_rate = frame_rate
        self.max_time_lost = int(frame_rate / 30.0 * self.cfg.track_buffer)
        self.record_events = record_events
        self.kalman = KalmanFilter()
        self._ids = IdCounter()
        self.reset()

    def reset(self) -> None:
        """Forget every track and restart frame and id counting."""
        self.frame = 0
        self._t = _Tracks()
        self._ids.reset()
        self._vote_cols: dict[int, int] = {}  # class id -> column of the vote table (class_vote), in order seen
        self._held: tuple[int, np.ndarray] | None = None  # (frame, (2, 3)) the last detection_motion estimate
        self.last_correction: np.ndarray | None = None  # (2, 3) last frame's chain-read motion (chain_mode="motion")
        self.last_camera_motion: np.ndarray | None = None  # (2, 3) last frame's camera motion, given or chain-read

    @property
    def num_live_tracks(self) -> int:
        """Tracks kept in memory (tracked, tentative and lost)."""
        return len(self._t)

    def live_tracks(self) -> dict[str, np.ndarray]:
        """Every track kept after the last update, output or not (for viewers and debugging): ``ids`` (T,),
        ``states`` (T,) :class:`TrackState` values, ``boxes_xyxy`` (T, 4) current Kalman boxes (predicted for lost
        tracks), ``last_frame`` (T,) frame of the last match, ``start_frame`` (T,)."""
        t = self._t
        return {"ids": t.ids.copy(), "states": t.state.astype(np.int64), "boxes_xyxy": _state_to_xyxy(t.mean),
                "last_frame": t.frame_id.copy(), "start_frame": t.start_frame.copy()}

    # ------------------------------------------------------------------------------------------------ inputs
    @staticmethod
    def _inputs(boxes_xyxy, scores, classes, prev_boxes_xyxy):
        boxes = np.asarray(boxes_xyxy, dtype=np.float64)
        if boxes.size == 0:
            boxes = boxes.reshape(0, 4)  # (0, 4)
        if boxes.ndim != 2 or boxes.shape[1] != 4:
            raise ValueError(f"boxes_xyxy: expected shape (N, 4), got {boxes.shape}")
        n = len(boxes)
        scores = np.asarray(scores, dtype=np.float64).reshape(-1)  # (N,)
        if len(scores) != n:
            raise ValueError(f"scores: expected {n} values (one per box), got {len(scores)}")
        if classes is None:
            classes = np.zeros(n, np.int64)
        else:
            classes = np.asarray(classes).reshape(-1).astype(np.int64)  # (N,)
            if len(classes) != n:
                raise ValueError(f"classes: expected {n} values (one per box), got {len(classes)}")
        if not (np.all(np.isfinite(boxes)) and np.all(np.isfinite(scores))):
            raise ValueError("boxes_xyxy and scores must be finite")
        if prev_boxes_xyxy is None:
            prev = None
        else:
            prev = np.asarray(prev_boxes_xyxy, dtype=np.float64)
            if prev.size == 0:
                prev = prev.reshape(0, 4)  # (0, 4)
            if prev.shape != (n, 4):
                raise ValueError(f"prev_boxes_xyxy: expected shape ({n}, 4), got {prev.shape}")
        return boxes, scores, classes, prev

    # --------------------------------------------------------------------------------------------- association
    def _similarity_pairs(self, trk_xyxy, det_xyxy, trk_prev_xyxy, det_prev_xyxy, trk_cls, det_cls, mode):
        """Candidate pairs of one stage with their similarity: ``(ti (P,), dj (P,), sim (P,), kf (P,), chain (P,))``.

        ``kf`` is IoU(predicted track box, detection); ``chain`` is IoU(track box at t-1, paired box), NaN where the
        detection has no paired box. Candidates are the pairs where either IoU is positive.
        """
        cfg = self.cfg
        one = cfg.iou_plus_one
        ti, dj, kf = overlapping_pairs(trk_xyxy, det_xyxy, one)
        use_chain = mode != "none" and det_prev_xyxy is not None
        if use_chain:
            has_pair = np.all(np.isfinite(det_prev_xyxy), axis=1)  # (N,)
            cand = np.flatnonzero(has_pair)
            ci, cj, _ = overlapping_pairs(trk_prev_xyxy, det_prev_xyxy[cand], one)
            cj = cand[cj]
            nd = len(det_xyxy)
            key = np.union1d(ti * nd + dj, ci * nd + cj)  # (P,) sorted unique pair keys
            ti, dj = key // nd, key % nd
            kf = pair_iou(trk_xyxy[ti], det_xyxy[dj], one)
            chain = np.full(len(ti), np.nan)
            ok = has_pair[dj]
            chain[ok] = pair_iou(trk_prev_xyxy[ti[ok]], det_prev_xyxy[dj[ok]], one)
            c = np.where(ok, chain, kf)
            if mode == "chain_only":
                sim = c
            elif mode == "max":
                sim = np.maximum(kf, c)
            elif mode == "mean":
                sim = 0.5 * (kf + c)
            elif mode == "product":
                sim = np.sqrt(kf * c)
            else:  # weighted
                sim = (1.0 - cfg.chain_weight) * kf + cfg.chain_weight * c
        else:
            chain = np.full(len(ti), np.nan)
            sim = kf
        if cfg.class_aware and len(ti):
            same = trk_cls[ti] == det_cls[dj]
            ti, dj, sim, kf, chain = ti[same], dj[same], sim[same], kf[same], chain[same]
        return ti, dj, sim, kf, chain

    def _stage(self, trk_rows, det_idx, boxes, prev, classes, scores, trk_xyxy, trk_prev, fuse, limit, mode):
        """One association stage between track slots ``trk_rows`` and detections ``det_idx``; ``mode`` is how this
        stage combines the cues (a ``chain_mode`` other than "motion", which :meth:`update` resolves per stage).

        Returns ``(matched_rows, matched_dets, unmatched_rows, unmatched_dets, chain_won (M,) bool)``; rows and dets
        are slot and detection indices (not positions).
        """
        t = self._t
        if len(trk_rows) == 0 or len(det_idx) == 0:
            return (np.zeros(0, np.int64), np.zeros(0, np.int64), trk_rows, det_idx, np.zeros(0, bool))
        d_prev = None if prev is None else prev[det_idx]
        ti, dj, sim, kf, chain = self._similarity_pairs(
            trk_xyxy[trk_rows], boxes[det_idx], trk_prev[trk_rows], d_prev, t.cls[trk_rows], classes[det_idx], mode)
        if fuse:
            # The reference forms 1 - IoU, turns it back into a similarity and fuses: keep its rounding.
            cost = 1.0 - (1.0 - (1.0 - sim)) * scores[det_idx][dj]
        else:
            cost = 1.0 - sim
        matches, u_rows, u_dets = assign_sparse(len(trk_rows), len(det_idx), ti, dj, cost, limit)
        if len(matches) and mode != "none" and prev is not None:
            # The chain decided a match when IoU alone would not have made it: the pair's Kalman-only cost is over
            # the limit, or the track or the detection has a better Kalman-IoU partner among the candidates.
            nd = len(det_idx)
            key_all = ti * nd + dj  # sorted (the chain path builds the candidates with union1d)
            pos = np.searchsorted(key_all, matches[:, 0] * nd + matches[:, 1])
            kf_cost = 1.0 - kf * scores[det_idx][dj] if fuse else 1.0 - kf
            row_best = np.zeros(len(trk_rows))
            col_best = np.zeros(nd)
            np.maximum.at(row_best, ti, kf)
            np.maximum.at(col_best, dj, kf)
            k = kf[pos]
            chain_won = ~np.isnan(chain[pos]) & (
                (kf_cost[pos] > limit) | (k < row_best[ti[pos]]) | (k < col_best[dj[pos]]))
        else:
            chain_won = np.zeros(len(matches), bool)
        return (trk_rows[matches[:, 0]], det_idx[matches[:, 1]], trk_rows[u_rows], det_idx[u_dets], chain_won)

    def _chain_motion(self, trk_xyxy, trk_prev, boxes, prev, pool, frame):
        """``chain_mode="motion"``: move the predicted states of ``pool`` (confirmed and lost tracks) by the frame's
        motion read off the chain (:mod:`mttjdt.tracking.chain_motion`). Returns ``(boxes (T, 4), corrected)``.
        Also sets :attr:`last_camera_motion` from the same links when no motion was given."""
        from mttjdt.tracking.chain_motion import chain_correction, chain_links

        cfg = self.cfg
        t = self._t
        seen = pool[t.frame_id[pool] == frame - 1]  # predicted tracks whose t-1 box is a detection
        ti, dj = chain_links(trk_prev[seen], prev, cfg.chain_motion_min_iou, cfg.iou_plus_one)
        if len(ti) < cfg.chain_motion_min_links:
            return trk_xyxy, False
        if self.last_camera_motion is None:
            # the camera's own motion from the same links (chain_camera_motion's fit: t-1 detection -> t detection)
            self.last_camera_motion = chain_correction(trk_prev[seen[ti]], boxes[dj], cfg.chain_motion_outlier,
                                                       cfg.chain_motion_max_scale)
        a = chain_correction(trk_xyxy[seen[ti]], boxes[dj], cfg.chain_motion_outlier, cfg.chain_motion_max_scale)
        if a is None:
            return trk_xyxy, False
        self.last_correction = a
        t.mean[pool], t.cov[pool] = self.kalman.warp(t.mean[pool], t.cov[pool], a)
        return _state_to_xyxy(t.mean), True

    def _box_motion(self, trk_xyxy, boxes, scores, classes, pool, unconfirmed, frame) -> bool:
        """``detection_motion``: the frame's camera motion from the boxes alone (:mod:`mttjdt.tracking.box_motion`):
        the predictions of the tracks matched at t-1 against the confident detections. When found, every live
        track's state is moved by it (the predicted pool and the tentative tracks, which stand where they were born),
        :attr:`last_camera_motion` and :attr:`last_correction` are set and True is returned."""
        from mttjdt.tracking.box_motion import estimate_box_motion

        cfg = self.cfg
        t = self._t
        seen = pool[t.frame_id[pool] == frame - 1]
        if len(seen) > cfg.detection_motion_max_tracks:  # an even subset: the motion is global, more is only time
            seen = seen[np.linspace(0, len(seen) - 1, cfg.detection_motion_max_tracks).astype(np.int64)]
        conf = np.flatnonzero(scores > cfg.high_score_thresh)
        a = None
        if len(seen) >= cfg.detection_motion_min_agree and len(conf) >= cfg.detection_motion_min_agree:
            a = estimate_box_motion(trk_xyxy[seen], boxes[conf], radius=cfg.detection_motion_radius,
                                tolerance=cfg.detection_motion_tolerance, min_agree=cfg.detection_motion_min_agree,
                                outlier=cfg.chain_motion_outlier, max_scale_change=cfg.chain_motion_max_scale,
                                pred_cls=t.cls[seen], det_cls=classes[conf])
        if a is None:  # too few boxes agree: the camera keeps the motion of its last estimate, for a few frames
            if self._held is None or frame - self._held[0] > cfg.detection_motion_hold:
                return False
            a = self._held[1]
        else:
            self._held = (frame, a)
        corners = np.array([[0.0, 0.0], [2.0 * _FRAME_PROBE_PX, _FRAME_PROBE_PX]])  # (2, 2) a frame-sized probe
        if np.abs(corners @ (a[:, :2] - np.eye(2)).T + a[:, 2]).max() > _NEGLIGIBLE_MOTION_PX:
            live = np.concatenate([pool, unconfirmed])  # (L,)
            t.mean[live], t.cov[live] = self.kalman.warp(t.mean[live], t.cov[live], a)
        self.last_camera_motion = a
        self.last_correction = a
        return True

    def _refind_buffered(self, u_pool, u_high, boxes, scores, classes, trk_xyxy, frame):
        """The re-find stage of ``refind_buffer_rate``: the lost tracks among ``u_pool`` against the detections
        ``u_high`` by buffered IoU (both boxes of a pair grown by the track's buffer). Returns ``(matched rows,
        matched dets, u_pool left, u_high left)``; with ``class_aware``, only pairs of one class."""
        cfg = self.cfg
        t = self._t
        empty = np.zeros(0, np.int64)
        lost = u_pool[t.state[u_pool] == _LOST]
        if len(lost) == 0 or len(u_high) == 0:
            return empty, empty, u_pool, u_high
        e = np.minimum(cfg.refind_buffer_max, cfg.refind_buffer_rate * (frame - t.frame_id[lost] - 1))  # (L,)
        grown_t = _grow(trk_xyxy[lost], e)  # (L, 4)
        # candidates: a pair can only overlap once both are grown by the track's buffer if it overlaps with the
        # detection grown by the largest buffer of the frame
        ti, dj, _ = overlapping_pairs(grown_t, _grow(boxes[u_high], np.full(len(u_high), e.max())), cfg.iou_plus_one)
        iou = pair_iou(grown_t[ti], _grow(boxes[u_high[dj]], e[ti]), cfg.iou_plus_one)  # (P,)
        keep = iou > 0
        if cfg.class_aware:
            keep &= t.cls[lost[ti]] == classes[u_high[dj]]
        ti, dj, iou = ti[keep], dj[keep], iou[keep]
        sc = scores[u_high[dj]]
        cost = 1.0 - iou * sc if cfg.fuse_score else 1.0 - iou
        matches, _, _ = assign_sparse(len(lost), len(u_high), ti, dj, cost, cfg.match_thresh)
        if len(matches) == 0:
            return empty, empty, u_pool, u_high
        rows, dets = lost[matches[:, 0]], u_high[matches[:, 1]]
        return rows, dets, np.setdiff1d(u_pool, rows), np.setdiff1d(u_high, dets)

    # ---------------------------------------------------------------------------------------------------- update
    def update(self, boxes_xyxy, scores, classes=None, prev_boxes_xyxy=None, camera_affine=None) -> FrameTracks:
        """Track one frame.

        ``boxes_xyxy`` (N, 4), ``scores`` (N,), ``classes`` (N,) int or None, ``prev_boxes_xyxy`` (N, 4) or None:
        each detection's paired box in the previous frame (a NaN row = no paired box). ``camera_affine`` (2, 3) or
        None maps previous-frame pixels to this frame; it is applied to the Kalman states before prediction (the
        chain compares boxes that are both in the previous frame, so it needs no compensation).
        Returns this frame's confirmed, tracked tracks and the events of the frame.
        """
        cfg = self.cfg
        boxes, scores, classes, prev = self._inputs(boxes_xyxy, scores, classes, prev_boxes_xyxy)
        vote_col = None  # (N,) column of each detection's class in the vote table
        if cfg.class_vote:
            uniq, inv = np.unique(classes, return_inverse=True)
            for c in uniq.tolist():
                self._vote_cols.setdefault(int(c), len(self._vote_cols))
            vote_col = np.array([self._vote_cols[int(c)] for c in uniq], np.int64)[inv.reshape(-1)]
            extra = len(self._vote_cols) - self._t.votes.shape[1]
            if extra > 0:  # widen the vote table to every class id seen so far
                self._t.votes = np.pad(self._t.votes, ((0, 0), (0, extra)))
        self.frame += 1
        frame = self.frame
        t = self._t
        events: list[TrackEvent] | None = [] if self.record_events else None

        high = np.flatnonzero(scores > cfg.high_score_thresh)  # (H,)
        low = np.flatnonzero((scores > cfg.low_score_thresh) & (scores < cfg.high_score_thresh))  # (L,)

        n_slots = len(t)
        unconfirmed = np.flatnonzero(t.in_tracked & ~t.activated)
        pool = np.flatnonzero((t.in_tracked & t.activated) | t.in_lost)
        # Each track's box at t-1 (for the chain): the detection it matched at t-1, else its Kalman state at t-1.
        trk_prev = np.where((t.frame_id == frame - 1)[:, None], t.last_det_xyxy, _state_to_xyxy(t.mean))  # (T, 4)
        # The camera's motion t-1 -> t: given, or read off the chain's links in _chain_motion (None until then).
        self.last_camera_motion = (None if camera_affine is None
                                   else np.asarray(camera_affine, dtype=np.float64).reshape(2, 3))  # (2, 3)
        if camera_affine is not None and n_slots:
            t.mean, t.cov = self.kalman.warp(t.mean, t.cov, camera_affine)
        if len(pool):
            m = t.mean[pool].copy()
            m[t.state[pool] != _TRK, 7] = 0.0  # the reference zeroes vh of non-tracked tracks before predicting
            t.mean[pool], t.cov[pool] = self.kalman.predict(m, t.cov[pool])
        trk_xyxy = _state_to_xyxy(t.mean)  # (T, 4): predicted for the pool, as initiated for tentative tracks
        # How each stage combines the cues. "motion": the chain corrects the pool's predictions, which then
        # associate by their Kalman IoU alone; without a correction (too few sure links), and for tentative tracks
        # (whose t-1 box is their detection and whose velocity is still unknown), max(k, c).
        self.last_correction = None  # (2, 3) the correction of this frame ("motion"), for viewers and tests
        pool_mode = tent_mode = cfg.chain_mode
        if cfg.chain_mode == "motion":
            corrected = False
            if prev is not None and len(pool):
                trk_xyxy, corrected = self._chain_motion(trk_xyxy, trk_prev, boxes, prev, pool, frame)
            pool_mode, tent_mode = ("none" if corrected else "max"), "max"
        if (cfg.detection_motion and prev is None and camera_affine is None and len(pool)
                and self._box_motion(trk_xyxy, boxes, scores, classes, pool, unconfirmed, frame)):
            trk_xyxy = _state_to_xyxy(t.mean)

        upd_rows: list[np.ndarray] = []
        upd_dets: list[np.ndarray] = []

        # Stage 1: confirmed + lost tracks vs high detections.
        r1, d1, u_pool, u_high, cw1 = self._stage(pool, high, boxes, prev, classes, scores, trk_xyxy, trk_prev,
                                                  cfg.fuse_score, cfg.match_thresh, pool_mode)
        if cfg.refind_buffer_rate > 0:
            r1b, d1b, u_pool, u_high = self._refind_buffered(u_pool, u_high, boxes, scores, classes, trk_xyxy,
                                                                frame)
            r1, d1 = np.concatenate([r1, r1b]), np.concatenate([d1, d1b])
            cw1 = np.concatenate([cw1, np.zeros(len(r1b), bool)])
        was_state1 = t.state[r1].copy()
        upd_rows.append(r1)
        upd_dets.append(d1)
        refound = r1[was_state1 != _TRK]

        # Stage 2: still-unmatched tracked tracks vs low detections.
        r_tracked = u_pool[t.state[u_pool] == _TRK]
        r2, d2, u_r, _, cw2 = self._stage(r_tracked, low, boxes, prev, classes, scores, trk_xyxy, trk_prev,
                                          False, cfg.second_match_thresh, pool_mode)
        upd_rows.append(r2)
        upd_dets.append(d2)
        newly_lost = u_r

        # Stage 3: tentative tracks vs the high detections left.
        r3, d3, u_unconf, u_high3, cw3 = self._stage(unconfirmed, u_high, boxes, prev, classes, scores, trk_xyxy,
                                                     trk_prev, cfg.fuse_score, cfg.confirm_match_thresh, tent_mode)
        upd_rows.append(r3)
        upd_dets.append(d3)

        if cfg.chain_recenter and cfg.chain_mode != "none":
            for r, d, won in ((r1, d1, cw1), (r2, d2, cw2)):
                if np.any(won):
                    b = boxes[d[won]]
                    t.mean[r[won], :2] = 0.5 * (b[:, :2] + b[:, 2:])  # the detections' centres

        # Kalman update of every matched track at once (each track is matched in at most one stage).
        rows = np.concatenate(upd_rows)
        dets = np.concatenate(upd_dets)
        if len(rows):
            t.mean[rows], t.cov[rows] = self.kalman.update(t.mean[rows], t.cov[rows], xyxy_to_xyah(boxes[dets]))
            t.frame_id[rows] = frame
            t.score[rows] = scores[dets]
            if cfg.class_vote:
                np.add.at(t.votes, (rows, vote_col[dets]), scores[dets])
                col_class = np.fromiter(self._vote_cols, np.int64, len(self._vote_cols))  # column -> class id
                t.cls[rows] = col_class[np.argmax(t.votes[rows], axis=1)]  # a tie goes to the class seen first
            else:
                t.cls[rows] = classes[dets]
            t.last_det_xyxy[rows] = boxes[dets]
            t.length[rows] += 1
            t.length[refound] = 0
            t.state[rows] = _TRK
            t.activated[rows] = True
        t.state[newly_lost] = _LOST
        t.state[u_unconf] = _REM
        removed_now = np.zeros(n_slots, bool)
        removed_now[u_unconf] = True

        # Lost tracks past the buffer (the reference checks every track of its lost list, refound ones included).
        lost_list = np.flatnonzero(t.in_lost)
        timed_out = lost_list[frame - t.frame_id[lost_list] > self.max_time_lost]
        first_removal = timed_out[t.state[timed_out] != _REM]
        t.state[timed_out] = _REM
        removed_now[timed_out] = True

        # List bookkeeping, in the reference's order.
        activated_now = np.zeros(n_slots, bool)
        activated_now[rows] = True
        in_tracked = (t.in_tracked & (t.state == _TRK)) | activated_now
        in_lost = t.in_lost & ~in_tracked
        in_lost[newly_lost] = True
        in_lost &= ~t.ever_removed
        t.ever_removed |= removed_now
        if not cfg.keep_removed_one_frame:
            in_lost &= ~removed_now
        t.in_tracked, t.in_lost = in_tracked, in_lost

        # New tracks from the high detections left with a high enough score.
        new_dets = u_high3[scores[u_high3] >= cfg.new_track_thresh]
        n_new = len(new_dets)
        if n_new:
            mean0, cov0 = self.kalman.initiate(xyxy_to_xyah(boxes[new_dets]))
            votes0 = np.zeros((n_new, t.votes.shape[1]))
            if cfg.class_vote:
                votes0[np.arange(n_new), vote_col[new_dets]] = scores[new_dets]
            t.append(
                ids=self._ids.take(n_new), mean=mean0, cov=cov0,
                state=np.full(n_new, _TRK if frame == 1 else _TENT, np.int8), activated=np.full(n_new, frame == 1),
                frame_id=np.full(n_new, frame, np.int64), start_frame=np.full(n_new, frame, np.int64),
                score=scores[new_dets], cls=classes[new_dets], last_det_xyxy=boxes[new_dets],
                in_tracked=np.ones(n_new, bool), in_lost=np.zeros(n_new, bool), ever_removed=np.zeros(n_new, bool),
                length=np.zeros(n_new, np.int64), votes=votes0)

        # Duplicates between the tracked and the lost list: the shorter history goes (the tracked one on a tie).
        cur_xyxy = _state_to_xyxy(t.mean)
        a_rows = np.flatnonzero(t.in_tracked)
        b_rows = np.flatnonzero(t.in_lost)
        dropped = np.zeros(0, np.int64)
        if len(a_rows) and len(b_rows):
            pa, pb, iou = overlapping_pairs(cur_xyxy[a_rows], cur_xyxy[b_rows], cfg.iou_plus_one)
            dup = (1.0 - iou) < cfg.duplicate_max_cost
            pa, pb = a_rows[pa[dup]], b_rows[pb[dup]]
            if cfg.class_aware:
                same = t.cls[pa] == t.cls[pb]
                pa, pb = pa[same], pb[same]
            if len(pa):
                age_a = t.frame_id[pa] - t.start_frame[pa]
                age_b = t.frame_id[pb] - t.start_frame[pb]
                drop_b = np.unique(pb[age_a > age_b])
                drop_a = np.unique(pa[~(age_a > age_b)])
                t.in_tracked[drop_a] = False
                t.in_lost[drop_b] = False
                dropped = np.concatenate([drop_a, drop_b])

        if events is not None:
            self._events(events, frame, r1, d1, was_state1, cw1, r2, d2, cw2, r3, d3, cw3, newly_lost, u_unconf,
                         first_removal, dropped, n_slots, new_dets, boxes, scores, cur_xyxy)

        report = t.in_tracked & t.activated
        if cfg.report_new_min_score is not None:  # this frame's births scoring high enough, before confirmation
            report |= t.in_tracked & (t.start_frame == frame) & (t.score >= cfg.report_new_min_score)
        out = np.flatnonzero(report)
        det_of = np.full(len(t), -1, np.int64)  # (T,) each slot's detection of this frame (-1: none)
        det_of[rows] = dets
        det_of[n_slots:n_slots + n_new] = new_dets  # the births, appended after the frame's first slots
        result = FrameTracks(
            frame=frame, ids=t.ids[out].copy(), boxes_xyxy=cur_xyxy[out], scores=t.score[out].copy(),
            classes=t.cls[out].copy(), events=events if events is not None else [],
            camera_affine=None if self.last_camera_motion is None else self.last_camera_motion.copy(),
            det_index=det_of[out])
        t.select(t.in_tracked | t.in_lost)
        return result

    # ---------------------------------------------------------------------------------------------------- events
    def _events(self, ev, frame, r1, d1, was1, cw1, r2, d2, cw2, r3, d3, cw3, newly_lost, u_unconf, first_removal,
                dropped, n_slots, new_dets, boxes, scores, cur_xyxy):
        t = self._t
        ids = t.ids
        E = TrackEvent
        for r, d, was, won, box in zip(ids[r1].tolist(), scores[d1].tolist(), was1.tolist(), cw1.tolist(),
                                       list(boxes[d1])):
            if was == _TRK:
                kind, detail = ("chain_linked", "stage 1 (high score)") if won else ("matched", "stage 1")
            else:
                kind = "refound"
                detail = "after removal" if was == _REM else "was lost"
                if won:
                    detail += ", decided by the chain"
            ev.append(E(frame, r, kind, d, box, detail))
        for r, d, won, box in zip(ids[r2].tolist(), scores[d2].tolist(), cw2.tolist(), list(boxes[d2])):
            kind, detail = ("chain_linked", "stage 2 (low score)") if won else ("recovered_low", "stage 2")
            ev.append(E(frame, r, kind, d, box, detail))
        for r, d, won, box in zip(ids[r3].tolist(), scores[d3].tolist(), cw3.tolist(), list(boxes[d3])):
            ev.append(E(frame, r, "matched", d, box, "confirmed (stage 3)" + (", decided by the chain" if won else "")))
        born = "confirmed" if frame == 1 else "tentative"
        for r, d, box in zip(ids[n_slots:].tolist(), scores[new_dets].tolist(), list(boxes[new_dets])):
            ev.append(E(frame, r, "born", d, box, born))
        for rows, kind, detail in ((newly_lost, "lost", ""), (u_unconf, "removed", "tentative, not confirmed"),
                                   (first_removal, "removed", "lost longer than the buffer"),
                                   (dropped, "removed", "duplicate of a longer track")):
            for r, d, box in zip(ids[rows].tolist(), t.score[rows].tolist(), list(cur_xyxy[rows])):
                ev.append(E(frame, r, kind, d, box, detail))

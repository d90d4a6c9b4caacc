"""The per-frame event log for the viewer: which GT box was matched by which track, misses, false positives and
ID switches, as one pandas DataFrame.

Columns: ``frame, kind, gt_id, track_id, prev_track_id, category, x1, y1, x2, y2, iou, track_x1, track_y1,
track_x2, track_y2``. ``kind`` is 'match', 'idsw' (a match that is an ID switch: ``prev_track_id`` is the track
the GT object was last matched to, ``track_id`` the new one), 'miss' (GT box unmatched) or 'fp' (result box
unmatched). ``x1..y2`` is the GT box (the result box for 'fp'), ``track_*`` the result box (NaN for 'miss');
ids are -1 where they do not apply, ``iou`` is NaN for misses and false positives. Boxes are ``xyxy`` pixels.
``gt_id`` is the id in the GT file (the VisDrone protocol splits a track whose category changes; the log shows
the file's id). Rows are sorted by frame.
"""

from __future__ import annotations

import numpy as np

from mttjdt.eval.api import _check_protocol, check_rows
from mttjdt.eval.config import EvalConfig
from mttjdt.errors import InputError

__all__ = ["event_log", "EVENT_COLUMNS"]

EVENT_COLUMNS = ("frame", "kind", "gt_id", "track_id", "prev_track_id", "category", "x1", "y1", "x2", "y2", "iou",
                 "track_x1", "track_y1", "track_x2", "track_y2")
_KIND_ORDER = {"match": 0, "idsw": 1, "miss": 2, "fp": 3}


def _frame(parts):
    import pandas as pd

    cols = {k: np.concatenate([p[k] for p in parts]) if parts else np.zeros(0) for k in EVENT_COLUMNS}
    df = pd.DataFrame(cols, columns=list(EVENT_COLUMNS))
    for k in ("frame", "gt_id", "track_id", "prev_track_id", "category"):
        df[k] = df[k].astype("int64")
    df["kind"] = df["kind"].astype(object) if len(df) else df["kind"].astype(object)
    order = np.lexsort((df["kind"].map(_KIND_ORDER).to_numpy(), df["frame"].to_numpy())) if len(df) else []
    return df.iloc[order].reset_index(drop=True)


def _part(kind, frame, gt_id, track_id, prev, category, box, iou, tbox):
    n = len(frame)
    nan4 = np.full((n, 4), np.nan)
    box = nan4 if box is None else box
    tbox = nan4 if tbox is None else tbox
    return {
        "frame": np.asarray(frame, dtype=np.int64), "kind": np.array([kind] * n, dtype=object),
        "gt_id": np.asarray(gt_id, dtype=np.int64), "track_id": np.asarray(track_id, dtype=np.int64),
        "prev_track_id": np.asarray(prev, dtype=np.int64), "category": np.asarray(category, dtype=np.int64),
        "x1": box[:, 0], "y1": box[:, 1], "x2": box[:, 2], "y2": box[:, 3],
        "iou": np.full(n, np.nan) if iou is None else np.asarray(iou, dtype=np.float64),
        "track_x1": tbox[:, 0], "track_y1": tbox[:, 1], "track_x2": tbox[:, 2], "track_y2": tbox[:, 3],
    }


def event_log(gt_rows, res_rows, width: int | None = None, height: int | None = None, protocol: str = "visdrone",
              classes: str = "all", config: EvalConfig | None = None, gt_format: str = "visdrone"):
    """The event log of one sequence under ``protocol`` (the same matching the metrics count), a DataFrame with
    the columns described in the module docstring."""
    config = config or EvalConfig()
    cls = _check_protocol(protocol, classes)
    gt = check_rows(gt_rows, "gt_rows")
    res = check_rows(res_rows, "res_rows")
    if protocol == "visdrone":
        from mttjdt.eval.visdrone import clear_mot, prepare_visdrone

        if gt_format != "visdrone":
            raise InputError("the visdrone protocol needs VisDrone ground truth (categories 0..11)")
        if width is None or height is None:
            raise InputError("the visdrone protocol needs the image size (width, height)")
        p = prepare_visdrone(gt, res, int(width), int(height), cls, config)
        cr = clear_mot(p, config)
        rid_of_key = np.full(max(p.n_r_keys, 1), -1, dtype=np.int64)
        rid_of_key[p.r_key] = p.r_id
        mg, mr = cr.match_g, cr.match_r
        prev = np.where(cr.prev_r_key >= 0, rid_of_key[np.maximum(cr.prev_r_key, 0)], -1)
        parts = []
        for kind, sel in (("match", ~cr.switch), ("idsw", cr.switch)):
            g, r = mg[sel], mr[sel]
            parts.append(_part(kind, p.g_frames[g], p.g_id[g], p.r_id[r],
                               prev[sel] if kind == "idsw" else np.full(len(g), -1), p.g_class[g], p.g_xyxy[g],
                               cr.match_iou[sel], p.r_xyxy[r]))
        miss = np.ones(len(p.g_frames), dtype=bool)
        miss[mg] = False
        g = np.flatnonzero(miss)
        parts.append(_part("miss", p.g_frames[g], p.g_id[g], np.full(len(g), -1), np.full(len(g), -1),
                           p.g_class[g], p.g_xyxy[g], None, None))
        fp = np.ones(len(p.r_frames), dtype=bool)
        fp[mr] = False
        r = np.flatnonzero(fp)
        parts.append(_part("fp", p.r_frames[r], np.full(len(r), -1), p.r_id[r], np.full(len(r), -1),
                           p.r_class[r], p.r_xyxy[r], None, p.r_xyxy[r]))
        return _frame(parts)
    return _mot_event_log(gt, res, cls, gt_format, config)


def _mot_event_log(gt, res, cls, gt_format, config):
    from mttjdt.eval.mot import accumulate, prepare_mot

    p = prepare_mot(gt, res, cls, gt_format, config)
    parts = []
    for c in p.classes:
        acc = accumulate(p, c, config)
        ev = acc.mot_events
        if len(ev) == 0:
            continue
        ev = ev[ev["Type"].isin(["MATCH", "SWITCH", "MISS", "FP"])]
        frames = ev.index.get_level_values(0).to_numpy(dtype=np.int64)
        types = ev["Type"].to_numpy()
        oid = ev["OId"].to_numpy(dtype=np.float64)
        hid = ev["HId"].to_numpy(dtype=np.float64)
        dist = ev["D"].to_numpy(dtype=np.float64)
        gsel = np.flatnonzero(p.g_class == c)
        rsel = np.flatnonzero(p.r_class == c)
        gmap = {(int(f), int(i)): j for f, i, j in zip(p.g_frames[gsel], p.g_id[gsel], gsel)}
        rmap = {(int(f), int(i)): j for f, i, j in zip(p.r_frames[rsel], p.r_id[rsel], rsel)}
        last: dict[int, int] = {}
        rows = {k: [] for k in ("kind", "frame", "gt", "tr", "prev", "g", "r", "iou")}
        for f, ty, o, h, d in zip(frames, types, oid, hid, dist):
            kind = {"MATCH": "match", "SWITCH": "idsw", "MISS": "miss", "FP": "fp"}[ty]
            o_i = int(o) if np.isfinite(o) else -1
            h_i = int(h) if np.isfinite(h) else -1
            prev = -1
            if kind == "idsw":
                prev = last.get(o_i, -1)
            if kind in ("match", "idsw"):
                last[o_i] = h_i
            rows["kind"].append(kind)
            rows["frame"].append(int(f))
            rows["gt"].append(o_i)
            rows["tr"].append(h_i)
            rows["prev"].append(prev)
            rows["g"].append(gmap.get((int(f), o_i), -1) if o_i >= 0 else -1)
            rows["r"].append(rmap.get((int(f), h_i), -1) if h_i >= 0 else -1)
            rows["iou"].append(1.0 - d if np.isfinite(d) else np.nan)
        g = np.asarray(rows["g"], dtype=np.int64)
        r = np.asarray(rows["r"], dtype=np.int64)
        nan4 = np.full((len(g), 4), np.nan)
        gbox = np.where((g >= 0)[:, None], p.g_xyxy[np.maximum(g, 0)] if len(p.g_xyxy) else nan4, np.nan)
        rbox = np.where((r >= 0)[:, None], p.r_xyxy[np.maximum(r, 0)] if len(p.r_xyxy) else nan4, np.nan)
        kinds = np.asarray(rows["kind"], dtype=object)
        box = np.where((kinds == "fp")[:, None], rbox, gbox)
        part = _part("match", rows["frame"], rows["gt"], rows["tr"], rows["prev"], np.full(len(g), c), box,
                     rows["iou"], rbox)
        part["kind"] = kinds
        parts.append(part)
    return _frame(parts)

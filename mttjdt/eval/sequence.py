"""Per-(sequence, class) count records from a prepared sequence and its CLEAR-MOT matching.

Shapes: G = GT boxes, R = result boxes, K = matches, KG / KR = GT / result track keys, A = HOTA alphas.
"""

from __future__ import annotations

import numpy as np

from mttjdt.eval.config import EvalConfig
from mttjdt.eval.matching import frame_pairs
from mttjdt.eval.metrics import Counts, fragmentations, track_labels
from mttjdt.eval.scores import hota_sums, id_true_positives
from mttjdt.eval.visdrone import ClearResult, Prepared, clear_mot

__all__ = ["class_counts", "hota_class_arrays"]


def hota_class_arrays(p: Prepared, gi, ri, iou, config: EvalConfig):
    """HOTA sums per class of ``p.classes``: dict class -> (tp, fn, fp, assa_w, loca_w), each ``(A,)``."""
    cls_index = {c: i for i, c in enumerate(p.classes)}
    n_c = len(p.classes)
    g_group = np.array([cls_index[int(c)] for c in p.g_key_class], dtype=np.int64).reshape(-1)  # (KG,)
    tp, assa_w, loca_w = hota_sums(gi, ri, iou, p.g_key, p.r_key, p.n_g_keys, p.n_r_keys, g_group, n_c,
                                   config.hota_alphas)
    out = {}
    for c, i in cls_index.items():
        n_g = int(np.count_nonzero(p.g_class == c))
        n_r = int(np.count_nonzero(p.r_class == c))
        out[c] = (tp[:, i], n_g - tp[:, i], n_r - tp[:, i], assa_w[:, i], loca_w[:, i])
    return out


def class_counts(p: Prepared, config: EvalConfig, pairs=None) -> tuple[dict[int, Counts], ClearResult]:
    """One :class:`Counts` per class of ``p.classes`` (the classes that have GT in this sequence), and the
    CLEAR-MOT matching they count."""
    if pairs is None:
        pairs = frame_pairs(p.g_frames, p.g_xyxy, p.g_area, p.g_class, p.r_frames, p.r_xyxy, p.r_area,
                            p.r_class, p.num_frames)
    gi, ri, iou = pairs
    clear = clear_mot(p, config, pairs)
    id_g, _, id_n = id_true_positives(gi, ri, iou, p.g_key, p.r_key, p.n_r_keys, config.iou_threshold)
    hota = hota_class_arrays(p, gi, ri, iou, config)
    m_class = p.g_class[clear.match_g]
    lengths = np.bincount(p.g_key, minlength=p.n_g_keys)  # (KG,) rows per GT track
    tracked = np.bincount(p.g_key[clear.match_g], minlength=p.n_g_keys)  # (KG,)
    out = {}
    for c in p.classes:
        keys = np.flatnonzero(p.g_key_class == c)
        r_frames_c = p.r_frames[p.r_class == c]
        last_res = float(r_frames_c.max()) if len(r_frames_c) else -np.inf
        labels = track_labels(tracked[keys], lengths[keys], last_res, config.mostly_tracked, config.mostly_lost)
        sel = m_class == c
        mg = clear.match_g[sel]
        n_g = int(np.count_nonzero(p.g_class == c))
        n_r = len(r_frames_c)
        k = int(np.count_nonzero(sel))
        idtp = int(id_n[p.g_key_class[id_g] == c].sum()) if len(id_g) else 0
        tp, fn, fp, assa_w, loca_w = hota[c]
        out[c] = Counts(
            num_objects=n_g,
            num_predictions=n_r,
            matches=k,
            fp=n_r - k,
            fn=n_g - k,
            idsw=int(np.count_nonzero(clear.switch[sel])),
            dist_sum=float(np.sum(1.0 - clear.match_iou[sel])),
            gt_tracks=len(keys),
            mt=int(np.count_nonzero(labels == 1)),
            pt=int(np.count_nonzero(labels == 2)),
            ml=int(np.count_nonzero(labels == 3)),
            fm=fragmentations(p.g_key[mg], p.g_frames[mg]),
            idtp=idtp,
            idfp=n_r - idtp,
            idfn=n_g - idtp,
            hota_tp=tp.astype(float),
            hota_fn=fn.astype(float),
            hota_fp=fp.astype(float),
            hota_assa_w=assa_w,
            hota_loca_w=loca_w,
        )
    return out, clear

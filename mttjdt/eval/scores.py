"""ID measures (Ristani et al., as the toolkits compute them) and HOTA (TrackEval's definition) on sparse pairs.

Shapes: G = GT boxes, R = result boxes, P = (GT box, result box) pairs of the same frame with IoU > 0,
KG / KR = GT / result track keys (dense, unique per class), A = HOTA alphas, C = groups (classes).
"""

from __future__ import annotations

import numpy as np

from mttjdt.eval.matching import sparse_max_weight_matching

__all__ = ["id_true_positives", "hota_sums"]

_EPS = np.finfo("float").eps


def _pair_index(gk: np.ndarray, rk: np.ndarray, n_rk: int):
    """Dense index of each (gt key, result key) pair: ``(inverse (P,), unique gt keys, unique result keys)``."""
    code = gk.astype(np.int64) * max(int(n_rk), 1) + rk.astype(np.int64)
    uniq, inv = np.unique(code, return_inverse=True)
    return inv, uniq // max(int(n_rk), 1), uniq % max(int(n_rk), 1)


def id_true_positives(gi, ri, iou, g_key, r_key, n_r_keys: int, threshold: float):
    """The global GT-to-prediction trajectory matching of the ID measures.

    A frame pair counts iff ``IoU >= threshold`` (``costBlockMex``: a miss iff ``iou < threshold``). The optimal
    one-to-one matching of trajectories maximises the number of such frames (= minimises IDFP + IDFN).
    Returns ``(gt_key (M,), result_key (M,), frames (M,))`` of the matched trajectory pairs; IDTP is the sum.
    """
    ok = iou >= threshold
    if not ok.any():
        z = np.zeros(0, dtype=np.int64)
        return z, z.copy(), z.copy()
    gk, rk = g_key[gi[ok]], r_key[ri[ok]]
    inv, ug, ur = _pair_index(gk, rk, n_r_keys)
    counts = np.bincount(inv).astype(np.float64)  # (pairs,)
    chosen = sparse_max_weight_matching(ug, ur, counts, n_rows=len(g_key) and int(g_key.max()) + 1,
                                        n_cols=n_r_keys)
    return ug[chosen], ur[chosen], counts[chosen].astype(np.int64)


def hota_sums(gi, ri, sim, g_key, r_key, n_g_keys: int, n_r_keys: int, g_group_of_key, n_groups: int, alphas):
    """TrackEval's HOTA sums per group: ``(tp (A, C), assa_w (A, C), loca_w (A, C))``.

    ``gi``/``ri``/``sim``: the pairs and their similarity (IoU > 0); ``g_key (G,)`` and ``r_key (R,)``: the track
    key of every GT / result box (all boxes, matched or not); ``g_group_of_key (KG,)``: the group of each GT key
    (pairs only join keys of one group). FN = GT boxes - tp and FP = result boxes - tp, per group.
    Step 1 (global alignment): per frame, sim / (row sum + column sum - sim) is accumulated per key pair, giving
    A(g, r) = pmc / (n_g + n_r - pmc). Step 2: per frame, the assignment that maximises A * sim; a pair counts at
    alpha iff sim >= alpha - eps. AssA_w = sum over key pairs of m * m / max(1, n_g + n_r - m); LocA_w = sum of sim.
    """
    alphas = np.asarray(alphas, dtype=np.float64)
    n_a = len(alphas)
    tp = np.zeros((n_a, n_groups))
    assa_w = np.zeros((n_a, n_groups))
    loca_w = np.zeros((n_a, n_groups))
    if len(gi) == 0:
        return tp, assa_w, loca_w
    gcount = np.bincount(g_key, minlength=n_g_keys).astype(np.float64)  # (KG,)
    rcount = np.bincount(r_key, minlength=n_r_keys).astype(np.float64)  # (KR,)
    n_rows_g = int(max(gi.max() + 1, len(g_key)))
    n_rows_r = int(max(ri.max() + 1, len(r_key)))
    rowsum = np.bincount(gi, weights=sim, minlength=n_rows_g)  # (G,) sum over the frame's result boxes
    colsum = np.bincount(ri, weights=sim, minlength=n_rows_r)  # (R,) sum over the frame's GT boxes
    denom = rowsum[gi] + colsum[ri] - sim
    sim_iou = np.where(denom > _EPS, sim / np.where(denom > _EPS, denom, 1.0), 0.0)
    gk, rk = g_key[gi], r_key[ri]
    inv, ug, ur = _pair_index(gk, rk, n_r_keys)
    pmc = np.bincount(inv, weights=sim_iou)  # (pairs,)
    gas = pmc / (gcount[ug] + rcount[ur] - pmc)
    score = gas[inv] * sim  # (P,)
    pos = score > 0
    chosen = np.zeros(len(gi), dtype=bool)
    chosen[pos] = sparse_max_weight_matching(gi[pos], ri[pos], score[pos], n_rows=n_rows_g, n_cols=n_rows_r)
    c_sim = sim[chosen]
    c_pair = inv[chosen]
    c_group = g_group_of_key[ug[c_pair]]
    n_pairs = len(ug)
    pair_group = g_group_of_key[ug]
    for a, alpha in enumerate(alphas):
        m = c_sim >= alpha - _EPS
        tp[a] = np.bincount(c_group[m], minlength=n_groups)
        loca_w[a] = np.bincount(c_group[m], weights=c_sim[m], minlength=n_groups)
        mc = np.bincount(c_pair[m], minlength=n_pairs).astype(np.float64)  # (pairs,)
        ass = mc * mc / np.maximum(1.0, gcount[ug] + rcount[ur] - mc)
        assa_w[a] = np.bincount(pair_group, weights=ass, minlength=n_groups)
    return tp, assa_w, loca_w

"""Assignment and box-pair helpers shared by the protocols (numpy/scipy only).

Shapes: G = GT boxes, R = result boxes, P = candidate (GT, result) pairs.
IoU arithmetic follows the toolkits exactly: intersection from corner coordinates (``x2 = x + w``), areas from the
files' ``w * h`` (not from ``x2 - x1``), so that an IoU of exactly 0.5 stays exactly 0.5.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["iou_block", "frame_pairs", "sparse_max_weight_matching", "frame_bounds"]


def iou_block(a_xyxy: np.ndarray, a_area: np.ndarray, b_xyxy: np.ndarray, b_area: np.ndarray) -> np.ndarray:
    """IoU of every box of ``a`` (N, 4) with every box of ``b`` (M, 4): ``(N, M)``; a zero union gives 0."""
    iw = np.minimum(a_xyxy[:, None, 2], b_xyxy[None, :, 2]) - np.maximum(a_xyxy[:, None, 0], b_xyxy[None, :, 0])
    ih = np.minimum(a_xyxy[:, None, 3], b_xyxy[None, :, 3]) - np.maximum(a_xyxy[:, None, 1], b_xyxy[None, :, 1])
    inter = np.maximum(iw, 0.0) * np.maximum(ih, 0.0)  # (N, M)
    union = a_area[:, None] + b_area[None, :] - inter  # (N, M)
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def frame_bounds(frames_sorted: np.ndarray, num_frames: int) -> np.ndarray:
    """Row offsets of frames 1..num_frames in a frame-sorted array: rows of frame t are ``[b[t-1], b[t])``;
    ``(num_frames + 1,)``."""
    return np.searchsorted(frames_sorted, np.arange(1, num_frames + 2), side="left")


def frame_pairs(
    g_frames: np.ndarray,
    g_xyxy: np.ndarray,
    g_area: np.ndarray,
    g_group: np.ndarray,
    r_frames: np.ndarray,
    r_xyxy: np.ndarray,
    r_area: np.ndarray,
    r_group: np.ndarray,
    num_frames: int,
):
    """Every (GT row, result row) pair of the same frame and the same group (class) with IoU > 0.

    Inputs are sorted by frame (1-based). Returns ``(gi, ri, iou)``, each ``(P,)``, ordered by frame, then GT row,
    then result row. All frames at once: the rows of one (frame, group) form a block on each side, each GT row is
    paired with its block of result rows (in chunks of at most ``_PAIR_CHUNK`` candidate pairs), and the IoU is
    :func:`iou_block`'s arithmetic element by element, so the values are the same bit for bit.
    """
    del num_frames  # the blocks come from the rows themselves
    z = np.zeros(0, dtype=np.int64)
    if len(g_frames) == 0 or len(r_frames) == 0:
        return z, z.copy(), np.zeros(0)
    n_groups = int(max(np.max(g_group), np.max(r_group))) + 1
    g_code = g_frames.astype(np.int64) * n_groups + g_group.astype(np.int64)  # (G,) block of each row
    r_code = r_frames.astype(np.int64) * n_groups + r_group.astype(np.int64)  # (R,)
    r_order = np.argsort(r_code, kind="stable")  # result rows by block, in row order inside a block
    r_sorted = r_code[r_order]
    lo = np.searchsorted(r_sorted, g_code, side="left")  # (G,) each GT row's block of result rows
    cnt = np.searchsorted(r_sorted, g_code, side="right") - lo  # (G,)
    ends = np.cumsum(cnt)  # (G,) candidate pairs up to and including each GT row
    gis, ris, ious = [], [], []
    g0 = 0
    while g0 < len(g_frames):
        base = ends[g0 - 1] if g0 else 0
        g1 = max(int(np.searchsorted(ends, base + _PAIR_CHUNK, side="right")), g0 + 1)
        c = cnt[g0:g1]
        if c.sum():
            gi = np.repeat(np.arange(g0, g1), c)  # (P,) GT row of each candidate pair
            first = np.repeat(ends[g0:g1] - c - base, c)  # (P,) offset of the GT row's first pair
            ri = r_order[lo[gi] + np.arange(len(gi)) - first]  # (P,) its result row
            a, b = g_xyxy[gi], r_xyxy[ri]  # (P, 4) each
            iw = np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0])
            ih = np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1])
            inter = np.maximum(iw, 0.0) * np.maximum(ih, 0.0)  # (P,)
            union = g_area[gi] + r_area[ri] - inter  # (P,)
            iou = np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)
            keep = iou != 0
            gis.append(gi[keep])
            ris.append(ri[keep])
            ious.append(iou[keep])
        g0 = g1
    if not gis:
        return z, z.copy(), np.zeros(0)
    gi, ri, iou = np.concatenate(gis), np.concatenate(ris), np.concatenate(ious)
    if len(gi) > 1 and not np.all(np.diff(g_frames[gi]) >= 0):  # GT rows were not in frame order
        order = np.lexsort((ri, gi, g_frames[gi]))
        gi, ri, iou = gi[order], ri[order], iou[order]
    return gi, ri, iou


#: Candidate (GT, result) pairs evaluated at once by :func:`frame_pairs` (bounds its memory: ~100 MB).
_PAIR_CHUNK = 2_000_000


def sparse_max_weight_matching(rows: np.ndarray, cols: np.ndarray, weights: np.ndarray,
                                n_rows: int | None = None, n_cols: int | None = None) -> np.ndarray:
    """A maximum-weight one-to-one matching on a sparse bipartite graph given as edges (rows[e], cols[e], w[e] > 0).

    ``rows``/``cols`` are node indices below ``n_rows``/``n_cols`` (default: max + 1). Returns a boolean mask
    ``(E,)`` of the chosen edges. The graph is split into connected components; a component with a single row or
    a single column takes its heaviest edge, the others are solved by ``linear_sum_assignment`` on their dense
    block. The value equals one assignment on the full matrix (missing edges weigh 0).
    """
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    weights = np.asarray(weights, dtype=np.float64)
    n_e = len(rows)
    chosen = np.zeros(n_e, dtype=bool)
    if n_e == 0:
        return chosen
    n_r = int(rows.max()) + 1 if n_rows is None else int(n_rows)
    n_c = int(cols.max()) + 1 if n_cols is None else int(n_cols)
    deg_r = np.bincount(rows, minlength=n_r)
    deg_c = np.bincount(cols, minlength=n_c)
    # Edges whose row and column both have degree 1 are components of their own: always chosen.
    single = (deg_r[rows] == 1) & (deg_c[cols] == 1)
    chosen[single] = True
    rest = np.flatnonzero(~single)
    if len(rest) == 0:
        return chosen
    rr, rc = rows[rest], cols[rest]
    ur, r_idx = np.unique(rr, return_inverse=True)
    uc, c_idx = np.unique(rc, return_inverse=True)
    m_r = len(ur)
    graph = coo_matrix((np.ones(len(rest)), (r_idx, c_idx + m_r)), shape=(m_r + len(uc), m_r + len(uc)))
    _, comp = connected_components(graph, directed=False)
    e_comp = comp[r_idx]  # (E',) component of each remaining edge
    n_rows_c = np.bincount(comp[:m_r], minlength=comp.max() + 1)
    n_cols_c = np.bincount(comp[m_r:], minlength=comp.max() + 1)
    simple = (n_rows_c[e_comp] == 1) | (n_cols_c[e_comp] == 1)  # (E',) a star: one row or one column
    idx = np.flatnonzero(simple)
    if len(idx):  # the heaviest edge of each star (the first of equal maxima in edge order)
        order = idx[np.lexsort((idx, -weights[rest[idx]], e_comp[idx]))]
        first = np.ones(len(order), dtype=bool)
        first[1:] = e_comp[order[1:]] != e_comp[order[:-1]]
        chosen[rest[order[first]]] = True
    idx = np.flatnonzero(~simple)
    if len(idx):
        order = idx[np.argsort(e_comp[idx], kind="stable")]
        oc = e_comp[order]
        # local row / column numbers inside each component, for all components at once: dense ranks of
        # (component, node) minus the first rank of the component
        span = int(max(m_r, len(uc))) + 1
        _, g_r = np.unique(oc * span + r_idx[order], return_inverse=True)
        _, g_c = np.unique(oc * span + c_idx[order], return_inverse=True)
        g_r, g_c = g_r.reshape(-1), g_c.reshape(-1)
        starts = np.concatenate([[0], np.flatnonzero(np.diff(oc)) + 1])
        ends = np.append(starts[1:], len(order))
        w_all = weights[rest[order]]
        for s0, s1 in zip(starts.tolist(), ends.tolist()):
            li = g_r[s0:s1] - g_r[s0:s1].min()
            lj = g_c[s0:s1] - g_c[s0:s1].min()
            block = np.zeros((int(li.max()) + 1, int(lj.max()) + 1))  # (rows of the component, its columns)
            block[li, lj] = w_all[s0:s1]
            pick = np.full(block.shape, -1, dtype=np.int64)
            pick[li, lj] = rest[order[s0:s1]]
            br, bc = linear_sum_assignment(block, maximize=True)
            sel = pick[br, bc]
            sel = sel[sel >= 0]
            chosen[sel[weights[sel] > 0]] = True
    return chosen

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
    then result row.
    """
    gb = frame_bounds(g_frames, num_frames)
    rb = frame_bounds(r_frames, num_frames)
    gis, ris, ious = [], [], []
    for t in range(num_frames):
        g0, g1, r0, r1 = gb[t], gb[t + 1], rb[t], rb[t + 1]
        if g0 == g1 or r0 == r1:
            continue
        iou = iou_block(g_xyxy[g0:g1], g_area[g0:g1], r_xyxy[r0:r1], r_area[r0:r1])  # (n_g, n_r)
        iou[g_group[g0:g1, None] != r_group[None, r0:r1]] = 0.0
        gi, ri = np.nonzero(iou)
        gis.append(gi + g0)
        ris.append(ri + r0)
        ious.append(iou[gi, ri])
    if not gis:
        z = np.zeros(0, dtype=np.int64)
        return z, z.copy(), np.zeros(0)
    return np.concatenate(gis), np.concatenate(ris), np.concatenate(ious)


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
        splits = np.flatnonzero(np.diff(e_comp[order])) + 1
        for edges in np.split(order, splits):
            er, ec = r_idx[edges], c_idx[edges]
            lr, li = np.unique(er, return_inverse=True)
            lc, lj = np.unique(ec, return_inverse=True)
            block = np.zeros((len(lr), len(lc)))  # (rows of the component, cols of the component)
            block[li, lj] = weights[rest[edges]]
            pick = np.full((len(lr), len(lc)), -1, dtype=np.int64)
            pick[li, lj] = rest[edges]
            br, bc = linear_sum_assignment(block, maximize=True)
            sel = pick[br, bc]
            sel = sel[sel >= 0]
            chosen[sel[weights[sel] > 0]] = True
    return chosen

"""Optimal assignment with a cost limit, dense or per connected component of the sparse cost graph.

Semantics (those of ``lap.lapjv(cost, extend_cost=True, cost_limit=L)`` as the reference ByteTrack calls it): any
row and any column may stay unmatched at a price of ``L / 2`` each, so a pair ``(i, j)`` is worth taking only when
``cost[i, j] <= L`` and the solution maximises ``sum over pairs of (L - cost)``: the maximum-weight bipartite
matching with weights ``L - cost`` over the admissible pairs. This is *not* "assign everything, then drop pairs
above the limit", which can leave rows unmatched that had an admissible partner.

Sparse form: only admissible pairs (edges) are given. Rows and columns of different connected components of the
edge graph never compete, so each component is solved on its own small dense matrix (a component with one edge
is matched directly). The result equals the dense optimum (tests compare both with a brute force).

Shape legend: R = rows (tracks), C = columns (detections), E = edges, M = matches.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["assign_dense", "assign_sparse"]


def _unmatched(n: int, matched: np.ndarray) -> np.ndarray:
    mask = np.ones(n, dtype=bool)
    mask[matched] = False
    return np.flatnonzero(mask)


def assign_dense(cost: np.ndarray, cost_limit: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Assignment on a dense ``(R, C)`` cost matrix: ``(matches (M, 2), unmatched_rows, unmatched_cols)``.

    Pairs with cost above ``cost_limit`` (or non-finite) are never matched; matches are sorted by row.
    """
    cost = np.asarray(cost, dtype=np.float64)
    if cost.ndim != 2:
        raise ValueError(f"assign_dense: expected a 2-D cost matrix, got shape {cost.shape}")
    rows, cols = np.nonzero(np.isfinite(cost) & (cost <= cost_limit))
    return assign_sparse(cost.shape[0], cost.shape[1], rows, cols, cost[rows, cols], cost_limit)


def assign_sparse(
    n_rows: int, n_cols: int, rows: np.ndarray, cols: np.ndarray, costs: np.ndarray, cost_limit: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Assignment over the listed pairs only (every unlisted pair is inadmissible).

    ``rows``, ``cols``, ``costs`` (E,) list the candidate pairs (no duplicates); pairs with ``cost > cost_limit``
    are ignored. Returns ``(matches (M, 2) int64 sorted by row, unmatched_rows (R - M,), unmatched_cols (C - M,))``.
    """
    rows = np.asarray(rows, dtype=np.int64).reshape(-1)
    cols = np.asarray(cols, dtype=np.int64).reshape(-1)
    costs = np.asarray(costs, dtype=np.float64).reshape(-1)
    ok = np.isfinite(costs) & (costs <= cost_limit)
    rows, cols, costs = rows[ok], cols[ok], costs[ok]
    empty = np.zeros((0, 2), dtype=np.int64)
    if len(rows) == 0:
        return empty, np.arange(n_rows, dtype=np.int64), np.arange(n_cols, dtype=np.int64)
    weights = cost_limit - costs  # (E,) >= 0

    # Components of the bipartite graph on the rows and columns that have edges (nodes: rows, then columns).
    used_r, r_local = np.unique(rows, return_inverse=True)
    used_c, c_local = np.unique(cols, return_inverse=True)
    nr, nc = len(used_r), len(used_c)
    graph = coo_matrix((np.ones(len(rows)), (r_local, nr + c_local)), shape=(nr + nc, nr + nc))
    n_comp, labels = connected_components(graph, directed=False)
    edge_comp = labels[r_local]  # (E,)
    edges_per_comp = np.bincount(edge_comp, minlength=n_comp)

    matched_r: list[np.ndarray] = []
    matched_c: list[np.ndarray] = []
    single = edges_per_comp[edge_comp] == 1  # an isolated edge: take it
    matched_r.append(rows[single])
    matched_c.append(cols[single])

    multi = np.flatnonzero(~single)
    if len(multi):
        order = multi[np.argsort(edge_comp[multi], kind="stable")]
        comp_sorted = edge_comp[order]
        bounds = np.flatnonzero(np.diff(comp_sorted)) + 1
        for chunk in np.split(order, bounds):
            er, ec, ew = rows[chunk], cols[chunk], weights[chunk]
            ur, lr = np.unique(er, return_inverse=True)
            uc, lc = np.unique(ec, return_inverse=True)
            w = np.zeros((len(ur), len(uc)))  # (r, c) dense weights of this component; 0 = no edge
            admissible = np.zeros((len(ur), len(uc)), dtype=bool)
            w[lr, lc] = ew
            admissible[lr, lc] = True
            ri, ci = linear_sum_assignment(w, maximize=True)
            keep = admissible[ri, ci]
            matched_r.append(ur[ri[keep]])
            matched_c.append(uc[ci[keep]])

    mr = np.concatenate(matched_r)
    mc = np.concatenate(matched_c)
    srt = np.argsort(mr, kind="stable")
    matches = np.stack([mr[srt], mc[srt]], axis=1).astype(np.int64)  # (M, 2)
    return matches, _unmatched(n_rows, matches[:, 0]), _unmatched(n_cols, matches[:, 1])

"""Optimal assignment with a cost limit, dense or per connected component of the sparse cost graph.

Semantics (those of ``lap.lapjv(cost, extend_cost=True, cost_limit=L)`` as the reference ByteTrack calls it): any
row and any column may stay unmatched at a price of ``L / 2`` each, so a pair ``(i, j)`` is worth taking only when
``cost[i, j] <= L`` and the solution maximises ``sum over pairs of (L - cost)``: the maximum-weight bipartite
matching with weights ``L - cost`` over the admissible pairs. This is *not* "assign everything, then drop pairs
above the limit", which can leave rows unmatched that had an admissible partner.

Sparse form: only admissible pairs (edges) are given. Rows and columns of different connected components of the
edge graph never compete, so each component is solved on its own small dense matrix (a component with one edge
or a star, one row or one column, takes its heaviest edge). The result equals the dense optimum (tests compare both with a brute force).

Shape legend: R = rows (tracks), C = columns (detections), E = edges, M = matches.
"""

from __future__ import annotations

import sys

import numpy as np

__all__ = ["assign_dense", "assign_sparse"]

_LSA = None  # scipy's linear_sum_assignment, loaded on first use (see _linear_sum_assignment)


def _linear_sum_assignment():
    """scipy's ``linear_sum_assignment``, loaded on first use without importing all of ``scipy.optimize``.

    ``import scipy.optimize`` costs 0.3-0.9 s (it pulls in scipy.linalg, sparse and the whole optimizer zoo), which
    is most of a short ``mttjdt track-dets`` run. The solver itself is one compiled module,
    ``scipy/optimize/_lsap*.so``, that needs nothing but numpy: it is loaded from its file under its own name
    (a later ``import scipy.optimize`` reuses it). If that ever fails (another scipy layout), the ordinary import.
    """
    global _LSA
    if _LSA is not None:
        return _LSA
    name = "scipy.optimize._lsap"
    try:
        if name not in sys.modules and "scipy.optimize" not in sys.modules:
            import importlib.machinery
            import importlib.util
            import os

            root = importlib.util.find_spec("scipy")
            folder = os.path.join(os.path.dirname(root.origin), "optimize")
            for suffix in importlib.machinery.EXTENSION_SUFFIXES:
                path = os.path.join(folder, "_lsap" + suffix)
                if os.path.isfile(path):
                    loader = importlib.machinery.ExtensionFileLoader(name, path)
                    spec = importlib.util.spec_from_file_location(name, path, loader=loader)
                    module = importlib.util.module_from_spec(spec)
                    loader.exec_module(module)
                    sys.modules[name] = module
                    break
        _LSA = sys.modules[name].linear_sum_assignment
    except Exception:  # noqa: BLE001 - any surprise: the ordinary, slower import
        from scipy.optimize import linear_sum_assignment

        _LSA = linear_sum_assignment
    return _LSA


def _unmatched(n: int, matched: np.ndarray) -> np.ndarray:
    mask = np.ones(n, dtype=bool)
    mask[matched] = False
    return np.flatnonzero(mask)


def connected_components(n_nodes: int, u: np.ndarray, v: np.ndarray) -> tuple[int, np.ndarray]:
    """Components of an undirected graph given by edge lists ``u``, ``v`` (E,): ``(n_comp, labels (n_nodes,))``.

    Min-label propagation along the edges with pointer jumping (each node points at the smallest node id known in
    its component, and pointers are followed until they settle): a few vectorised passes for the small, shallow
    components of tracking, without the set-up cost of a sparse matrix.
    """
    label = np.arange(n_nodes, dtype=np.int64)
    while True:
        m = np.minimum(label[u], label[v])  # (E,)
        new = label.copy()
        np.minimum.at(new, u, m)
        np.minimum.at(new, v, m)
        while True:  # pointer jumping: new[x] <= x, follow to the root
            nxt = new[new]
            if np.array_equal(nxt, new):
                break
            new = nxt
        if np.array_equal(new, label):
            break
        label = new
    roots, labels = np.unique(label, return_inverse=True)
    return len(roots), labels.reshape(-1)  # (n_nodes,)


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
    rows = np.asarray(rows, dtype=np.int64).reshape(-1)  # (E,)
    cols = np.asarray(cols, dtype=np.int64).reshape(-1)  # (E,)
    costs = np.asarray(costs, dtype=np.float64).reshape(-1)  # (E,)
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
    n_comp, labels = connected_components(nr + nc, r_local, nr + c_local)
    edge_comp = labels[r_local]  # (E,)
    edges_per_comp = np.bincount(edge_comp, minlength=n_comp)
    rows_per_comp = np.bincount(labels[:nr], minlength=n_comp)
    cols_per_comp = np.bincount(labels[nr:], minlength=n_comp)

    # Stars (one row or one column): the heaviest edge wins; this covers isolated pairs too.
    star = (rows_per_comp[edge_comp] == 1) | (cols_per_comp[edge_comp] == 1)  # (E,)
    se = np.flatnonzero(star)
    se = se[np.lexsort((-weights[se], edge_comp[se]))]  # by component, heaviest first
    first = np.ones(len(se), dtype=bool)
    first[1:] = edge_comp[se[1:]] != edge_comp[se[:-1]]
    best = se[first]
    matched_r = [rows[best]]
    matched_c = [cols[best]]

    # Other components: a small dense problem each, indexed by each node's rank inside its component.
    general = ~star
    if np.any(general):
        rank = np.empty(nr + nc, dtype=np.int64)
        for lo_node, hi_node in ((0, nr), (nr, nr + nc)):
            lab = labels[lo_node:hi_node]
            order = np.argsort(lab, kind="stable")
            starts = np.zeros(n_comp + 1, dtype=np.int64)
            np.cumsum(np.bincount(lab, minlength=n_comp), out=starts[1:])
            rk = np.empty(len(lab), dtype=np.int64)
            rk[order] = np.arange(len(lab)) - starts[lab[order]]
            rank[lo_node:hi_node] = rk
        ge = np.flatnonzero(general)
        ge = ge[np.argsort(edge_comp[ge], kind="stable")]
        bounds = np.flatnonzero(np.diff(edge_comp[ge])) + 1
        lr_all = rank[r_local]
        lc_all = rank[nr + c_local]
        linear_sum_assignment = _linear_sum_assignment()
        for chunk in np.split(ge, bounds):
            comp = edge_comp[chunk[0]]
            lr, lc = lr_all[chunk], lc_all[chunk]
            w = np.zeros((rows_per_comp[comp], cols_per_comp[comp]))  # (r, c) dense weights; 0 = no edge
            w[lr, lc] = weights[chunk]
            edge_id = np.full(w.shape, -1, dtype=np.int64)
            edge_id[lr, lc] = chunk
            ri, ci = linear_sum_assignment(w, maximize=True)
            picked = edge_id[ri, ci]
            picked = picked[picked >= 0]
            matched_r.append(rows[picked])
            matched_c.append(cols[picked])

    mr = np.concatenate(matched_r)
    mc = np.concatenate(matched_c)
    srt = np.argsort(mr, kind="stable")
    matches = np.stack([mr[srt], mc[srt]], axis=1).astype(np.int64)  # (M, 2)
    return matches, _unmatched(n_rows, matches[:, 0]), _unmatched(n_cols, matches[:, 1])

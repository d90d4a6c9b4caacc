"""Property tests: sparse IoU pairs equal the dense matrix; the per-component assignment equals the optimum."""

import itertools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mttjdt.geometry import iou_matrix
from mttjdt.tracking import assign_dense, assign_sparse
from mttjdt.tracking.iou import overlapping_pairs, pair_iou


def _boxes(draw, n, span):
    xy = draw(arrays(np.float64, (n, 2), elements=st.floats(-50, span, allow_nan=False)))
    wh = draw(arrays(np.float64, (n, 2), elements=st.floats(0, 60, allow_nan=False)))
    return np.concatenate([xy, xy + wh], axis=1)


@st.composite
def box_sets(draw):
    span = draw(st.sampled_from([100.0, 400.0, 2000.0]))
    na = draw(st.integers(0, 90))
    nb = draw(st.integers(0, 90))
    return _boxes(draw, na, span), _boxes(draw, nb, span), draw(st.booleans())


@settings(max_examples=150, deadline=None)
@given(box_sets())
def test_overlapping_pairs_equal_the_dense_iou_matrix(sets):
    a, b, plus_one = sets
    ia, ib, v = overlapping_pairs(a, b, plus_one)
    dense = iou_matrix(a, b, plus_one=plus_one)
    got = np.zeros_like(dense)
    got[ia, ib] = v
    assert len(set(zip(ia.tolist(), ib.tolist()))) == len(ia)  # no pair twice
    np.testing.assert_array_equal(got, dense)  # same values, bit for bit
    assert np.all((dense >= 0) & (dense <= 1))
    np.testing.assert_array_equal(dense, iou_matrix(b, a, plus_one=plus_one).T)  # symmetric


def test_overlapping_pairs_large_sparse_scene():
    rng = np.random.default_rng(0)
    c = rng.uniform(0, 4000, (3000, 2))
    wh = rng.uniform(5, 30, (3000, 2))
    a = np.concatenate([c, c + wh], 1)
    b = a + rng.normal(0, 3, a.shape)
    ia, ib, v = overlapping_pairs(a, b, True)
    dense = iou_matrix(a, b, plus_one=True)
    assert len(ia) == np.count_nonzero(dense)
    np.testing.assert_array_equal(dense[ia, ib], v)


def test_iou_simple_values():
    a = np.array([[0.0, 0, 10, 10]])
    assert pair_iou(a, a, False)[0] == 1.0
    assert pair_iou(a, a + [5, 0, 5, 0], False)[0] == pytest.approx(50 / 150)
    # +1 convention: 11x11 boxes, overlap 6x11
    assert pair_iou(a, a + [5, 0, 5, 0], True)[0] == pytest.approx(66 / (121 * 2 - 66))
    assert overlapping_pairs(np.zeros((0, 4)), a, True)[0].shape == (0,)
    assert overlapping_pairs(a, a + 100, True)[0].shape == (0,)


def _brute_force(cost, limit):
    """Best total weight sum(limit - cost) over every partial matching with admissible pairs."""
    n, m = cost.shape
    best = 0.0
    for k in range(1, min(n, m) + 1):
        for rows in itertools.combinations(range(n), k):
            for cols in itertools.permutations(range(m), k):
                c = cost[list(rows), list(cols)]
                if np.all(c <= limit):
                    best = max(best, float(np.sum(limit - c)))
    return best


@st.composite
def cost_problems(draw):
    n = draw(st.integers(0, 5))
    m = draw(st.integers(0, 5))
    cost = draw(arrays(np.float64, (n, m), elements=st.floats(0, 1.2, allow_nan=False)))
    inadmissible = draw(arrays(np.bool_, (n, m)))
    cost = np.where(inadmissible, np.inf, cost)
    return cost, draw(st.sampled_from([0.5, 0.7, 0.8, 1.0]))


@settings(max_examples=300, deadline=None)
@given(cost_problems())
def test_assignment_equals_the_brute_force_optimum(problem):
    cost, limit = problem
    matches, ur, uc = assign_dense(cost, limit)
    n, m = cost.shape
    # A valid partial matching of admissible pairs ...
    assert len(set(matches[:, 0].tolist())) == len(matches) and len(set(matches[:, 1].tolist())) == len(matches)
    assert sorted(matches[:, 0].tolist() + ur.tolist()) == list(range(n))
    assert sorted(matches[:, 1].tolist() + uc.tolist()) == list(range(m))
    got = cost[matches[:, 0], matches[:, 1]] if len(matches) else np.zeros(0)
    assert np.all(got <= limit)
    # ... of maximal weight.
    assert float(np.sum(limit - got)) == pytest.approx(_brute_force(cost, limit), abs=1e-9)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 40), st.integers(0, 40), st.floats(0.02, 0.3), st.integers(0, 2**31 - 1))
def test_sparse_per_component_equals_dense_scipy_optimum(n, m, density, seed):
    """Big sparse problems: solving each component apart gives the matches of one dense optimal assignment."""
    from scipy.optimize import linear_sum_assignment

    rng = np.random.default_rng(seed)
    cost = np.where(rng.random((n, m)) < density, rng.uniform(0, 1, (n, m)), np.inf)
    limit = 0.8
    rows, cols = np.nonzero(np.isfinite(cost))
    matches, _, _ = assign_sparse(n, m, rows, cols, cost[rows, cols], limit)
    w = np.where(cost <= limit, limit - cost, 0.0)
    if n and m:
        ri, ci = linear_sum_assignment(w, maximize=True)
        keep = cost[ri, ci] <= limit
        dense = sorted(zip(ri[keep].tolist(), ci[keep].tolist()))
    else:
        dense = []
    # continuous random costs: the optimum is unique, so the matches themselves agree
    assert sorted(map(tuple, matches.tolist())) == dense


def test_cost_limit_semantics_differ_from_assign_then_drop():
    """The reference's capped optimum, not "Hungarian on everything, then drop pairs above the limit"."""
    from scipy.optimize import linear_sum_assignment

    cost = np.array([[0.1, 0.45], [0.45, 2.0]])
    matches, ur, uc = assign_dense(cost, 0.5)
    assert matches.tolist() == [[0, 0]] and ur.tolist() == [1] and uc.tolist() == [1]
    ri, ci = linear_sum_assignment(cost)
    assert sorted(zip(ri.tolist(), ci.tolist())) == [(0, 1), (1, 0)]  # would have given two other matches


def test_cost_equal_to_the_limit_is_accepted():
    matches, _, _ = assign_dense(np.array([[0.5]]), 0.5)
    assert matches.tolist() == [[0, 0]]
    matches, ur, uc = assign_dense(np.array([[0.5000001]]), 0.5)
    assert len(matches) == 0 and ur.tolist() == [0] and uc.tolist() == [0]


def test_assignment_matches_lap_when_available():
    lap = pytest.importorskip("lap")
    rng = np.random.default_rng(5)
    for _ in range(200):
        n, m = rng.integers(1, 12, 2)
        cost = np.where(rng.random((n, m)) < 0.5, rng.uniform(0, 1, (n, m)), 1.0)
        _, x, _ = lap.lapjv(cost, extend_cost=True, cost_limit=0.8)
        ref = sorted((i, int(j)) for i, j in enumerate(x) if j >= 0)
        got = sorted(map(tuple, assign_dense(cost, 0.8)[0].tolist()))
        assert got == ref


def test_empty_assignments():
    for shape in [(0, 0), (0, 3), (4, 0)]:
        matches, ur, uc = assign_dense(np.zeros(shape), 0.8)
        assert matches.shape == (0, 2) and len(ur) == shape[0] and len(uc) == shape[1]
    matches, ur, uc = assign_sparse(3, 3, [], [], [], 0.8)
    assert matches.shape == (0, 2) and ur.tolist() == [0, 1, 2]


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 60), st.integers(0, 2**31 - 1), st.floats(0.0, 3.0))
def test_connected_components_equal_scipy(n, seed, degree):
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components as scipy_cc

    from mttjdt.tracking.assignment import connected_components

    rng = np.random.default_rng(seed)
    e = int(degree * n)
    u, v = rng.integers(0, n, e), rng.integers(0, n, e)
    k, lab = connected_components(n, u, v)
    k2, lab2 = scipy_cc(coo_matrix((np.ones(e), (u, v)), shape=(n, n)), directed=False)
    assert k == k2
    # same partition (labels may be numbered differently)
    assert len(set(zip(lab.tolist(), lab2.tolist()))) == k


def test_connected_components_long_chain():
    from mttjdt.tracking.assignment import connected_components

    n = 500
    perm = np.random.default_rng(0).permutation(n)
    k, lab = connected_components(n, perm[:-1], perm[1:])  # one path through every node, in random order
    assert k == 1 and set(lab.tolist()) == {0}

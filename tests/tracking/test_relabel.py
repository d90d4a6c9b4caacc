"""Class by track: every row of a track labelled with the class its whole life voted for."""

from __future__ import annotations

import numpy as np
import pytest

from mttjdt.tracking.relabel import relabel_by_track


def test_each_track_takes_the_class_of_its_largest_summed_score():
    # track 7: car 0.9 + 0.8 = 1.7 against van 0.95 -> car everywhere; track 3: one van row only -> van;
    # track 5: a tie (0.5 car, 0.5 truck) goes to the class seen first (truck, its first row)
    ids = np.array([7, 7, 3, 7, 5, 5])
    classes = np.array([5, 4, 5, 4, 6, 4])
    scores = np.array([0.95, 0.9, 0.7, 0.8, 0.5, 0.5])
    np.testing.assert_array_equal(relabel_by_track(ids, classes, scores), [4, 4, 5, 4, 6, 6])


def test_empty_and_mismatched_inputs():
    out = relabel_by_track(np.zeros(0), np.zeros(0), np.zeros(0))
    assert out.shape == (0,) and out.dtype == np.int64
    with pytest.raises(ValueError, match="one length"):
        relabel_by_track(np.zeros(2), np.zeros(3), np.zeros(2))


def test_a_random_table_against_a_loop():
    rng = np.random.default_rng(0)
    ids, classes, scores = rng.integers(0, 20, 500), rng.integers(1, 11, 500), rng.random(500)
    got = relabel_by_track(ids, classes, scores)
    for tid in np.unique(ids):
        rows = np.flatnonzero(ids == tid)
        sums = {}
        for r in rows:
            sums[int(classes[r])] = sums.get(int(classes[r]), 0.0) + scores[r]
        best = max(sums.values())
        want = next(int(classes[r]) for r in rows if np.isclose(sums[int(classes[r])], best))
        assert set(got[rows].tolist()) == {want}

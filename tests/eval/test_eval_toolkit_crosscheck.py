"""The fast visdrone protocol equals a literal, slow transcription of the toolkit (tests/eval/toolkit_literal.py)
on random sequences with ignored regions, several classes, annotation gaps, category changes, exact ties, ID
switches and results beyond the last GT frame."""

import numpy as np
import pytest

import toolkit_literal
from mttjdt.eval import EvalConfig, evaluate_sequence

W, H = 160, 120


def random_sequence(rng):
    gt, res = [], []
    n_f = int(rng.integers(8, 20))
    for t in range(int(rng.integers(3, 9))):
        s = int(rng.integers(1, n_f))
        e = int(rng.integers(s, n_f + 1))
        x, y = rng.uniform(-5, W - 20), rng.uniform(-5, H - 20)
        w, h = rng.integers(6, 30), rng.integers(6, 30)
        cat = int(rng.choice([1, 4, 5]))
        tid = 100 + t
        switch = int(rng.integers(s, e + 1))
        for f in range(s, e + 1):
            if rng.random() < 0.1:
                continue  # annotation gap
            if rng.random() < 0.08:
                cat = int(rng.choice([1, 4, 5]))  # category change inside a track
            bx, by = x + f, y + 0.5 * f
            gt.append([f, t + 1, bx, by, w, h, 1, cat, 0, 0])
            if rng.random() < 0.8:
                rid = tid + (50 if f >= switch else 0)
                rc = cat if rng.random() < 0.9 else 4
                res.append([f, rid, round(bx + rng.normal(0, 2), 2), round(by + rng.normal(0, 2), 2), w, h, 1, rc,
                            -1, -1])
            if rng.random() < 0.05:  # an identical twin GT box: a tie for the assignment
                gt.append([f, 50 + t, bx, by, w, h, 1, cat, 0, 0])
    for f in range(1, n_f + 3):  # false positives, some beyond the last GT frame
        if rng.random() < 0.5:
            res.append([f, 900 + f, rng.uniform(0, W), rng.uniform(0, H), 15, 15, 1, int(rng.choice([1, 4, 5, 9])),
                        -1, -1])
    for f in range(1, n_f + 1):  # ignored regions (0 and 11), sometimes overlapping
        for k in range(int(rng.integers(0, 3))):
            gt.append([f, 1000 + k, rng.uniform(-10, W), rng.uniform(-10, H), rng.uniform(5, 60), rng.uniform(5, 50),
                       0, int(rng.choice([0, 11])), 0, 0])
    gt = np.asarray(gt, dtype=float).reshape(-1, 10)
    res = np.asarray(res, dtype=float).reshape(-1, 10)
    # The toolkit keeps the last of duplicate (frame, id) rows; the random data has none.
    return gt, res


@pytest.mark.parametrize("seed", range(25))
def test_fast_equals_literal(seed):
    rng = np.random.default_rng(seed)
    gt, res = random_sequence(rng)
    want = toolkit_literal.evaluate(gt, res, W, H, (1, 4, 5, 9))
    got = evaluate_sequence(gt, res, W, H, "visdrone", "all", EvalConfig()).counts_per_class
    assert set(got) == set(want)
    for c, w in want.items():
        g = got[c]
        have = dict(matches=g.matches, fp=g.fp, fn=g.fn, idsw=g.idsw, gt_tracks=g.gt_tracks, mt=g.mt, pt=g.pt,
                    ml=g.ml, fm=g.fm, idtp=g.idtp, num_objects=g.num_objects, num_predictions=g.num_predictions)
        assert have == {k: w[k] for k in have}, c
        assert g.dist_sum == pytest.approx(w["dist_sum"], abs=1e-9)

"""Repairs on ground-truth identity (mttjdt.eval.repair): on a case built from the ground truth with errors of known
kinds injected, each kind repaired alone gains exactly (its count) / (GT boxes) in MOTA -- the counts come from how
the case was built, not from the code under test -- and every kind repaired gives MOTA 1 and IDF1 1."""

from __future__ import annotations

import numpy as np
import pytest

from mttjdt.errors import InputError
from mttjdt.eval import event_log
from mttjdt.eval.api import evaluate_sequence
from mttjdt.eval.attribution import SequenceEvidence, attribute_errors
from mttjdt.eval.repair import one_identity_per_object, repair_all, repair_errors, repair_family

W, H = 1000, 600
SIDE = 30.0


def _row(frame, oid, x, y, cat, w=SIDE, h=SIDE, score=1.0):
    return [frame, oid, x, y, w, h, score, cat, 0, 0]


def _case(seed: int = 0, frames: int = 20):
    """Ground truth: 40 objects on a grid (never overlapping), classes car (4) and pedestrian (1), drifting a
    pixel a frame; 809 boxes after 11 are removed (annotation gaps that are no error). Results: the ground truth
    with errors injected on separate objects, each counted here as it is injected."""
    rng = np.random.default_rng(seed)
    gt = []
    for k in range(40):
        x0, y0 = 40 + 110 * (k % 8), 40 + 110 * (k // 8)
        cat = 4 if k % 3 else 1
        gt += [_row(f, k + 1, x0 + f, y0, cat) for f in range(1, frames + 1)]
    gt = np.asarray(gt, dtype=np.float64)  # (800, 10)
    # 9 extra boxes of an object that enters late (no error) -> 809 GT boxes; gaps are removed below
    late = np.asarray([_row(f, 41, 900, 500, 4) for f in range(12, frames + 1)], dtype=np.float64)
    gt = np.concatenate([gt, late])
    objects = rng.permutation(40) + 1  # disjoint sets of objects per error kind
    dropped, wrong_class, mislocalised, switched = objects[:4], objects[4:8], objects[8:12], objects[12:16]
    dup_on, count = objects[16:22], {}
    res = gt.copy()
    res[:, 6] = 0.9
    keep = np.ones(len(res), dtype=bool)
    # missed boxes: 2 frames each of 4 objects
    n = 0
    for o in dropped:
        for f in (5, 6):
            keep[(res[:, 1] == o) & (res[:, 0] == f)] = False
            n += 1
    count["missed"] = n
    # wrong class: frames 3..5 of 4 objects say the other class (both classes have GT): an FN and an FP each
    n = 0
    for o in wrong_class:
        sel = (res[:, 1] == o) & np.isin(res[:, 0], [3, 4, 5])
        res[sel, 7] = np.where(res[sel, 7] == 4, 1, 4)
        n += int(sel.sum())
    count["wrong_class"] = 2 * n
    # mislocalised: frames 8..9 shifted by 2/3 of a side (IoU 0.2): an FN and an FP each
    n = 0
    for o in mislocalised:
        sel = (res[:, 1] == o) & np.isin(res[:, 0], [8, 9])
        res[sel, 2] += 20.0
        n += int(sel.sum())
    count["mislocalised"] = 2 * n
    # ID switches: from frame 10 on the object's result rows carry a new id: exactly one switch each
    for o in switched:
        res[(res[:, 1] == o) & (res[:, 0] >= 10), 1] = 100 + o
    count["id_switch"] = len(switched)
    # duplicates: a second box 3 px off (IoU ~0.82) under a fresh id, frames 2 and 7
    extra = []
    for o in dup_on:
        for f in (2, 7):
            g = gt[(gt[:, 1] == o) & (gt[:, 0] == f)][0]
            extra.append(_row(f, 500 + o, g[2] + 3, g[3], g[7], score=0.4))
    count["duplicate"] = len(extra)
    # background: boxes in the empty band below the grid (y 590+ is past every object), one a frame for 7 frames
    bg = [_row(f, 900, 20 + 5 * f, 560, 4, score=0.3) for f in range(1, 8)]
    count["background"] = len(bg)
    res = np.concatenate([res[keep], np.asarray(extra + bg, dtype=np.float64)])
    return gt, res, count


def _log_and_errors(gt, res):
    log = event_log(gt, res, W, H, protocol="visdrone", classes="all")
    return log, attribute_errors(log, SequenceEvidence(gt_rows=gt, result_rows=res))


def test_the_injected_counts_are_what_the_evaluator_counts():
    gt, res, count = _case()
    m = evaluate_sequence(gt, res, W, H).metrics
    assert len(gt) == 809
    assert m["IDSW"] == count["id_switch"] == 4
    assert m["FN"] == count["missed"] + count["wrong_class"] // 2 + count["mislocalised"] // 2
    assert m["FP"] == (count["duplicate"] + count["background"] + count["wrong_class"] // 2
                       + count["mislocalised"] // 2)


def test_each_kind_repaired_alone_gains_exactly_its_count_over_the_gt_boxes():
    gt, res, count = _case()
    log, errors = _log_and_errors(gt, res)
    fam = repair_family(errors)
    base = evaluate_sequence(gt, res, W, H).metrics
    assert fam.value_counts().to_dict() == count
    for kind, n in count.items():
        fixed = repair_errors(res, log, errors[fam == kind])
        m = evaluate_sequence(gt, fixed, W, H).metrics
        assert m["MOTA"] - base["MOTA"] == pytest.approx(n / 809, abs=1e-12), kind
    # the 4 switches: exactly 4 / 809, and one identity per object removes no match
    m = evaluate_sequence(gt, one_identity_per_object(res, log), W, H).metrics
    assert (m["MOTA"] - base["MOTA"], m["IDSW"], m["FN"], m["FP"]) == (pytest.approx(4 / 809, abs=1e-12), 0,
                                                                      base["FN"], base["FP"])


def test_the_pairs_are_one_fp_and_one_fn_in_the_same_frame():
    gt, res, _ = _case()
    _, errors = _log_and_errors(gt, res)
    paired = errors[errors["pair"] >= 0]
    by_pair = paired.groupby("pair")
    assert (by_pair.size() == 2).all()
    assert (by_pair["frame"].nunique() == 1).all()
    assert (by_pair["kind"].agg(lambda k: tuple(sorted(k))) == ("FN", "FP")).all()
    assert set(paired["repair"]) == {"relabel_class", "move_box"}
    assert set(errors.loc[errors["pair"] < 0, "repair"]) == {"insert", "drop", "relabel_identity"}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_error_repaired_gives_mota_and_idf1_of_one(seed):
    gt, res, _ = _case(seed)
    m = evaluate_sequence(gt, repair_all(gt, res, W, H), W, H).metrics
    assert (m["MOTA"], m["IDF1"], m["FN"], m["FP"], m["IDSW"]) == (1.0, 1.0, 0, 0, 0)


def test_repairs_on_the_random_case_of_the_attribution_tests_reach_one():
    from tests.eval.test_attribution import H as H2, W as W2, _random_case

    for seed in (0, 1):
        g, r = _random_case(seed)
        m = evaluate_sequence(g, repair_all(g, r, W2, H2), W2, H2).metrics
        assert (m["MOTA"], m["IDF1"]) == (1.0, 1.0)


def test_a_miss_is_inserted_under_the_identity_that_carries_the_object():
    # matched by track 7 in frames 1-3 and 6-8, missed in 4-5: the inserted boxes take id 7, no switch appears
    gt = np.asarray([_row(f, 1, 100 + f, 100, 4) for f in range(1, 9)], dtype=np.float64)
    res = np.asarray([_row(f, 7, 100 + f, 100, 4) for f in (1, 2, 3, 6, 7, 8)], dtype=np.float64)
    log, errors = _log_and_errors(gt, res)
    fixed = repair_errors(res, log, errors)
    assert set(fixed[:, 1].astype(int)) == {7} and len(fixed) == 8
    # born late: the misses before the first match take that match's identity
    res = np.asarray([_row(f, 3, 100 + f, 100, 4) for f in range(4, 9)], dtype=np.float64)
    log, errors = _log_and_errors(gt, res)
    assert set(repair_errors(res, log, errors)[:, 1].astype(int)) == {3}


def test_an_identity_switch_repaired_alone_joins_only_its_fragments():
    # object 1: track 1 (frames 1-4), track 2 (5-8), track 3 (9-12): two switches; repairing the one at frame 9
    # joins tracks 2 and 3 under one fresh id and leaves the switch at frame 5
    gt = np.asarray([_row(f, 1, 100 + f, 100, 4) for f in range(1, 13)], dtype=np.float64)
    res = np.asarray([_row(f, 1 + (f > 4) + (f > 8), 100 + f, 100, 4) for f in range(1, 13)], dtype=np.float64)
    log, errors = _log_and_errors(gt, res)
    sw = errors[errors["kind"] == "IDSW"]
    assert list(sw["frame"]) == [5, 9]
    fixed = repair_errors(res, log, sw[sw["frame"] == 9])
    ids = fixed[np.argsort(fixed[:, 0]), 1].astype(int)
    assert ids[0] == 1 and len(set(ids[4:])) == 1 and ids[4] not in (1, 2, 3)
    assert evaluate_sequence(gt, fixed, W, H).metrics["IDSW"] == 1


def test_nothing_to_repair_and_bad_input():
    gt, res, _ = _case()
    log, errors = _log_and_errors(gt, res)
    out = repair_errors(res, log, errors.iloc[:0])
    assert out.shape == res.shape
    empty = repair_all(np.zeros((0, 10)), np.zeros((0, 10)), W, H)
    assert empty.shape == (0, 10)
    with pytest.raises(InputError, match="event log"):
        repair_errors(res, log.drop(columns=["kind"]), errors)
    with pytest.raises(InputError, match="missing 'pair'"):
        repair_errors(res, log, errors.drop(columns=["pair"]))
    with pytest.raises(InputError, match="no result row"):
        repair_errors(res[:10], log, errors[errors["kind"] == "FP"])

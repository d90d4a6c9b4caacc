"""Why each error happened: constructed sequences whose cause is known (a forced occlusion, a low-score stretch, a
camera jerk, a duplicate box, a detection removed by NMS, ...) are each named correctly; on a larger random case the
causes sum exactly to the evaluator's FN, FP and IDSW; fixing the errors of a cause removes them."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mttjdt.errors import InputError
from mttjdt.eval import event_log
from mttjdt.eval.api import evaluate_sequence
from mttjdt.eval.attribution import (
    FN_CAUSES,
    FP_CAUSES,
    IDSW_CAUSES,
    AttributionConfig,
    SequenceEvidence,
    attribute_errors,
)
from mttjdt.eval.repair import repair_errors

W = H = 400


def gt(frame, oid, x, y, w=30, h=30, cat=4, trunc=0, occ=0):
    return [frame, oid, x, y, w, h, 1, cat, trunc, occ]


def res(frame, tid, x, y, w=30, h=30, cat=4, score=0.9):
    return [frame, tid, x, y, w, h, score, cat, -1, -1]


def run(gt_rows, res_rows, **evidence):
    g = np.asarray(gt_rows, dtype=np.float64).reshape(-1, 10)
    r = np.asarray(res_rows, dtype=np.float64).reshape(-1, 10)
    log = event_log(g, r, W, H, protocol="visdrone", classes="all")
    errors = attribute_errors(log, SequenceEvidence(gt_rows=g, result_rows=r, **evidence))
    return errors, log, g, r


def dets(*items):
    """frame -> (boxes_xyxy, scores, classes) from (frame, x, y, score[, cat]) items (30 x 30 boxes)."""
    out: dict[int, list] = {}
    for it in items:
        f, x, y, s = it[:4]
        cat = it[4] if len(it) > 4 else 4
        out.setdefault(f, []).append(([x, y, x + 30, y + 30], s, cat))
    return {f: (np.array([b for b, _, _ in v], float), np.array([s for _, s, _ in v]), np.array([c for *_, c in v]))
            for f, v in out.items()}


def causes(errors, kind):
    return list(errors[errors["kind"] == kind]["cause"])


def test_an_id_switch_after_a_forced_occlusion():
    g = [gt(f, 1, 10 * f, 100, occ=1 if f in (4, 5) else 0) for f in range(1, 11)]
    r = [res(f, 1, 10 * f, 100) for f in (1, 2, 3)] + [res(f, 2, 10 * f, 100) for f in range(6, 11)]
    e, *_ = run(g, r)
    assert causes(e, "IDSW") == ["after_occlusion"]
    assert causes(e, "FN") == ["not_in_detections/occluded"] * 2
    sw = e[e["kind"] == "IDSW"].iloc[0]
    assert (sw["frame"], sw["track_id"], sw["prev_track_id"]) == (6, 2, 1)
    # the misses carry the track the object was lost from
    assert set(e[e["kind"] == "FN"]["track_id"]) == {1}


def test_an_id_switch_after_a_gap_without_occlusion():
    g = [gt(f, 1, 10 * f, 100) for f in range(1, 11)]
    r = [res(f, 1, 10 * f, 100) for f in (1, 2, 3)] + [res(f, 2, 10 * f, 100) for f in range(6, 11)]
    e, *_ = run(g, r)
    assert causes(e, "IDSW") == ["after_gap"]


def test_an_id_switch_after_a_run_of_low_scores():
    g = [gt(f, 1, 10 * f, 100) for f in range(1, 11)]
    r = [res(f, 1, 10 * f, 100) for f in range(1, 5)] + [res(f, 2, 10 * f, 100) for f in range(5, 11)]
    low = dets(*[(f, 10 * f, 100, 0.2) for f in (2, 3, 4)], (1, 10, 100, 0.9))
    e, *_ = run(g, r, detections=low)
    assert causes(e, "IDSW") == ["low_score_run"]
    # one low-score frame is not a run
    e, *_ = run(g, r, detections=dets((4, 40, 100, 0.2), *[(f, 10 * f, 100, 0.9) for f in (1, 2, 3)]))
    assert causes(e, "IDSW") == ["other"]


def test_an_id_switch_at_a_camera_jerk_and_by_a_chain_link():
    g = [gt(f, 1, 10 * f, 100) for f in range(1, 11)]
    r = [res(f, 1, 10 * f, 100) for f in range(1, 5)] + [res(f, 2, 10 * f, 100) for f in range(5, 11)]
    shift = np.full(11, 1.0)
    shift[5] = 30.0  # frame 4 -> 5: a 30 px jerk (the sequence's median is 1 px)
    e, *_ = run(g, r, camera_shift_px=shift)
    assert causes(e, "IDSW") == ["camera_jerk"]
    shift[5] = 1.0
    e, *_ = run(g, r, camera_shift_px=shift)
    assert causes(e, "IDSW") == ["other"]
    ev = pd.DataFrame({"frame": [5], "track_id": [2], "kind": ["chain_linked"]})
    e, *_ = run(g, r, camera_shift_px=shift, tracker_events=ev)
    assert causes(e, "IDSW") == ["chain_vs_kalman"]
    ev = pd.DataFrame({"frame": [5, 5], "track_id": [1, 2], "kind": ["lost", "refound"]})
    e, *_ = run(g, r, camera_shift_px=shift, tracker_events=ev)
    assert causes(e, "IDSW") == ["wrong_refind"]


def test_an_id_switch_among_same_class_neighbours():
    g = [gt(f, 1, 10 * f, 100) for f in range(1, 11)] + [gt(f, 2, 10 * f, 140) for f in range(1, 11)]
    r = ([res(f, 1, 10 * f, 100) for f in range(1, 5)] + [res(f, 2, 10 * f, 100) for f in range(5, 11)]
         + [res(f, 3, 10 * f, 140) for f in range(1, 11)])
    e, *_ = run(g, r)
    assert causes(e, "IDSW") == ["same_class_neighbours"]


def test_false_positives_duplicate_mislocalised_wrong_class_background():
    g = [gt(1, 1, 100, 100), gt(1, 2, 200, 200, cat=1)]
    r = [res(1, 1, 100, 100),  # matches object 1
         res(1, 2, 102, 101),  # a duplicate of object 1
         res(1, 3, 200, 200, cat=4),  # object 2 is a pedestrian, this says car
         res(1, 4, 115, 300 - 15),  # far from everything
         res(1, 5, 300, 100)]  # background
    r[3] = res(1, 4, 200 + 18, 200 + 10, cat=1)  # overlaps object 2 at IoU ~0.2: mislocalised
    e, *_ = run(g, r)
    fp = e[e["kind"] == "FP"].set_index("track_id")["cause"].to_dict()
    assert fp[2] == "duplicate" and fp[3] == "wrong_class" and fp[5] == "background"
    assert fp[4] == "mislocalised"
    # object 2 itself: a result of another class covers it
    assert causes(e, "FN") == ["wrong_class"]


def test_misses_removed_by_nms_below_threshold_and_never_detected():
    g = [gt(1, 1, 100, 100), gt(1, 2, 200, 200), gt(1, 3, 300, 50, w=8, h=8), gt(1, 4, 50, 300)]
    candidates = {1: (np.array([[100, 100, 130, 130], [200, 200, 230, 230]], float), np.array([0.6, 0.2]),
                      np.array([4, 4]), np.array([True, False]))}
    e, *_ = run(g, [], detections={1: (np.zeros((0, 4)), np.zeros(0), np.zeros(0, int))}, candidates=candidates,
                luminance=lambda f, b: 20.0 if b[0] == 50 else 120.0)
    fn = e[e["kind"] == "FN"].set_index("gt_id")["cause"].to_dict()
    assert fn == {1: "removed_by_nms", 2: "below_threshold", 3: "never_detected/tiny", 4: "never_detected/dark"}


def test_misses_of_detected_objects_birth_delay_lost_track_and_the_trackers_threshold():
    g = [gt(f, 1, 10 * f, 100) for f in range(1, 11)]
    r = [res(f, 1, 10 * f, 100) for f in range(3, 7)]  # born late, lost after frame 6
    d = dets(*[(f, 10 * f, 100, 0.9) for f in range(1, 9)], (9, 90, 100, 0.05))
    e, *_ = run(g, r, detections=d)
    fn = e[e["kind"] == "FN"].set_index("frame")["cause"].to_dict()
    assert fn[1] == fn[2] == "birth_delay"
    assert fn[7] == fn[8] == "lost_track"
    assert fn[9] == "below_threshold"
    assert fn[10] == "not_in_detections/other"


def test_crowded_and_truncated_misses():
    g = [gt(1, 1, 100, 100), gt(1, 2, 125, 100), gt(1, 3, 100, 125), gt(1, 4, 300, 300, trunc=1)]
    e, *_ = run(g, [])
    fn = e[e["kind"] == "FN"].set_index("gt_id")["cause"].to_dict()
    assert fn[1] == "not_in_detections/crowd" and fn[4] == "not_in_detections/truncated"


def _random_case(seed: int):
    rng = np.random.default_rng(seed)
    g, r = [], []
    for oid in range(1, 13):
        x0, y0, vx = rng.uniform(20, 300), rng.uniform(20, 300), rng.uniform(-3, 3)
        cat = int(rng.choice([1, 4, 5]))
        tid = oid
        for f in range(1, 41):
            x = x0 + vx * f
            occ = int(rng.random() < 0.1)
            g.append(gt(f, oid, x, y0, cat=cat, occ=occ))
            if rng.random() < 0.15:
                continue  # a miss
            if rng.random() < 0.03:
                tid += 100  # an id switch
            jit = rng.normal(0, 3, 2)
            r.append(res(f, tid, x + jit[0], y0 + jit[1], cat=cat if rng.random() > 0.05 else 1))
        for f in range(1, 41):
            if rng.random() < 0.05:
                r.append(res(f, 1000 + 50 * oid + f, rng.uniform(0, 350), rng.uniform(0, 350)))
    return np.asarray(g, float), np.asarray(r, float)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_causes_sum_exactly_to_the_evaluators_totals(seed):
    g, r = _random_case(seed)
    e, log, *_ = run(g, r)
    m = evaluate_sequence(g, r, W, H).metrics
    counts = e.groupby("kind").size().to_dict()
    assert counts.get("FN", 0) == m["FN"] and counts.get("FP", 0) == m["FP"] and counts.get("IDSW", 0) == m["IDSW"]
    assert m["IDSW"] > 0 and m["FP"] > 0 and m["FN"] > 0
    assert set(e[e.kind == "FN"]["cause"]) <= set(FN_CAUSES)
    assert set(e[e.kind == "FP"]["cause"]) <= set(FP_CAUSES)
    assert set(e[e.kind == "IDSW"]["cause"]) <= set(IDSW_CAUSES)


def test_fixing_errors_removes_them():
    g, r = _random_case(0)
    e, log, *_ = run(g, r)
    base = evaluate_sequence(g, r, W, H).metrics

    def fixed(sel, **kw):
        return evaluate_sequence(g, repair_errors(r, log, e[sel], **kw), W, H).metrics

    no_fp = fixed(e.kind == "FP", use_pairs=False)
    assert no_fp["FP"] == 0 and no_fp["FN"] == base["FN"] and no_fp["MOTA"] > base["MOTA"]
    no_fn = fixed(e.kind == "FN", use_pairs=False)
    assert no_fn["FN"] == 0 and no_fn["FP"] == base["FP"] and no_fn["MOTA"] > base["MOTA"]
    no_sw = fixed(e.kind == "IDSW")
    assert no_sw["IDSW"] == 0 and no_sw["IDF1"] > base["IDF1"]
    # fixing one cause touches only its errors
    bg = (e.kind == "FP") & (e.cause == "background")
    part = fixed(bg)
    assert part["FP"] == base["FP"] - bg.sum() and part["FN"] == base["FN"]
    assert len(repair_errors(r, log, e.iloc[:0])) == len(r)


def test_empty_inputs_and_bad_evidence():
    e, *_ = run([gt(1, 1, 10, 10)], [])
    assert causes(e, "FN") == ["not_in_detections/other"]
    e, *_ = run([gt(1, 1, 300, 300)], [res(1, 7, 10, 10)])
    assert causes(e, "FP") == ["background"] and causes(e, "FN") == ["not_in_detections/other"]
    e, *_ = run(np.zeros((0, 10)), [])
    assert len(e) == 0
    with pytest.raises(InputError, match="gt_rows"):
        attribute_errors(event_log(np.zeros((0, 10)), np.zeros((0, 10)), W, H), SequenceEvidence(np.zeros((3, 4))))
    with pytest.raises(InputError, match="event log"):
        attribute_errors(pd.DataFrame({"frame": []}), SequenceEvidence(np.zeros((0, 10))))
    with pytest.raises(ValueError):
        AttributionConfig(mislocalised_iou=0.6)

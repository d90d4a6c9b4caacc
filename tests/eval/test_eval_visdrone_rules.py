"""Hand-computed cases, one per rule of the official VisDrone toolkit (shared/VISDRONE_EVAL_RULES.md).

Each case is built so that the expected numbers change if the rule is removed or altered."""

import numpy as np
import pytest

from mttjdt.eval import EvalConfig, evaluate_sequence
from mttjdt.eval.visdrone import break_gts, ignore_coverage_keep, matlab_round

from evalhelpers import row, rows

W, H = 200, 100


def ev(gt, res, classes="all", w=W, h=H):
    r = evaluate_sequence(gt, res, w, h, "visdrone", classes, EvalConfig())
    return r.metrics, r


def test_box_60_percent_inside_ignored_region_is_dropped_40_percent_kept():
    # Ignored region (category 0) covers columns x in [1, 51] (rounded x=1, w=50: mask cols 1..51).
    # GT/result box A: x=21..31 window cols (21, 31] -> all 10 columns inside x 1..51 -> 100% covered? no:
    # build boxes straddling the region edge at x = 51.
    region = row(1, 99, 1, 1, 50, 98, cat=0, score=0)
    # Box at x=45, w=10: window cols (45, 55] -> pixels 46..55; mask cols 1..51 -> 46..51 = 6 cols = 60%.
    gt60 = row(1, 1, 45, 10, 10, 10, cat=4)
    # Box at x=47, w=10: pixels 48..57 -> 48..51 = 4 cols = 40%.
    gt40 = row(1, 2, 47, 40, 10, 10, cat=4)
    gt = rows(region, gt60, gt40)
    m, _ = ev(gt, np.zeros((0, 10)))
    assert m["num_objects"] == 1 and m["FN"] == 1  # only the 40% box is scored
    # Results are filtered by the same mask: a result on the 60% box is dropped, not a FP.
    res = rows(row(1, 7, 45, 10, 10, 10, cat=4), row(1, 8, 47, 40, 10, 10, cat=4))
    m, _ = ev(gt, res)
    assert (m["FP"], m["FN"], m["num_objects"]) == (0, 0, 1)


def test_coverage_threshold_is_strict_at_exactly_half():
    region = row(1, 99, 1, 1, 50, 98, cat=0, score=0)
    gt50 = row(1, 1, 46, 10, 10, 10, cat=4)  # pixels 47..56, covered 47..51 = 5 cols = exactly 50% -> dropped
    m, _ = ev(rows(region, gt50), np.zeros((0, 10)))
    assert m["num_objects"] == 0


def test_category_11_acts_as_ignored_region_and_is_not_scored():
    others = row(1, 98, 1, 1, 50, 98, cat=11)
    gt = rows(others, row(1, 1, 45, 10, 10, 10, cat=4), row(1, 2, 120, 10, 10, 10, cat=4))
    m, _ = ev(gt, np.zeros((0, 10)))
    assert m["num_objects"] == 1  # the 60%-covered box is dropped, the class-11 box itself is not a GT object


def test_ignored_regions_apply_per_frame():
    region_f1 = row(1, 99, 1, 1, 50, 98, cat=0, score=0)
    gt = rows(region_f1, row(1, 1, 10, 10, 10, 10, cat=4), row(2, 1, 10, 10, 10, 10, cat=4))
    m, _ = ev(gt, np.zeros((0, 10)))
    assert m["num_objects"] == 1  # frame 1 box dropped, frame 2 box (no region in frame 2) kept


def test_matlab_rounding_of_region_coordinates():
    # Box x=1, w=9: window pixels 2..10 (9 columns, area 90). Region x=6.5 rounds to 7 (MATLAB, half away from
    # zero): mask cols 7..10 -> 4 columns -> 40/90 < 0.5 -> kept. Banker's rounding (6) would give 50/90 -> dropped.
    region = row(1, 99, 6.5, 1, 100, 50, cat=0, score=0)
    gt = rows(region, row(1, 1, 1, 1, 9, 10, cat=4))
    m, _ = ev(gt, np.zeros((0, 10)))
    assert m["num_objects"] == 1
    assert matlab_round(np.array([0.5, 1.5, 2.5, -2.5, 0.49999999999999994]))[:5].tolist() == [1, 2, 3, -3, 0]


def test_coverage_equals_full_image_integral_image():
    """The local-window coverage equals the toolkit's full-image mask + integral image, on random boxes."""
    rng = np.random.default_rng(3)
    w, h = 120, 80
    for _ in range(30):
        k = int(rng.integers(1, 5))
        reg = np.column_stack([rng.uniform(-5, w, k), rng.uniform(-5, h, k), rng.uniform(1, 60, k),
                               rng.uniform(1, 50, k)])
        n = 40
        det = np.column_stack([rng.uniform(-10, w + 5, n), rng.uniform(-10, h + 5, n), rng.uniform(0.6, 40, n),
                               rng.uniform(0.6, 40, n)])
        got = ignore_coverage_keep(np.ones(n), det, np.ones(k), reg, w, h, 0.5)
        # The toolkit, literally: 1-based mask, integral image, four corner reads.
        mask = np.zeros((h + 1, w + 1))
        q = np.maximum(1, matlab_round(reg))
        for x, y, ww, hh in q.astype(int):
            mask[y:min(h, y + hh) + 1, x:min(w, x + ww) + 1] = 1
        mask[0, :] = 0
        mask[:, 0] = 0
        ii = mask.cumsum(0).cumsum(1)
        want = []
        for x, y, ww, hh in np.maximum(1, matlab_round(det)).astype(int):
            x, y = max(1, min(w, x)), max(1, min(h, y))
            ye, xe = max(1, min(h, y + hh)), min(w, x + ww)
            val = ii[y, x] + ii[ye, xe] - ii[y, xe] - ii[ye, x]
            want.append(val / (hh * ww) < 0.5)
        assert got.tolist() == want


def test_car_result_does_not_match_pedestrian_gt():
    gt = rows(row(1, 1, 10, 10, 20, 20, cat=1), row(1, 2, 100, 10, 20, 20, cat=4))
    res = rows(row(1, 5, 10, 10, 20, 20, cat=4), row(1, 6, 100, 10, 20, 20, cat=4))
    m, r = ev(gt, res)
    assert (m["FN"], m["FP"]) == (1, 1)  # pedestrian missed, car result on it is a car FP; the car matches
    pc = r.per_class
    assert pc["pedestrian"]["FN"] == 1 and pc["car"]["FP"] == 1 and pc["car"]["FN"] == 0


def test_class_with_no_gt_adds_no_false_positives():
    gt = rows(row(1, 1, 10, 10, 20, 20, cat=4))
    res = rows(row(1, 5, 10, 10, 20, 20, cat=4), row(1, 6, 100, 10, 20, 20, cat=9), row(2, 6, 101, 10, 20, 20, cat=9))
    m, r = ev(gt, res)
    assert m["FP"] == 0 and m["MOTA"] == 1.0
    assert list(r.per_class) == ["car"]  # bus has no GT in this sequence: not evaluated at all


def test_challenge_class_set_ignores_other_categories():
    gt = rows(row(1, 1, 10, 10, 20, 20, cat=4), row(1, 2, 100, 10, 20, 20, cat=10))  # motor: not in the 5
    m_all, _ = ev(gt, np.zeros((0, 10)), "all")
    m_ch, _ = ev(gt, np.zeros((0, 10)), "challenge")
    assert (m_all["num_objects"], m_ch["num_objects"]) == (2, 1)


def _track(tid, frames, x=10, cat=4, dx=0.0):
    return [row(f, tid, x + dx * f, 10, 20, 20, cat=cat) for f in frames]


def test_annotation_gap_then_new_id_is_not_an_id_switch():
    gt = rows(*_track(1, [1, 2, 4, 5]))  # GT absent in frame 3
    res = rows(*_track(7, [1, 2]), *_track(8, [4, 5]))
    m, _ = ev(gt, res)
    assert m["IDSW"] == 0 and m["FN"] == 0
    # Control: the same id change without the gap is a switch.
    gt2 = rows(*_track(1, [1, 2, 3, 4]))
    res2 = rows(*_track(7, [1, 2]), *_track(8, [3, 4]))
    m2, _ = ev(gt2, res2)
    assert m2["IDSW"] == 1


def test_switch_after_a_missed_frame_while_gt_present_counts():
    gt = rows(*_track(1, [1, 2, 3, 4]))
    res = rows(*_track(7, [1, 2]), *_track(8, [4]))  # frame 3 missed, GT present in frame 3
    m, _ = ev(gt, res)
    assert (m["IDSW"], m["FN"]) == (1, 1)


def test_results_beyond_last_gt_frame_are_dropped():
    gt = rows(*_track(1, [1, 2]))
    res = rows(*_track(7, [1, 2, 3, 4]))  # frames 3-4 have no GT anywhere in the sequence
    m, _ = ev(gt, res)
    assert m["FP"] == 0
    # Control: a frame inside the GT's range without GT is a FP.
    gt2 = rows(*_track(1, [1, 2]), *_track(2, [4], x=150))
    res2 = rows(*_track(7, [1, 2, 3]))
    m2, _ = ev(gt2, res2)
    assert m2["FP"] == 1


def test_category_change_splits_the_gt_track():
    gt = rows(*_track(1, [1, 2], cat=4), *_track(1, [3, 4], cat=5))
    res = rows(*_track(7, [1, 2], cat=4), *_track(7, [3, 4], cat=5))
    m, r = ev(gt, res)
    assert m["GT"] == 2 and m["IDSW"] == 0 and m["FN"] == 0 and m["IDF1"] == 1.0
    assert r.per_class["car"]["GT"] == 1 and r.per_class["van"]["GT"] == 1
    assert break_gts(np.array([5, 5, 5, 9]), np.array([4, 5, 4, 1])).tolist() == [1, 3, 1, 2]


def test_iou_exactly_half_matches():
    gt = rows(row(1, 1, 0, 0, 10, 10, cat=4))
    res = rows(row(1, 7, 0, 0, 10, 5, cat=4))  # IoU = 50 / 100 = 0.5 exactly
    m, _ = ev(gt, res)
    assert (m["FN"], m["FP"]) == (0, 0)
    res_below = rows(row(1, 7, 0, 0, 10, 4.99, cat=4))
    m2, _ = ev(gt, res_below)
    assert (m2["FN"], m2["FP"]) == (1, 1)


def test_previous_match_is_kept_over_a_better_new_one():
    gt = rows(*_track(1, [1, 2]))
    # Frame 1: only track 7 (IoU 1). Frame 2: track 7 at IoU 0.6, track 8 exactly on the GT (IoU 1).
    res = rows(row(1, 7, 10, 10, 20, 20), row(2, 7, 14, 10, 20, 20), row(2, 8, 10, 10, 20, 20))
    res[:, 7] = 4
    m, r = ev(gt, res)
    assert (m["IDSW"], m["FP"]) == (0, 1)
    # MOTP averages the kept match: (1 + 0.6667) / 2.
    iou2 = (16 * 20) / (2 * 400 - 16 * 20)
    assert m["MOTP"] == pytest.approx((1 + iou2) / 2)


def test_optimal_assignment_not_greedy():
    # GT A at x=0, B at x=12 (w=20). Track 1 at x=6 overlaps A and B (IoU 0.54 each); track 2 at x=-5 overlaps
    # only A (IoU 0.6). Greedy (best IoU first) takes A-2 then B-1; a wrong greedy (A-1 first) leaves B.
    gt = rows(row(1, 1, 0, 0, 20, 20, cat=4), row(1, 2, 12, 0, 20, 20, cat=4))
    res = rows(row(1, 10, 6, 0, 20, 20, cat=4), row(1, 11, -5, 0, 20, 20, cat=4))
    m, _ = ev(gt, res, w=400, h=400)
    assert (m["FN"], m["FP"]) == (0, 0)


def test_mt_pt_ml_and_the_unlabelled_track_quirk():
    far = 150
    # Track 1: 10 rows (frames 1..10), matched in frames 1..5 (r = 0.5); results end at frame 5 < 10 rows
    # -> no label at all (the toolkit compares the last result frame with the row count).
    gt = rows(*_track(1, range(1, 11)))
    res = rows(*_track(7, range(1, 6)))
    m, _ = ev(gt, res)
    assert (m["GT"], m["MT"], m["PT"], m["ML"]) == (1, 0, 0, 0)
    # Control: results continue (elsewhere) until frame 10 -> PT.
    res_pt = rows(*_track(7, range(1, 6)), *_track(8, range(6, 11), x=far))
    m, _ = ev(gt, res_pt)
    assert (m["MT"], m["PT"], m["ML"]) == (0, 1, 0)
    # Quirk: GT frames 20..29 (10 rows), matched 20..24, results end at frame 24 >= 10 rows -> PT, although the
    # results stop before the GT track does.
    gt_late = rows(*_track(1, range(20, 30)))
    res_late = rows(*_track(7, range(20, 25)))
    m, _ = ev(gt_late, res_late)
    assert (m["MT"], m["PT"], m["ML"]) == (0, 1, 0)
    # r = 0.8 exactly: PT if last result frame >= rows, MT otherwise.
    m, _ = ev(gt, rows(*_track(7, range(1, 9)), *_track(8, [10], x=far)))
    assert (m["MT"], m["PT"]) == (0, 1)
    m, _ = ev(gt, rows(*_track(7, range(1, 9))))
    assert (m["MT"], m["PT"]) == (1, 0)
    # r < 0.2 -> ML; r > 0.8 -> MT.
    m, _ = ev(gt, rows(*_track(7, [1])))
    assert m["ML"] == 1
    m, _ = ev(gt, rows(*_track(7, range(1, 10))))
    assert m["MT"] == 1


def test_fragmentations_count_gaps_including_annotation_gaps():
    gt = rows(*_track(1, [1, 2, 3, 4, 5]))
    res = rows(*_track(7, [1, 2, 4, 5]))  # untracked at 3
    m, _ = ev(gt, res)
    assert m["FM"] == 1
    gt_gap = rows(*_track(1, [1, 2, 4, 5]))  # annotation gap at 3, tracked everywhere it exists
    res_gap = rows(*_track(7, [1, 2, 4, 5]))
    m, _ = ev(gt_gap, res_gap)
    assert m["FM"] == 1  # the toolkit's tracked-matrix has a 0 in frame 3


def test_id_measures_global_matching_hand_computed():
    # GT 1 over frames 1..6; track 7 covers 1..4, track 8 covers 5..6. IDTP = 4 (GT1 <-> 7), IDFN = 2, IDFP = 2.
    gt = rows(*_track(1, range(1, 7)))
    res = rows(*_track(7, range(1, 5)), *_track(8, range(5, 7)))
    m, _ = ev(gt, res)
    assert m["IDF1"] == pytest.approx(2 * 4 / (6 + 6))
    assert m["IDP"] == pytest.approx(4 / 6) and m["IDR"] == pytest.approx(4 / 6)
    assert m["IDSW"] == 1 and m["MOTA"] == pytest.approx(1 - 1 / 6)


def test_totals_are_micro_averages_over_classes():
    # car: 1 GT box, matched. pedestrian: 3 GT boxes, none matched. Micro MOTA = 1 - 3/4; a mean of per-class
    # MOTA would be (1 + (1 - 1)) / 2 = 0.5.
    gt = rows(row(1, 1, 10, 10, 20, 20, cat=4), *_track(2, [1, 2, 3], x=100, cat=1))
    res = rows(row(1, 7, 10, 10, 20, 20, cat=4))
    m, r = ev(gt, res)
    assert m["MOTA"] == pytest.approx(0.25)
    assert r.per_class["car"]["MOTA"] == 1.0 and r.per_class["pedestrian"]["MOTA"] == 0.0


def test_score_column_is_not_used_and_duplicates_keep_the_last_row():
    gt = rows(row(1, 1, 10, 10, 20, 20, cat=4, score=0))
    m, _ = ev(gt, np.zeros((0, 10)))
    assert m["num_objects"] == 1
    res = rows(row(1, 7, 100, 10, 20, 20, cat=4), row(1, 7, 10, 10, 20, 20, cat=4))
    with pytest.warns(UserWarning, match="duplicate"):
        m, _ = ev(gt, res)
    assert (m["FP"], m["FN"]) == (0, 0)


def test_empty_and_degenerate_inputs():
    empty = np.zeros((0, 10))
    m, r = ev(empty, empty)
    assert r.per_class == {} and m["num_objects"] == 0 and m["FP"] == 0
    gt = rows(*_track(1, [1, 2]))
    m, _ = ev(gt, empty)
    assert (m["FN"], m["Rcll"], m["Prcn"], m["MOTA"], m["MOTP"], m["IDF1"], m["ML"]) == (2, 0.0, 0.0, 0.0, 0.0,
                                                                                         0.0, 1)
    assert m["HOTA"] == 0.0
    m, _ = ev(empty, rows(*_track(7, [1, 2])))
    assert m["FP"] == 0  # no GT at all: every class is skipped


def test_equal_costs_resolve_in_the_toolkits_order_after_the_class_split():
    """Tie-break: the k-th admissible pair (row-major over sorted split ids) costs 1e-9 k more, so of two identical
    GT boxes the one with the smaller *split* id gets the result box. Track 1 is car then van: breakGts gives its
    van part the new id n+1 = 3, after track 2 (id 2), so the van result matches track 2, not track 1."""
    from mttjdt.eval import event_log

    gt = rows(row(1, 1, 10, 10, 20, 20, cat=4), row(2, 1, 10, 10, 20, 20, cat=5), row(2, 2, 10, 10, 20, 20, cat=5))
    res = rows(row(2, 7, 10, 10, 20, 20, cat=5))
    log = event_log(gt, res, W, H)
    match = log[log["kind"] == "match"]
    assert match["gt_id"].tolist() == [2] and match["track_id"].tolist() == [7]
    assert sorted(log[log["kind"] == "miss"][["frame", "gt_id"]].itertuples(index=False, name=None)) == [(1, 1), (2, 1)]

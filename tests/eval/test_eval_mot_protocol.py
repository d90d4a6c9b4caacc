"""Protocol ``mot``: motmetrics' own expectations on MOT15 TUD files, HOTA equal to TrackEval's, MOT17
distractors, and the visdrone protocol's matching cross-checked against motmetrics where the rules coincide."""

import shutil
from pathlib import Path

import numpy as np
import pytest

from mttjdt.eval import EvalConfig, evaluate, evaluate_sequence

from evalhelpers import row, rows
from trackeval_required import require_trackeval

MM_DATA = Path(__import__("motmetrics").__file__).parent / "data"
TUD = ("TUD-Campus", "TUD-Stadtmitte")


@pytest.fixture(scope="module")
def tud(tmp_path_factory):
    root = tmp_path_factory.mktemp("tud")
    for s in TUD:
        (root / "gt" / s / "gt").mkdir(parents=True)
        shutil.copy(MM_DATA / s / "gt.txt", root / "gt" / s / "gt" / "gt.txt")
        (root / "res").mkdir(exist_ok=True)
        shutil.copy(MM_DATA / s / "test.txt", root / "res" / f"{s}.txt")
    return root


@pytest.fixture(scope="module")
def tud_result(tud):
    return evaluate(tud / "gt", tud / "res", protocol="mot")


def test_tud_overall_equals_motmetrics_own_test(tud_result):
    o = tud_result.overall
    assert round(o["MOTA"], 6) == 0.555116
    assert round(o["IDF1"], 6) == 0.624296
    assert (o["FP"], o["FN"], o["IDSW"], o["MT"], o["PT"], o["ML"], o["FM"]) == (58, 602, 14, 6, 10, 2, 13)
    assert round(o["IDP"], 6) == 0.799176 and round(o["IDR"], 6) == 0.512211
    assert round(o["Rcll"], 6) == 0.602640 and round(o["Prcn"], 6) == 0.940268
    assert round(1 - o["MOTP"], 6) == 0.330177  # motmetrics reports MOTP as a distance
    assert o["GT"] == 18


def test_tud_per_sequence_equals_motmetrics_own_test(tud_result):
    c = tud_result.per_sequence["TUD-Campus"]
    assert [round(c[k], 6) for k in ("IDF1", "IDP", "IDR", "Rcll", "Prcn", "MOTA")] == [
        0.557659, 0.729730, 0.451253, 0.582173, 0.941441, 0.526462]
    assert (c["GT"], c["MT"], c["PT"], c["ML"], c["FP"], c["FN"], c["IDSW"], c["FM"]) == (8, 1, 6, 1, 13, 150, 7, 7)


def test_tud_hota_equals_trackeval(tud, tud_result):
    require_trackeval()
    from mttjdt.eval.reference import trackeval_mot

    lengths = {s: int(np.loadtxt(tud / "gt" / s / "gt" / "gt.txt", delimiter=",")[:, 0].max()) for s in TUD}
    te = trackeval_mot(tud / "gt", tud / "res", lengths, benchmark="MOT15")
    for name, ours in [*tud_result.per_sequence.items(), ("COMBINED_SEQ", tud_result.overall)]:
        for k in ("HOTA", "DetA", "AssA", "LocA"):
            assert ours[k] == pytest.approx(te[name][k], abs=1e-12), (name, k)
        assert ours["MOTA"] == pytest.approx(te[name]["MOTA"], abs=1e-12)
        assert ours["IDF1"] == pytest.approx(te[name]["IDF1"], abs=1e-12)


def _mot17(frame, tid, x, cls=1, consider=1, vis=1.0):
    return [frame, tid, x, 10, 20, 40, consider, cls, vis, -1]


def test_mot17_distractor_matches_are_removed_not_false_positives():
    gt = np.array([_mot17(1, 1, 10), _mot17(1, 2, 100, cls=7, consider=0), _mot17(1, 3, 200, cls=3, consider=0)],
                  dtype=float)  # pedestrian, static person (distractor), car (not a distractor)
    res = np.array([[1, 5, 10, 10, 20, 40, 1, -1, -1, -1], [1, 6, 100, 10, 20, 40, 1, -1, -1, -1],
                    [1, 7, 200, 10, 20, 40, 1, -1, -1, -1]], dtype=float)
    m = evaluate_sequence(gt, res, None, None, "mot", gt_format="motchallenge").metrics
    # The box on the static person is removed; the box on the car stays and is a FP (cars are not scored).
    assert (m["num_objects"], m["FP"], m["FN"], m["GT"]) == (1, 1, 0, 1)
    assert m["MOTA"] == 0.0


def test_visdrone_matching_equals_motmetrics_where_the_rules_coincide():
    """One class, no ignored regions, no annotation gaps: FP, FN, IDSW, matches and IDTP of the visdrone
    protocol equal motmetrics' (both keep previous matches, then solve an optimal assignment at IoU >= 0.5)."""
    import motmetrics as mm

    rng = np.random.default_rng(5)
    n_f, n_t = 40, 12
    gt, res = [], []
    for t in range(n_t):
        s = int(rng.integers(1, 20))
        e = int(rng.integers(s + 3, n_f + 1))
        x0, y0 = rng.uniform(0, 300), rng.uniform(0, 300)
        for f in range(s, e + 1):
            x, y = x0 + 2 * (f - s), y0 + (f - s)
            gt.append(row(f, t + 1, x, y, 30, 30, cat=4))
            if rng.random() < 0.85:
                tid = 100 + t + (50 if f > (s + e) // 2 and t % 3 == 0 else 0)
                res.append(row(f, tid, x + rng.normal(0, 4), y + rng.normal(0, 4), 30, 30, cat=4))
    last = max(r[0] for r in gt)
    for f in range(1, int(last) + 1):
        for k in range(2):  # false positives: short-lived ids, unique within a frame
            res.append(row(f, 500 + 2 * (f // 3) + k, rng.uniform(0, 300), rng.uniform(0, 300), 30, 30, cat=4))
    gt, res = rows(*gt), rows(*res)
    ours = evaluate_sequence(gt, res, 1000, 1000, "visdrone", "all", EvalConfig()).counts

    acc = mm.MOTAccumulator(auto_id=False)
    from mttjdt.eval.matching import iou_block

    def boxes(a):
        xyxy = a[:, 2:6].copy()
        xyxy[:, 2:] += xyxy[:, :2]
        return xyxy, a[:, 4] * a[:, 5]

    for f in range(1, n_f + 1):
        g, r = gt[gt[:, 0] == f], res[res[:, 0] == f]
        gb, ga = boxes(g)
        rb, ra = boxes(r)
        d = 1 - iou_block(gb, ga, rb, ra)
        d[d > 0.5] = np.nan
        acc.update(g[:, 1].astype(int), r[:, 1].astype(int), d, frameid=f)
    v = mm.metrics.create().compute(acc, metrics=["num_false_positives", "num_misses", "num_switches",
                                                  "num_matches", "idtp"], return_dataframe=False)
    assert (ours.fp, ours.fn, ours.idsw) == (v["num_false_positives"], v["num_misses"], v["num_switches"])
    assert ours.matches == v["num_matches"] + v["num_switches"]
    assert ours.idtp == int(v["idtp"])
    assert ours.idsw > 0 and ours.fp > 0  # the case exercises switches and false positives


def test_visdrone_hota_equals_trackeval_hota_metric():
    """HOTA of the visdrone protocol (one class, no ignored regions) equals TrackEval's HOTA metric run on the
    same boxes."""
    require_trackeval()
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        from trackeval.metrics import HOTA
    from mttjdt.eval.matching import iou_block

    rng = np.random.default_rng(11)
    gt, res = [], []
    for t in range(8):
        s = int(rng.integers(1, 10))
        for f in range(s, s + int(rng.integers(4, 15))):
            x = 40 * t + 3 * f
            gt.append(row(f, t + 1, x, 50, 30, 30, cat=1))
            if rng.random() < 0.8:
                res.append(row(f, 20 + t + (7 if f % 7 == 0 else 0), x + rng.normal(0, 6), 50 + rng.normal(0, 6),
                               30, 30, cat=1))
    gt, res = rows(*gt), rows(*res)
    ours = evaluate_sequence(gt, res, 1000, 500, "visdrone", "all").metrics
    n_f = int(max(gt[:, 0].max(), res[:, 0].max()))
    gid = {v: i for i, v in enumerate(np.unique(gt[:, 1]))}
    tid = {v: i for i, v in enumerate(np.unique(res[:, 1]))}
    data = {"num_gt_ids": len(gid), "num_tracker_ids": len(tid), "num_gt_dets": len(gt), "num_tracker_dets": len(res),
            "gt_ids": [], "tracker_ids": [], "similarity_scores": []}
    for f in range(1, n_f + 1):
        g, r = gt[gt[:, 0] == f], res[res[:, 0] == f]
        gb = g[:, 2:6].copy(); gb[:, 2:] += gb[:, :2]
        rb = r[:, 2:6].copy(); rb[:, 2:] += rb[:, :2]
        data["gt_ids"].append(np.array([gid[v] for v in g[:, 1]], dtype=int))
        data["tracker_ids"].append(np.array([tid[v] for v in r[:, 1]], dtype=int))
        data["similarity_scores"].append(iou_block(gb, g[:, 4] * g[:, 5], rb, r[:, 4] * r[:, 5]))
    te = HOTA().eval_sequence(data)
    for k in ("HOTA", "DetA", "AssA", "LocA"):
        assert ours[k] == pytest.approx(float(np.mean(te[k])), abs=1e-12), k


def test_mot_protocol_on_visdrone_files_scores_each_category_without_toolkit_rules():
    region = row(1, 99, 0, 0, 60, 60, cat=0, score=0)
    gt = rows(region, row(1, 1, 10, 10, 20, 20, cat=4), row(1, 2, 100, 10, 20, 20, cat=1), row(2, 3, 100, 10, 20, 20,
                                                                                              cat=1, score=0))
    res = rows(row(1, 7, 10, 10, 20, 20, cat=4), row(1, 8, 100, 10, 20, 20, cat=4), row(1, 9, 200, 10, 20, 20, cat=9))
    r = evaluate_sequence(gt, res, 320, 240, "mot", "all")
    m = r.metrics
    # The car inside the ignored region is scored (no ignore mask); the score-0 pedestrian is not; the car result
    # on the pedestrian and the bus result (no bus GT) are both false positives.
    assert (m["num_objects"], m["FN"], m["FP"]) == (2, 1, 2)
    assert set(r.per_class) == {"pedestrian", "car", "bus"}

"""Folders, files, JSON/CSV output, the CLI, the event log and the import boundary."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from mttjdt.cli import main
from mttjdt.data.visdrone import write_annotations
from mttjdt.errors import InputError
from mttjdt.eval import METRIC_KEYS, evaluate, evaluate_sequence, event_log

from evalhelpers import row, rows

W, H = 320, 240


def _track(tid, frames, x=10, cat=4):
    return [row(f, tid, x, 10, 20, 20, cat=cat) for f in frames]


def make_split(root, seqs):
    """VisDrone layout with one small jpg per sequence; ``seqs``: name -> (gt rows, result rows or None)."""
    for name, (gt, res) in seqs.items():
        (root / "gt" / "sequences" / name).mkdir(parents=True, exist_ok=True)
        Image.new("RGB", (W, H)).save(root / "gt" / "sequences" / name / "0000001.jpg")
        write_annotations(root / "gt" / "annotations" / f"{name}.txt", gt)
        (root / "pred").mkdir(exist_ok=True)
        if res is not None:
            write_annotations(root / "pred" / f"{name}.txt", res)
    return root / "gt", root / "pred"


@pytest.fixture
def split(tmp_path):
    a_gt = rows(*_track(1, [1, 2, 3, 4]), *_track(2, [1, 2], x=100, cat=1))
    a_res = rows(*_track(7, [1, 2]), *_track(8, [3, 4]), row(1, 9, 200, 100, 20, 20, cat=4))
    b_gt = rows(*_track(1, [1, 2, 3], cat=5))
    b_res = rows(*_track(3, [1, 2, 3], cat=5))
    return make_split(tmp_path, {"seqA": (a_gt, a_res), "seqB": (b_gt, b_res)})


def test_folder_totals_and_json_shape(split, tmp_path):
    gt, pred = split
    r = evaluate(gt, pred, "visdrone", "all")
    o = r.overall
    # seqA car: 4 GT, 4 matched, 1 switch, 1 FP; pedestrian: 2 missed. seqB van: 3 matched.
    assert (o["num_objects"], o["FN"], o["FP"], o["IDSW"]) == (9, 2, 1, 1)
    assert o["MOTA"] == pytest.approx(1 - (2 + 1 + 1) / 9)
    assert r.per_sequence["seqB"]["MOTA"] == 1.0
    assert set(r.per_class) == {"pedestrian", "car", "van"}
    r.write_json(tmp_path / "out.json")
    d = json.loads((tmp_path / "out.json").read_text())
    assert list(d) == ["OVERALL", "seqA", "seqB", "per_class"]
    assert list(d["OVERALL"]) == list(METRIC_KEYS)
    assert isinstance(d["OVERALL"]["FP"], int) and 0 <= d["OVERALL"]["MOTA"] <= 1
    assert d["per_class"]["pedestrian"]["Prcn"] == 0  # NaN-free per-class block (toolkit: NaN -> 0)
    t = r.table()
    assert list(t.index) == ["seqA", "seqB", "OVERALL"] and list(t.columns) == list(METRIC_KEYS)
    r.write_csv(tmp_path / "out.csv")
    c = pd.read_csv(tmp_path / "out.csv", index_col=0)
    assert c.loc["OVERALL", "FN"] == 2 and "class:car" in c.index


def test_missing_result_file_warns_and_counts_as_empty(tmp_path):
    gt, pred = make_split(tmp_path, {"s1": (rows(*_track(1, [1, 2])), None)})
    with pytest.warns(UserWarning, match="no result file"):
        r = evaluate(gt, pred)
    assert (r.overall["FN"], r.overall["FP"]) == (2, 0)


def test_result_file_for_unknown_sequence_is_an_error(split):
    gt, pred = split
    write_annotations(pred / "stray.txt", rows(row(1, 1, 1, 1, 5, 5)))
    with pytest.raises(InputError, match="unknown sequence 'stray'"):
        evaluate(gt, pred)


def test_malformed_result_line_names_file_and_line(split):
    gt, pred = split
    (pred / "seqB.txt").write_text("1,3,10,10,20,20,1,5,-1,-1\n2,3,10,10,abc,20,1,5,-1,-1\n")
    with pytest.raises(InputError) as e:
        evaluate(gt, pred)
    assert e.value.line == 2 and e.value.path.name == "seqB.txt"
    (pred / "seqB.txt").write_text("1,3,10,10,20,20,1,5,-1,-1\n2,3,10,10,20,0,1,5,-1,-1\n")
    with pytest.raises(InputError, match="width and height"):
        evaluate(gt, pred)


def test_short_result_lines_and_trailing_commas_are_read(split):
    gt, pred = split
    (pred / "seqB.txt").write_text("1,3,10,10,20,20,1,5,\n2,3,10,10,20,20,1,5\n3,3,10,10,20,20,1,5,-1,-1\n")
    assert evaluate(gt, pred).per_sequence["seqB"]["MOTA"] == 1.0


def test_bad_arguments_are_input_errors(split):
    gt, pred = split
    with pytest.raises(InputError, match="protocol"):
        evaluate(gt, pred, protocol="kitti")
    with pytest.raises(InputError, match="class set"):
        evaluate(gt, pred, classes="some")
    with pytest.raises(InputError, match="shape"):
        evaluate_sequence(np.zeros((3, 9)), np.zeros((0, 10)), W, H)
    with pytest.raises(InputError, match="expected a VisDrone split folder"):
        evaluate(pred, pred)


def test_cli_prints_the_paper_columns_and_writes_files(split, tmp_path, capsys):
    gt, pred = split
    rc = main(["eval", "--gt", str(gt), "--pred", str(pred), "--classes", "challenge", "--json",
               str(tmp_path / "e.json"), "--csv", str(tmp_path / "e.csv")])
    out = capsys.readouterr().out
    assert rc == 0
    header = next(line for line in out.splitlines() if line.startswith("sequence"))
    assert header.split()[1:] == ["IDF1", "IDP", "IDR", "Rcll", "Prcn", "GT", "MT", "ML", "FP", "FN", "IDSW",
                                  "MOTA", "MOTP", "#objects", "PT", "FM", "HOTA", "DetA", "AssA", "LocA"]
    overall = next(line for line in out.splitlines() if line.startswith("OVERALL")).split()
    assert overall[12] == f"{100 * (1 - 4 / 9):.1f}"  # MOTA in percent
    assert json.loads((tmp_path / "e.json").read_text())["OVERALL"]["FN"] == 2
    rc = main(["eval", "--gt", str(gt), "--pred", str(tmp_path / "nope")])
    assert rc == 2 and "error:" in capsys.readouterr().err
    rc = main(["eval", "--gt", str(gt), "--pred", str(pred), "--set", "iou_threshold=2"])
    assert rc == 2 and "iou_threshold" in capsys.readouterr().err


def test_event_log_records_matches_misses_fps_and_switches():
    gt = rows(*_track(1, [1, 2, 3]))
    res = rows(*_track(7, [1, 2]), *_track(8, [3]), row(2, 9, 200, 100, 20, 20, cat=4))
    log = event_log(gt, res, W, H)
    assert list(log.columns)[:11] == ["frame", "kind", "gt_id", "track_id", "prev_track_id", "category", "x1", "y1",
                                      "x2", "y2", "iou"]
    kinds = list(log[["frame", "kind", "gt_id", "track_id", "prev_track_id"]].itertuples(index=False, name=None))
    assert kinds == [(1, "match", 1, 7, -1), (2, "match", 1, 7, -1), (2, "fp", -1, 9, -1), (3, "idsw", 1, 8, 7)]
    assert log.loc[0, ["x1", "y1", "x2", "y2"]].tolist() == [10, 10, 30, 30] and log.loc[0, "iou"] == 1.0
    empty = event_log(np.zeros((0, 10)), np.zeros((0, 10)), W, H)
    assert len(empty) == 0 and "kind" in empty.columns


def test_mot_event_log_matches_motmetrics_events():
    gt = np.array([[f, 1, 10, 10, 20, 40, 1, -1, -1, -1] for f in (1, 2, 3)], dtype=float)
    res = np.array([[1, 5, 10, 10, 20, 40, 1, -1, -1, -1], [2, 5, 10, 10, 20, 40, 1, -1, -1, -1],
                    [3, 6, 10, 10, 20, 40, 1, -1, -1, -1], [3, 9, 200, 10, 20, 40, 1, -1, -1, -1]], dtype=float)
    log = event_log(gt, res, protocol="mot", gt_format="motchallenge")
    kinds = list(log[["frame", "kind", "gt_id", "track_id", "prev_track_id"]].itertuples(index=False, name=None))
    assert kinds == [(1, "match", 1, 5, -1), (2, "match", 1, 5, -1), (3, "idsw", 1, 6, 5), (3, "fp", -1, 9, -1)]


def test_import_leaves_torch_and_rerun_out():
    code = "import sys, mttjdt.eval, mttjdt.cli.eval; print(sorted(m for m in ('torch', 'rerun') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_eval_plot_draws_one_pair_of_bars_per_class(split, tmp_path, monkeypatch):
    """The figure's bars are the per-class MOTA and IDF1 the evaluator computed (read back from the axes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mttjdt.eval import evaluate

    gt, pred = split
    seen = {}
    real_close = plt.close

    def keep(fig=None):  # look at the figure before it is closed
        if fig is not None and hasattr(fig, "axes"):
            seen["fig"] = fig
        real_close(fig)

    monkeypatch.setattr(plt, "close", keep)
    png = tmp_path / "classes.png"
    assert main(["eval", "--gt", str(gt), "--pred", str(pred), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = evaluate(gt, pred)
    ax = seen["fig"].axes[0]
    heights = [p.get_height() for p in ax.patches]
    n = len(res.per_class)
    assert len(heights) == 2 * n
    assert heights[:n] == pytest.approx([100 * m["MOTA"] for m in res.per_class.values()])
    assert heights[n:] == pytest.approx([100 * m["IDF1"] for m in res.per_class.values()])
    assert main(["eval", "--gt", str(gt), "--pred", str(pred), "--plot", str(tmp_path / "no" / "dir" / "x.png")]) == 0

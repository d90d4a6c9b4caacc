"""``mttjdt bench eval`` at a tiny size: it writes the set, times each evaluator over --repeat runs and prints the
scores it timed (the same as evaluating the written set again)."""

from __future__ import annotations

import re

from mttjdt.cli import main
from mttjdt.eval import evaluate


def test_bench_eval_prints_the_median_and_the_scores_it_timed(tmp_path, capsys):
    d = tmp_path / "set"
    assert main(["bench", "eval", "--gt-lines", "3000", "--repeat", "2", "--dir", str(d),
                 "--skip", "mot,motmetrics"]) == 0
    out = capsys.readouterr().out
    assert "median seconds of 2 run(s), imports done before" in out
    mota = float(re.search(r"mttjdt visdrone: [\d.]+ s  \(MOTA ([\d.]+)", out).group(1))
    assert mota == round(evaluate(d / "gt", d / "pred").overall["MOTA"], 4)
    assert re.search(r"TrackEval: [\d.]+ s", out) or "TrackEval: not installed" in out

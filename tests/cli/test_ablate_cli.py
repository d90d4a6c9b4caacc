"""``mttjdt ablate`` / ``mttjdt analyze`` as a user meets them: bad input is one line, a tiny run writes its tables and
a rerun retrains nothing; analyze reads the ablation's results."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mttjdt.cli import main
from mttjdt.cli.ablate import split_overrides
from mttjdt.errors import InputError


def _tiny_split(root: Path, n_seq: int, n_frames: int, seed: int, width: int = 128, height: int = 96) -> Path:
    import cv2

    rng = np.random.default_rng(seed)
    for s in range(n_seq):
        name = f"s{seed}{s}"
        (root / "sequences" / name).mkdir(parents=True)
        bg = cv2.resize(rng.uniform(60, 120, (height // 8, width // 8, 3)).astype(np.uint8), (width, height))
        pos, vel = rng.uniform([8, 8], [width - 36, height - 28], (3, 2)), rng.uniform(-2, 2, (3, 2))
        lines = []
        for t in range(1, n_frames + 1):
            img = bg.copy()
            for i in range(3):
                x, y = np.round(pos[i] + vel[i] * (t - 1)).astype(int)
                cv2.rectangle(img, (int(x), int(y)), (int(x) + 17, int(y) + 11), (230, 200 - 50 * i, 90 + 60 * i), -1)
                lines.append(f"{t},{i + 1},{x},{y},18,12,1,4,0,0\n")
            cv2.imwrite(str(root / "sequences" / name / f"{t:07d}.png"), img[:, :, ::-1])
        (root / "annotations").mkdir(exist_ok=True)
        (root / "annotations" / f"{name}.txt").write_text("".join(lines))
    return root


TINY = ["--set", "model.backbone_width=8", "--set", "model.fpn_channels=16", "--set", "model.head_convs=1",
        "--set", "train.batch_size=2", "--set", "train.warmup_steps=0", "--set", "train.lr=0.01",
        "--set", "train.pairs.augment.output_size=96", "--set", "train.pairs.augment.scale_range=1,1",
        "--threads", "1", "--no-progress"]


def test_split_overrides():
    got = split_overrides(["model.a=1", "tracker.track_buffer=30", "train.pairs.x=2"])
    assert got["model"] == ("a=1",) and got["tracker"] == ("track_buffer=30",) and got["train"] == ("pairs.x=2",)
    assert got["post"] == ()
    for bad in ("a=1", "nope.a=1", "model.=1", "model.a"):
        with pytest.raises(InputError):
            split_overrides([bad])


@pytest.mark.parametrize("argv,msg", [
    (["ablate", "--out", "o"], "--data DIR"),
    (["ablate", "--data", "nowhere", "--out", "o"], "training split"),
    (["ablate", "--data", "nowhere", "--out", "o", "--configs", "BM+M7"], "unknown module"),
    (["ablate", "--data", "nowhere", "--out", "o", "--budget", "5h"], "--budget"),
    (["ablate", "--data", "nowhere", "--out", "o", "--repeats", "0"], "repeats"),
    (["ablate", "--data", "nowhere", "--out", "o", "--set", "tracker.no_such=1"], "no_such"),
    (["analyze", "--data", "nowhere", "--pred", "x", "--out", "o"], "split folder"),
])
def test_bad_input_is_one_line(argv, msg, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and msg in err and "Traceback" not in err


def test_ablate_then_analyze_end_to_end(tmp_path, capsys):
    data = tmp_path / "data"
    _tiny_split(data / "train", 2, 6, seed=1)
    _tiny_split(data / "val", 2, 5, seed=2)
    out = tmp_path / "abl"
    argv = ["ablate", "--data", str(data), "--out", str(out), "--configs", "BM+M1+M3,BM+M1+M3+M4", "--repeats", "1", "--budget", "3",
            "--no-tracker-ablation", *TINY]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| BM+M1+M3+M4 |" in printed and "trained 1 model(s)" in printed
    table = pd.read_csv(out / "table.csv", index_col=0)
    assert list(table.index) == ["BM+M1+M3", "BM+M1+M3+M4"]
    assert main(argv) == 0
    assert "trained 0 model(s), reused 1" in capsys.readouterr().out
    # another protocol re-scores the same tracks: nothing is trained or detected again
    assert main([*argv, "--protocol", "mot", "--classes", "challenge"]) == 0
    assert "trained 0 model(s), reused 1; tracked 2 run(s), reused 0" in capsys.readouterr().out
    assert np.isfinite(pd.read_csv(out / "table.csv", index_col=0)["MOTA"]).all()
    assert main(argv) == 0  # back to the first protocol: its runs are re-scored again (cheap), same table
    capsys.readouterr()
    pd.testing.assert_frame_equal(pd.read_csv(out / "table.csv", index_col=0), table)

    pred = out / "runs" / "BM+M1+M3+M4" / "seed0" / "results"
    assert main(["analyze", "--data", str(data / "val"), "--pred", str(pred), "--out", str(tmp_path / "an")]) == 0
    printed = capsys.readouterr().out
    assert "OVERALL" in printed
    t3 = pd.read_csv(tmp_path / "an" / "table3.csv", index_col=0)
    assert list(t3.index) == ["s20", "s21", "OVERALL"]
    assert t3.loc["OVERALL", "MOTA"] == pytest.approx(table.loc["BM+M1+M3+M4", "MOTA"])
    assert t3.loc["OVERALL", "# objects"] == 2 * 5 * 3
    for name in ("fig7a.png", "fig7b.png", "fits.csv", "characteristics.csv", "table3.md"):
        assert (tmp_path / "an" / name).is_file()

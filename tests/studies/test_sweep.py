"""One factor at a time: the factors' levels as benchmark settings, the strided split and its composed camera motion,
the summary over seeds and the factor ranking (hand-computed), then one real sweep end to end with the packaged model
on tiny sequences, and its resumption."""

from __future__ import annotations

import dataclasses

import json
import math

import numpy as np
import pandas as pd
import pytest

from mttjdt.cli import main
from mttjdt.data.camera_motion import REGIMES, CameraMotionConfig
from mttjdt.data.synth import generate_split
from mttjdt.data.synth_config import SynthConfig
from mttjdt.data.visdrone import list_images, read_annotation_rows
from mttjdt.errors import InputError
from mttjdt.studies.sweep import (
    FACTORS,
    SweepConfig,
    compose_strided,
    factor,
    level_split_config,
    parse_levels,
    rank_factors,
    run_sweep,
    strided_split,
    summarize_sweep,
)
from mttjdt.studies.sweep.factors import JERKY_RATE_FACTOR, SIZE_SPREAD, controls

TINY = dict(width=320, height=192, pixels_per_metre=(7.0, 11.0))


# ---------------------------------------------------------------------------------------------------------------
# factors and levels
# ---------------------------------------------------------------------------------------------------------------


def test_the_six_factors_and_their_default_levels_parse():
    assert set(FACTORS) == {"size", "density", "light", "camera", "occlusion", "stride"}
    for name, f in FACTORS.items():
        levels = parse_levels(f, None)
        assert len(levels) >= 4, name  # the issue asks >= 4 levels of every factor
        for lv in levels:
            level_split_config(SweepConfig(factor=name), lv)  # a valid SynthConfig


def test_levels_set_exactly_their_own_fields():
    def changed(name, text):
        base = level_split_config(SweepConfig(factor=name, controlled=False),
                                  parse_levels(factor(name), [FACTORS[name].default_levels[0]])[0])
        base = dataclasses.replace(SynthConfig(num_sequences=2, num_frames=90, split_name="sweep"),
                                   **controls(name))  # the controlled base: every other factor at its base level
        cfg = level_split_config(SweepConfig(factor=name), parse_levels(factor(name), [text])[0])
        return {k: getattr(cfg, k) for k in base.__dataclass_fields__ if getattr(cfg, k) != getattr(base, k)}

    assert changed("size", "8") == {"pixels_per_metre": pytest.approx((8 * (1 - SIZE_SPREAD), 8 * (1 + SIZE_SPREAD)))}
    assert changed("density", "40") == {"densities": (40.0,), "density_jitter": 0.0}
    assert changed("light", "night@0.5") == {"light_weights": (0.0, 0.0, 1.0), "exposure_range": (0.5, 0.5)}
    assert changed("light", "dusk") == {"light_weights": (0.0, 1.0, 0.0), "exposure_range": (1.0, 1.0)}
    assert changed("occlusion", "1") == {}  # the benchmark's defaults
    occ0 = changed("occlusion", "0")
    assert occ0 == {"tree_density": 0.0, "street_tree_share": 0.0}
    occ2 = changed("occlusion", "2")
    assert occ2["street_tree_share"] == 1.0 and occ2["tree_density"] == 2.0
    assert occ2["street_tree_spacing_m"] == (3.5, 8.0)
    assert changed("stride", "3") == {"num_frames": 270}  # three times the frames, every third kept
    hover = changed("camera", "hover")["camera"]
    assert hover.regime_weights == (1.0, 0.0, 0.0, 0.0)
    jerky = changed("camera", "jerky")["camera"]
    k = REGIMES.index("slow_pan")
    assert jerky.regime_weights[k] == 1.0 and sum(jerky.regime_weights) == 1.0
    base_rates = CameraMotionConfig().jerk_rate
    assert jerky.jerk_rate[k] == pytest.approx(base_rates[k] * JERKY_RATE_FACTOR)
    assert [r for j, r in enumerate(jerky.jerk_rate) if j != k] == [r for j, r in enumerate(base_rates) if j != k]


def test_a_controlled_level_holds_every_other_factor_at_its_base_level():
    """The size sweep's levels: 50 objects per frame (no jitter, the target hit), day light at exposure 1, the slow
    pan only, the default occluders -- whatever the benchmark would draw per sequence."""
    cfg = level_split_config(SweepConfig(factor="size"), parse_levels(factor("size"), ["4"])[0])
    assert cfg.pixels_per_metre == pytest.approx((3.6, 4.4))  # its own level
    assert cfg.densities == (50.0,) and cfg.density_jitter == 0.0 and cfg.density_match
    assert cfg.light_weights == (1.0, 0.0, 0.0) and cfg.exposure_range == (1.0, 1.0)
    assert cfg.camera.regime_weights == tuple(1.0 if r == "slow_pan" else 0.0 for r in REGIMES)
    assert cfg.tree_density == SynthConfig().tree_density
    free = level_split_config(SweepConfig(factor="size", controlled=False), parse_levels(factor("size"), ["4"])[0])
    assert free.densities == SynthConfig().densities and not free.density_match  # the benchmark's own draws
    # the density sweep sets its own target over the control, and every other factor is still held
    d = level_split_config(SweepConfig(factor="density"), parse_levels(factor("density"), ["10"])[0])
    assert d.densities == (10.0,) and d.pixels_per_metre == pytest.approx((7.2, 8.8))


def test_density_match_brings_the_objects_in_view_to_the_target():
    """Measured on tiny scenes: with density_match the objects in view (five cameras over the sequence) average the
    target within 3% (30.6 / 19.6 / 49.6 for 30 / 20 / 50); as drawn, 18.2 / 27.6 / 55.8."""
    from mttjdt.data.synth_sequence import _DENSITY_TOLERANCE, _DENSITY_VIEWS, _Sequence

    def seen(density_match, seed, target):
        cfg = dataclasses.replace(SynthConfig(num_sequences=1, num_frames=30, **TINY), density_match=density_match)
        seq = _Sequence(cfg, seed, 0, target)
        views = np.unique(np.linspace(0, len(seq.cams) - 1, _DENSITY_VIEWS).round().astype(int))
        return float(np.mean([seq._count_in_view(int(t)) for t in views]))

    cases = ((4, 30.0), (5, 20.0), (6, 50.0))
    for seed, target in cases:
        assert abs(seen(True, seed, target) / target - 1) <= _DENSITY_TOLERANCE, (seed, target)
    off = [abs(seen(False, seed, target) / target - 1) for seed, target in cases]
    assert sum(o > 0.1 for o in off) >= 2  # the scenes' roads put 12-39% more or fewer objects in view


@pytest.mark.parametrize("name, bad", [("size", "0"), ("size", "big"), ("density", "-3"), ("light", "noon"),
                                       ("light", "day@9"), ("camera", "spin"), ("occlusion", "9"),
                                       ("stride", "1.5"), ("stride", "0")])
def test_bad_levels_are_input_errors(name, bad):
    with pytest.raises(InputError, match=name):
        parse_levels(factor(name), [bad])


def test_duplicate_levels_and_unknown_factors_are_input_errors():
    with pytest.raises(InputError, match="twice"):
        parse_levels(factor("size"), "4,8,4")
    with pytest.raises(InputError, match="unknown sweep factor"):
        factor("altitude")
    with pytest.raises(InputError, match="no levels"):
        parse_levels(factor("size"), " , ")


def test_levels_share_the_random_streams_they_do_not_change(tmp_path):
    """Two light levels: the camera stream is the same, so the first frame's ground-truth boxes are identical (the
    objects' stream too: light changes only how they look)."""
    cfgs = [level_split_config(SweepConfig(factor="light", sequences=1, frames=3, width=320, height=192), lv)
            for lv in parse_levels(factor("light"), "day,day@0.5")]
    rows = []
    for i, c in enumerate(cfgs):
        generate_split(tmp_path / str(i), c, seed=7, progress=False)
        (ann,) = sorted((tmp_path / str(i) / "annotations").glob("*.txt"))
        rows.append(read_annotation_rows(ann))
    assert len(rows[0]) > 0
    np.testing.assert_array_equal(rows[0], rows[1])
    img0 = [list_images(p)[0] for p in sorted((tmp_path / "0" / "sequences").iterdir())][0]
    img1 = [list_images(p)[0] for p in sorted((tmp_path / "1" / "sequences").iterdir())][0]
    assert img0.read_bytes() != img1.read_bytes()  # but the pictures differ


# ---------------------------------------------------------------------------------------------------------------
# the strided split
# ---------------------------------------------------------------------------------------------------------------


def _translation(tx: float) -> np.ndarray:
    return np.array([[1.0, 0.0, tx], [0.0, 1.0, 0.0]])  # (2, 3)


def test_compose_strided_multiplies_the_skipped_motions():
    motion = np.stack([_translation(t) for t in range(6)])  # (6, 2, 3): frame t-1 -> t shifts by t px
    out = compose_strided(motion, 2, 3)  # kept frames 0, 2, 4
    assert out.shape == (3, 2, 3)
    np.testing.assert_allclose(out[0], motion[0])
    np.testing.assert_allclose(out[1], _translation(1 + 2))
    np.testing.assert_allclose(out[2], _translation(3 + 4))
    # a rotation then a translation do not commute: the later motion is applied last
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
    out = compose_strided(np.stack([_translation(0), rot, _translation(5)]), 2, 2)
    np.testing.assert_allclose(out[1], np.array([[0.0, -1.0, 5.0], [1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(compose_strided(motion, 1, 6), motion)


def test_strided_split_keeps_every_kth_frame_and_renumbers(tmp_path):
    src = tmp_path / "src"
    generate_split(src, SynthConfig(num_sequences=1, num_frames=7, split_name="sweep", **TINY), seed=3,
                   progress=False)
    dst = strided_split(src, tmp_path / "dst", 3)
    (seq,) = sorted((src / "sequences").iterdir())
    kept = list_images(dst / "sequences" / seq.name)
    assert [p.name for p in kept] == ["0000001.jpg", "0000002.jpg", "0000003.jpg"]  # frames 1, 4, 7
    assert kept[1].resolve() == list_images(seq)[3].resolve()
    a = read_annotation_rows(src / "annotations" / f"{seq.name}.txt")
    b = read_annotation_rows(dst / "annotations" / f"{seq.name}.txt")
    for new, old in ((1, 1), (2, 4), (3, 7)):
        np.testing.assert_array_equal(b[b[:, 0] == new][:, 1:], a[a[:, 0] == old][:, 1:])
    assert set(b[:, 0].astype(int)) <= {1, 2, 3}
    assert (dst / "camera_motion" / f"GMC-{seq.name}.txt").is_file()
    with pytest.raises(ValueError):
        strided_split(src, tmp_path / "x", 0)


# ---------------------------------------------------------------------------------------------------------------
# summary and ranking
# ---------------------------------------------------------------------------------------------------------------


def _runs(values: dict[tuple[str, str], list[float]], name: str = "size"):
    rows = []
    for (level, tracker), vals in values.items():
        for s, v in enumerate(vals):
            rows.append({"factor": name, "level": level, "level_x": float(len(level)), "seed": s,
                         "tracker": tracker, "MOTA": v, "IDF1": v / 2})
    return pd.DataFrame(rows)


def test_summary_is_mean_and_sample_std_per_level_and_tracker():
    runs = _runs({("8", "mttjdt"): [0.40, 0.44], ("4", "mttjdt"): [0.10, 0.20], ("8", "bytetrack"): [0.3]})
    s = summarize_sweep(runs)
    assert list(zip(s["tracker"], s["level"])) == [("mttjdt", "8"), ("mttjdt", "4"), ("bytetrack", "8")]
    r = s.iloc[1]
    assert r["n"] == 2 and r["MOTA_mean"] == pytest.approx(0.15)
    assert r["MOTA_std"] == pytest.approx(math.sqrt(2 * 0.05 ** 2))  # sample std of (0.10, 0.20)
    assert (r["MOTA_min"], r["MOTA_max"]) == (0.10, 0.20)
    assert math.isnan(s.iloc[2]["MOTA_std"])  # one seed: no spread
    assert len(summarize_sweep(runs.iloc[:0])) == 0


def test_rank_factors_orders_by_the_range_of_the_mean():
    a = summarize_sweep(_runs({("4", "mttjdt"): [0.1, 0.2], ("8", "mttjdt"): [0.4, 0.5]}, "size"))
    b = summarize_sweep(_runs({("day", "mttjdt"): [0.40, 0.42], ("night", "mttjdt"): [0.38, 0.40]}, "light"))
    r = rank_factors([b, a])
    assert list(r["factor"]) == ["size", "light"]
    assert r.iloc[0]["MOTA_range"] == pytest.approx(0.3)
    assert (r.iloc[0]["MOTA_best"], r.iloc[0]["MOTA_worst"]) == ("8", "4")
    assert r.iloc[1]["MOTA_range"] == pytest.approx(0.02)
    assert r.iloc[1]["MOTA_max_std"] == pytest.approx(math.sqrt(2 * 0.01 ** 2))


# ---------------------------------------------------------------------------------------------------------------
# end to end
# ---------------------------------------------------------------------------------------------------------------


def test_a_real_sweep_runs_resumes_and_writes_the_long_table(tmp_path):
    cfg = SweepConfig(factor="stride", levels=("1", "2"), seeds=2, sequences=1, frames=8, width=320, height=192,
                      base_overrides=("pixels_per_metre=7.0,11.0",), threads=1)
    res = run_sweep(cfg, tmp_path / "sw", progress=False)
    runs = pd.read_csv(tmp_path / "sw" / "sweep.csv")
    assert list(runs.columns[:5]) == ["factor", "level", "seed", "tracker", "level_x"]
    for m in ("MOTA", "IDF1", "HOTA", "DetA", "AssA", "Rcll", "Prcn", "IDSW"):
        assert m in runs.columns
    assert len(runs) == 2 * 2 * 3  # levels x seeds x trackers
    assert set(runs["tracker"]) == {"mttjdt", "bytetrack", "mttjdt-nochain"} and set(runs["seed"]) == {5000, 5001}
    # the chain cue off is the mttjdt preset with chain_mode none, on the same detections without paired boxes
    nochain = json.loads((tmp_path / "sw" / "runs" / "1" / "seed5000" / "mttjdt-nochain" / "stage.json").read_text())
    assert nochain["use_chain"] is False and nochain["chain_mode"] == "none"
    assert runs["MOTA"].between(-10, 1).all() and runs["IDF1"].between(0, 1).all()
    # the stride-2 split has every other frame of a 16-frame sequence, tracked at 15 frames/s
    split = tmp_path / "sw" / "data" / "2" / "seed5000"
    (seq,) = sorted((split / "sequences").iterdir())
    assert len(list_images(seq)) == 8
    run = json.loads((tmp_path / "sw" / "runs" / "2" / "seed5000" / "mttjdt" / "stage.json").read_text())
    assert run["frame_rate"] == 15
    assert res.counts["detected"] == 4 and res.counts["tracked"] == 12
    assert (tmp_path / "sw" / "plots" / "stride.png").stat().st_size > 1000
    md = (tmp_path / "sw" / "sweep.md").read_text()
    assert "tracker `mttjdt`" in md and "| 2 |" in md
    # resumed: nothing recomputed, the same table
    again = run_sweep(cfg, tmp_path / "sw", progress=False)
    assert again.counts["detected"] == 0 and again.counts["tracked"] == 0
    assert again.counts["reused_detections"] == 4 and again.counts["reused_runs"] == 12
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "sw" / "sweep.csv"), runs)


def test_cli_sweep_reports_bad_input_in_one_line(tmp_path, capsys):
    assert main(["sweep", "altitude", "--out", str(tmp_path / "a")]) == 2
    assert "unknown sweep factor 'altitude'" in capsys.readouterr().err
    assert main(["sweep", "size", "--levels", "4,huge", "--out", str(tmp_path / "b")]) == 2
    assert "level 'huge'" in capsys.readouterr().err
    assert main(["sweep", "size", "--size", "big", "--out", str(tmp_path / "c")]) == 2
    assert "--size" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()

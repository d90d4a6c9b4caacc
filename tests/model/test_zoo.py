"""Packaged models: packaging (fp16, card, hash), resolution by name and by path, hash check, clear errors."""

import json

import pytest
import torch

from mttjdt.cli import main
from mttjdt.train.package import package_model
from mttjdt.errors import InputError
from mttjdt.model import ModelConfig, build_model, load_checkpoint, save_checkpoint
from mttjdt.model.zoo import default_model_name, list_models, model_card, resolve_weights, sha256_file

TINY = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)


@pytest.fixture()
def zoo(tmp_path):
    torch.manual_seed(0)
    model = build_model(TINY)
    save_checkpoint(tmp_path / "run.pt", model, TINY, {"step": 12})
    wdir = tmp_path / "weights"
    package_model(tmp_path / "run.pt", "tiny-a", {"scores": {"val": {"MOTA": 0.5}}}, out_dir=wdir, default=False)
    package_model(tmp_path / "run.pt", "tiny-b", {}, out_dir=wdir, default=True)
    return model, wdir


def test_packaging_writes_fp16_and_a_card_with_its_hash(zoo):
    model, wdir = zoo
    cards = list_models(wdir)
    assert [c["name"] for c in cards] == ["tiny-b", "tiny-a"]  # default first
    card = cards[1]
    assert card["sha256"] == sha256_file(wdir / "tiny-a.pt") and card["dtype"] == "float16"
    assert card["scores"]["val"]["MOTA"] == 0.5 and card["model_config"]["fpn_channels"] == 16
    obj = torch.load(wdir / "tiny-a.pt", weights_only=True)
    assert all(v.dtype == torch.float16 for v in obj["state_dict"].values() if v.is_floating_point())
    # loads back as float32 weights equal to the fp16-rounded original
    m, cfg, _ = load_checkpoint(resolve_weights("tiny-a", wdir))
    assert cfg == TINY
    for k, v in model.state_dict().items():
        if v.is_floating_point():
            assert torch.equal(m.state_dict()[k], v.half().float()), k


def test_default_flag_moves(zoo, tmp_path):
    _, wdir = zoo
    package_model(tmp_path / "run.pt", "tiny-a", {}, out_dir=wdir, default=True)
    assert [c["name"] for c in list_models(wdir) if c["default"]] == ["tiny-a"]


def test_resolution_by_name_and_path_and_hash_check(zoo, tmp_path):
    _, wdir = zoo
    assert resolve_weights("tiny-a", wdir) == (wdir / "tiny-a.pt").resolve()
    assert resolve_weights(str(tmp_path / "run.pt"), wdir) == tmp_path / "run.pt"  # an existing path wins
    with pytest.raises(InputError, match=r"packaged: tiny-b, tiny-a"):
        resolve_weights("nonesuch", wdir)
    good = sha256_file(wdir / "tiny-a.pt")
    data = bytearray((wdir / "tiny-a.pt").read_bytes())
    data[-10] ^= 0xFF
    (wdir / "tiny-a.pt").write_bytes(bytes(data))
    bad = sha256_file(wdir / "tiny-a.pt")
    for spec in ("tiny-a", wdir / "tiny-a.pt"):  # by name and by path
        with pytest.raises(InputError) as err:
            resolve_weights(spec, wdir)
        assert good in str(err.value) and bad in str(err.value)
    assert model_card("tiny-b", wdir)["name"] == "tiny-b"


def test_package_refuses_bad_names(tmp_path):
    save_checkpoint(tmp_path / "run.pt", build_model(TINY), TINY)
    with pytest.raises(InputError, match="model name"):
        package_model(tmp_path / "run.pt", "../evil", {}, out_dir=tmp_path / "w")


def test_models_cli_json_parses_default_first(capsys):
    assert main(["models", "--json"]) == 0
    cards = json.loads(capsys.readouterr().out)
    assert isinstance(cards, list) and cards, "the repository ships packaged models: `mttjdt models` must list them"
    for c in cards:
        assert {"name", "path", "sha256"} <= set(c)
    assert cards[0]["default"] is True and cards[0]["name"] == default_model_name()
    assert sum(bool(c.get("default")) for c in cards) == 1


def test_unknown_weights_name_is_one_line_listing_the_packaged_names(tmp_path, capsys):
    import cv2
    import numpy as np

    frames = tmp_path / "frames"  # a valid input: the inputs are checked before the weights are resolved
    frames.mkdir()
    cv2.imwrite(str(frames / "0000001.jpg"), np.zeros((96, 160, 3), np.uint8))
    code = main(["track", "--weights", "no-such-model", "--source", str(frames), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "neither a weights file nor a packaged model" in err
    assert len(err.strip().splitlines()) == 1


def test_package_with_tuned_thresholds_from_the_cli(tmp_path, capsys):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from tiny_split import make_tiny_split

    from mttjdt.model.checkpoint_file import read_checkpoint

    split = make_tiny_split(tmp_path / "tune", n_seq=1, n_frames=4, n_obj=3, width=128, height=96)
    save_checkpoint(tmp_path / "run.pt", build_model(TINY), TINY, {"step": 3})
    (tmp_path / "card.json").write_text(json.dumps({"training": {"steps": 3}}))
    assert main(["models", "--package", str(tmp_path / "run.pt"), "--name", "tuned", "--out", str(tmp_path / "w"),
                 "--card", str(tmp_path / "card.json"), "--tune-data", str(split)]) == 0
    assert "per-class thresholds" in capsys.readouterr().out
    card = list_models(tmp_path / "w")[0]
    thr = card["postprocess"]["class_score_thresholds"]
    assert len(thr) == 10 and card["training"] == {"steps": 3} and len(card["thresholds"]["report"]) == 10
    assert read_checkpoint(tmp_path / "w" / "tuned.pt")["extra"]["postprocess"]["class_score_thresholds"] == thr
    with pytest.raises(InputError, match="unknown setting"):
        package_model(tmp_path / "run.pt", "bad", {}, out_dir=tmp_path / "w2", postprocess={"nope": 1})
    assert not (tmp_path / "w2").exists()  # nothing half-written


def test_package_with_an_input_scale(tmp_path, capsys):
    """``--input-scale``: stored in the packaged model's config and card (thresholds chosen at that scale: the tune
    split is tracked with the resized frames), the weights unchanged; a value out of range writes nothing."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from tiny_split import make_tiny_split

    split = make_tiny_split(tmp_path / "tune", n_seq=1, n_frames=4, n_obj=3, width=128, height=96)
    save_checkpoint(tmp_path / "run.pt", build_model(TINY), TINY, {"step": 3})
    assert main(["models", "--package", str(tmp_path / "run.pt"), "--name", "scaled", "--out", str(tmp_path / "w"),
                 "--input-scale", "1.25", "--tune-data", str(split)]) == 0
    card = list_models(tmp_path / "w")[0]
    assert card["model_config"]["input_scale"] == 1.25 and "x1.25" in card["architecture"]
    _, cfg, _ = load_checkpoint(tmp_path / "w" / "scaled.pt")
    assert cfg.input_scale == 1.25 and cfg.fpn_channels == TINY.fpn_channels
    capsys.readouterr()
    assert main(["models", "--package", str(tmp_path / "run.pt"), "--name", "bad", "--out", str(tmp_path / "w2"),
                 "--input-scale", "9"]) == 2
    assert "input_scale" in capsys.readouterr().err and not (tmp_path / "w2").exists()
    # with --tune-data the scale is checked before the tune split is tracked: the same one-line error
    assert main(["models", "--package", str(tmp_path / "run.pt"), "--name", "bad", "--out", str(tmp_path / "w2"),
                 "--input-scale", "9", "--tune-data", str(split)]) == 2
    assert "input_scale" in capsys.readouterr().err and not (tmp_path / "w2").exists()


def test_models_cli_lists_each_models_scores_and_measured_speed_per_cpu_kind(zoo, monkeypatch, capsys):
    _, wdir = zoo
    card_path = wdir / "tiny-a.json"
    card = json.loads(card_path.read_text())
    card["speed"] = {"frame": "960x540", "threads": 2, "kinds": {
        "amx": {"auto_engine": "torch-bf16", "auto_fps": 31.25, "fastest_engine": "torch-bf16", "fastest_fps": 31.25},
        "avx2-restricted": {"auto_engine": "torch-cl", "auto_fps": 12.5, "fastest_engine": "onnx-int8",
                            "fastest_fps": 14.0}}}
    card_path.write_text(json.dumps(card))
    import mttjdt.model.zoo as zoo_mod

    real = zoo_mod.list_models
    monkeypatch.setattr(zoo_mod, "list_models", lambda weights_dir=None: real(wdir))
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    block = out[out.index("tiny-a"):]
    assert "val      MOTA 50.0%" in block
    assert "speed    960x540, 2 threads, end to end: amx 31.2 fps (torch-bf16) | avx2-restricted 12.5 fps " \
           "(torch-cl), 14.0 (onnx-int8)" in block
    assert out.index("tiny-b") < out.index("tiny-a")  # the default first; its card has no speed: no line
    assert "speed" not in out[:out.index("tiny-a")]

"""The default packaged model: loads by name and by path with its hash checked, finds objects on a held-out
synthetic sequence made here (recall and precision floors), and fine-tuning from it resumes exactly."""

import dataclasses

import pytest
import torch

from mttjdt.config import from_dict
from mttjdt.data.synth import SynthConfig, generate_split
from mttjdt.train.state import load_training_state
from mttjdt.train.detection_eval import evaluate_detections
from mttjdt.train.config import load_train_config
from mttjdt.train.loop import train
from mttjdt.model import load_checkpoint, postprocess_config_for
from mttjdt.model.config import ModelConfig
from mttjdt.model.zoo import default_model_name, list_models, model_card, resolve_weights, sha256_file

#: Floors for the default model on the sequence below (class-agnostic matching at IoU 0.5, score >= 0.3, its
#: per-class thresholds and input scale applied). mttjdt-synth-w32-v3 measured recall 0.730, precision 0.896, pair
#: links 0.991 on it (v2: 0.719 / 0.849 / 0.997, v1: 0.513 / 0.602 / 0.951); the floors sit well above v1, leave
#: room for numeric drift, and a successor must not fall below them.
RECALL_FLOOR = 0.66
PRECISION_FLOOR = 0.80
PAIR_LINK_FLOOR = 0.95



def test_the_packaged_models_ship_with_the_package():
    """The weights are in the repository (mttjdt/model/weights): a packaging regression is a failure here, not a
    skip of every quality floor below."""
    names = [c["name"] for c in list_models()]
    assert names and default_model_name() in names
    assert resolve_weights(default_model_name()).is_file()


@pytest.fixture(scope="module")
def heldout(tmp_path_factory):
    """One day-light sequence from a seed and split name no training split uses."""
    cfg = SynthConfig(num_sequences=1, num_frames=8, width=960, height=540, split_name="floortest",
                      light_weights=(1.0, 0.0, 0.0))
    root = tmp_path_factory.mktemp("heldout") / "val"
    generate_split(root, cfg, seed=90210, progress=False)
    return root


def test_default_model_loads_by_name_and_path_with_its_card():
    name = default_model_name()
    card = model_card(name)
    path = resolve_weights(name)
    assert sha256_file(path) == card["sha256"]
    by_name, cfg, extra = load_checkpoint(name)
    by_path, cfg2, _ = load_checkpoint(path)
    assert cfg == cfg2 == from_dict(ModelConfig, card["model_config"])
    for k, v in by_name.state_dict().items():
        assert torch.equal(v, by_path.state_dict()[k]), k
    assert card["size_bytes"] <= 25 * 2**20 and card["dtype"] == "float16"
    for key in ("training", "scores", "command"):
        assert key in card, key
    assert extra["postprocess"] == card["postprocess"]


@pytest.mark.slow
def test_default_model_finds_objects_on_a_heldout_sequence(heldout):
    model, cfg, extra = load_checkpoint(default_model_name())
    post = postprocess_config_for(cfg, tuned=extra.get("postprocess"))
    m = evaluate_detections(model, heldout, post, iou_threshold=0.5, score_threshold=0.3)
    assert m["num_gt"] > 100
    assert m["recall"] >= RECALL_FLOOR, m
    assert m["precision"] >= PRECISION_FLOOR, m
    assert m["pair_link_acc"] >= PAIR_LINK_FLOOR, m  # the t-1 boxes of true positives land on the same objects


@pytest.mark.slow
def test_finetuning_from_the_packaged_model_resumes_exactly(heldout, tmp_path):
    card = model_card(default_model_name())
    sets = ["max_steps=4", "time_budget_s=0", "batch_size=1", "num_threads=1", "checkpoint_every=2",
            "pairs.augment.output_size=128", "ema_decay=0.9", "warmup_steps=1"]
    base = load_train_config("cpu", sets)
    cfg = dataclasses.replace(base, model=from_dict(ModelConfig, card["model_config"]))
    init = default_model_name()
    train(heldout, tmp_path / "full", cfg, progress_bar=False, init_weights=init)
    train(heldout, tmp_path / "cut", cfg, progress_bar=False, init_weights=init, stop_after_steps=3)
    train(heldout, tmp_path / "cut", None, resume=True, progress_bar=False)
    a, b = load_training_state(tmp_path / "full" / "last.pt"), load_training_state(tmp_path / "cut" / "last.pt")
    assert a[0]["step"] == b[0]["step"] == 4 and b[0]["init_weights"] == init
    for k in a[1]:
        assert torch.equal(a[1][k], b[1][k]), k
    for k, v in a[0]["ema"]["weights"].items():
        assert torch.equal(v, b[0]["ema"]["weights"][k]), k

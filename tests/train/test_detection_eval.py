"""Detection matching: the cached path equals the network path; perfect detections give AP 1; AP by hand."""

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "model"))
from tiny_split import make_tiny_split  # noqa: E402

from mttjdt.data.visdrone import open_split  # noqa: E402
from mttjdt.train.detection_eval import (  # noqa: E402
    _match,
    greedy_match,
    match_cached_detections,
    match_detections,
    summarize_matches,
)
from mttjdt.infer.stream import OnlineTracker, TorchBackend, track_sources  # noqa: E402
from mttjdt.infer.sources import from_sequence  # noqa: E402
from mttjdt.errors import InputError  # noqa: E402
from mttjdt.model import ModelConfig, build_model, postprocess_config_for  # noqa: E402
from mttjdt.tracking import preset  # noqa: E402

TINY = ModelConfig(backbone_width=8, fpn_channels=16, head_convs=1)
POST = postprocess_config_for(TINY, score_threshold=0.01, max_detections=20)


@pytest.fixture(scope="module")
def split(tmp_path_factory):
    return make_tiny_split(tmp_path_factory.mktemp("de") / "s", n_seq=2, n_frames=5, n_obj=3, width=128, height=96)


def test_cached_matches_equal_network_matches(split, tmp_path):
    torch.manual_seed(1)
    model = build_model(TINY).eval()
    online = OnlineTracker(TorchBackend(model, TINY, precision="fp32"), POST, preset("mttjdt"))
    track_sources([from_sequence(s) for s in open_split(split).sequences], online, tmp_path / "r", "fp", progress=False)
    a = match_detections(model, split, POST)
    b = match_cached_detections(split, tmp_path / "r")
    assert len(a.scores) > 0
    # the streaming backend folds the backbone's BatchNorms into its convolutions (mttjdt.model.fusion), the same
    # function to float32 rounding: 1.9e-6 relative was seen on one score of 160 (rtol 1e-6 failed once)
    np.testing.assert_allclose(a.scores, b.scores, rtol=1e-5)
    assert np.array_equal(a.classes, b.classes) and np.array_equal(a.tp_class, b.tp_class)
    assert a.num_gt == b.num_gt
    with pytest.raises(InputError, match="no detection cache"):
        match_cached_detections(split, tmp_path / "nowhere")


def test_ground_truth_as_detections_scores_one(split):
    """Feed the annotations themselves as detections: every class AP 1, precision and recall 1, links exact."""
    sp = open_split(split)

    def frames(seq, n):
        ann = seq.annotations()
        for t in range(2, n + 1):
            fa, fp = ann.frame(t), ann.frame(t - 1)
            keep = fa.scores > 0
            prev = {i: b for i, b in zip(fp.ids.tolist(), fp.boxes_xyxy)}
            boxes = np.stack([np.stack([prev.get(i, b), b]) for i, b in zip(fa.ids[keep].tolist(),
                                                                             fa.boxes_xyxy[keep])]).reshape(-1, 2, 4)
            yield t, t - 1, boxes, np.full(len(boxes), 0.9), fa.classes[keep]

    m = _match(sp, frames, 0.5, 0, 0.3)
    s = summarize_matches(m)
    assert s["precision"] == 1.0 and s["ap50_agnostic"] == pytest.approx(1.0)
    assert all(v == pytest.approx(1.0) for v in s["ap50_per_class"].values())
    assert s["pair_link_acc"] == 1.0
    # frame 1 has no pair: the GT counted is that of frames 2..n
    n_gt = sum(int((seq.annotations().frame(t).scores > 0).sum()) for seq in sp.sequences
               for t in range(2, seq.num_frames + 1))
    assert s["num_gt"] == n_gt and s["recall"] == 1.0


def test_greedy_match_by_score():
    gt = np.array([[0, 0, 10, 10]], float)
    det = np.array([[0, 0, 10, 10], [1, 1, 10, 10]], float)
    assert greedy_match(det, np.array([0.2, 0.9]), gt, 0.5).tolist() == [-1, 0]  # the higher score takes it
    assert greedy_match(det[:0], np.zeros(0), gt, 0.5).tolist() == []

"""The peers on a model's own detection caches (mttjdt.bench.peers_dets): the export, and a tiny end-to-end run
in the peers' environment (skipped, with the reason, when scripts/peers_venv.sh has not made it)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from mttjdt.bench.peers import PeerSpec, find_peers_python
from mttjdt.bench.peers_dets import export_cache, peers_on_detections
from mttjdt.errors import InputError
from mttjdt.infer.stream import save_detection_cache

W, H, FRAMES = 320, 240, 20


def _scene():
    """Four cars moving 3 px a frame: GT rows (VisDrone) and per-frame paired detections equal to them."""
    start = np.array([[40.0, 40.0], [200.0, 60.0], [60.0, 160.0], [220.0, 170.0]])
    gt, dets = [], []
    for t in range(1, FRAMES + 1):
        c = start + (t - 1) * np.array([3.0, 1.0])  # (4, 2)
        prev = start + max(t - 2, 0) * np.array([3.0, 1.0])
        boxes = np.concatenate([c - 10, c + 10], axis=1)  # (4, 4) xyxy at t
        pb = np.concatenate([prev - 10, prev + 10], axis=1)
        for i, b in enumerate(boxes):
            gt.append([t, i + 1, b[0], b[1], 20, 20, 1, 4, 0, 0])
        dets.append(SimpleNamespace(boxes_xyxy=np.stack([pb, boxes], axis=1), scores=np.full(4, 0.9),
                                    classes=np.full(4, 4), id_scores=np.ones(4)))
    return np.asarray(gt), dets


def _split_and_results(root: Path) -> tuple[Path, Path]:
    gt, dets = _scene()
    split, results = root / "split", root / "results"
    (split / "sequences" / "s1").mkdir(parents=True)
    for t in range(1, FRAMES + 1):
        Image.fromarray(np.zeros((H, W, 3), np.uint8)).save(split / "sequences" / "s1" / f"{t:07d}.jpg")
    (split / "annotations").mkdir()
    np.savetxt(split / "annotations" / "s1.txt", gt, fmt="%d", delimiter=",")
    results.mkdir()
    res = gt.copy()
    res[:, 8:] = -1
    np.savetxt(results / "s1.txt", res, fmt="%d", delimiter=",")  # ChainingX's row: the GT itself
    save_detection_cache(results / "s1.dets.npz", list(range(1, FRAMES + 1)), dets)
    return split, results


def test_the_exported_cache_holds_the_boxes_at_t_and_the_motion(tmp_path):
    _, results = _split_and_results(tmp_path)
    aff = np.tile(np.eye(2, 3), (FRAMES, 1, 1))
    aff[1:, 0, 2] = 4.0
    path = export_cache(results / "s1.dets.npz", aff, FRAMES, W, H, tmp_path / "s1.npz")
    _, dets = _scene()
    with np.load(path) as z:
        assert int(z["num_frames"]) == FRAMES and (int(z["width"]), int(z["height"])) == (W, H)
        np.testing.assert_array_equal(z["boxes_xyxy"][z["frame"] == 7], dets[6].boxes_xyxy[:, 1])
        assert z["affines"].shape == (FRAMES, 2, 3) and z["affines"][5, 0, 2] == 4.0
    (tmp_path / "bad.npz").write_bytes(b"not a cache")
    with pytest.raises(InputError, match="not a detection cache"):
        export_cache(tmp_path / "bad.npz", aff, FRAMES, W, H, tmp_path / "x.npz")


def test_a_results_folder_without_caches_is_refused(tmp_path):
    split, results = _split_and_results(tmp_path)
    (results / "s1.dets.npz").unlink()
    with pytest.raises(InputError, match="run mttjdt track"):
        peers_on_detections(split, results, tmp_path / "work", "python", specs=[], log=None)


PEERS = find_peers_python()


@pytest.mark.skipif(PEERS is None, reason="no peers' environment: run scripts/peers_venv.sh (boxmot, trackers)")
def test_peers_on_perfect_detections_of_a_tiny_split(tmp_path):
    split, results = _split_and_results(tmp_path)
    specs = [PeerSpec("trackers/SORTTracker/b30", "trackers", "SORTTracker", "none", {"lost_track_buffer": 30}),
             PeerSpec("trackers/BoTSORTTracker+truecmc/b30", "trackers", "BoTSORTTracker", "true",
                      {"lost_track_buffer": 30})]
    rows = peers_on_detections(split, results, tmp_path / "work", PEERS, specs=specs, log=None)
    by = {r["tracker"]: r for r in rows}
    # the split has no camera_motion/: the true-motion variant is left out
    assert set(by) == {"mttjdt/ChainingX", "trackers/SORTTracker/b30"}
    assert by["mttjdt/ChainingX"]["MOTA"] == pytest.approx(1.0) and by["mttjdt/ChainingX"]["IDF1"] == pytest.approx(1.0)
    sort = by["trackers/SORTTracker/b30"]
    assert sort["IDSW"] == 0 and sort["IDF1"] > 0.9 and sort["ms_per_frame"] > 0  # one id per car, a late start

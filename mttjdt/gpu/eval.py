"""The evaluation phase of the GPU run (:mod:`mttjdt.gpu.run`): held-out detection AP per class and mAP50
with the network on the device, then streaming tracking and MOTA / IDF1 / HOTA under the VisDrone protocol."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from mttjdt.gpu.record import Budget, RunRecord, _log
from mttjdt.gpu.settings import GpuRunConfig

__all__ = ["evaluate_phase"]

class _DeviceModel:
    """A model on a device, seen as a CPU model: inputs go to the device, head outputs come back. Lets
    :func:`mttjdt.train.loop.evaluate_detections` (which feeds CPU tensors) run the network on a GPU."""

    def __init__(self, model, device):
        self.model = model.to(device).eval()
        self.cfg = model.cfg
        self.device = device

    def eval(self):
        self.model.eval()
        return self

    def extract(self, x):
        return self.model.extract(x.to(self.device))

    def head(self, feats_prev, feats_cur):
        return {k: (None if v is None else v.float().cpu()) for k, v in self.model.head(feats_prev, feats_cur).items()}

    def locations(self, hw):
        return self.model.locations(hw)


def evaluate_phase(cfg: GpuRunConfig, model_path: Path, heldout: Path, work: Path, deadline: float,
                   info: dict[str, Any], rec: RunRecord) -> None:
    """Held-out detection AP (per class, mAP50) and, time permitting, tracking + VisDrone MOTA / IDF1 / HOTA."""
    import torch

    from mttjdt.data.categories import category_name
    from mttjdt.train.detection_eval import evaluate_detections
    from mttjdt.model import load_checkpoint, postprocess_config_for

    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    model, mcfg, _ = load_checkpoint(model_path)
    t0 = time.time()
    try:
        det = evaluate_detections(_DeviceModel(model, device), heldout, max_frames_per_sequence=cfg.eval_frames)
        where = str(device)
    except Exception as exc:  # noqa: BLE001 - an evaluator that cannot take the adapter: the CPU
        _log(f"evaluation: detection AP on {device} failed ({exc}); on the CPU instead")
        model = model.cpu()
        det = evaluate_detections(model, heldout, max_frames_per_sequence=cfg.eval_frames)
        where = "cpu"
    per_class = {f"{int(c)} {category_name(int(c))}": v for c, v in det.get("ap50_per_class", {}).items()}
    info["detection"] = {**det, "mAP50": det.get("ap50"), "ap50_per_class_named": per_class, "device": where,
                         "seconds": round(time.time() - t0, 2)}
    rec.write()
    _log(f"evaluation: mAP50 {det.get('ap50', float('nan')):.4f} on the held-out split")
    if Budget.left(deadline) < 5:
        info["tracking"] = {"skipped": "no time left in the evaluation share"}
        return
    from mttjdt.data.visdrone import open_split
    from mttjdt.infer.stream import OnlineTracker, TorchBackend, config_fingerprint, track_sources
    from mttjdt.infer.sources import from_sequence
    from mttjdt.eval import evaluate
    from mttjdt.tracking import preset

    t0 = time.time()
    model.to(device)
    backend = TorchBackend(model, mcfg, device=str(device))
    post_cfg = postprocess_config_for(mcfg)
    tracker_cfg = preset(cfg.tracker_preset)
    online = OnlineTracker(backend, post_cfg, tracker_cfg)
    res_dir = work / "results"
    fp = config_fingerprint(mcfg, post_cfg, tracker_cfg, extra={"model": str(model_path), "t": time.time()})
    split = open_split(heldout)
    track_sources([from_sequence(s) for s in split.sequences], online, res_dir, fp, save_dets=False, progress=False)
    track_s = time.time() - t0
    n_frames = sum(s.num_frames for s in split.sequences)
    result = evaluate(heldout, res_dir, protocol="visdrone", classes="all")
    d = result.to_dict()
    info["tracking"] = {"protocol": "visdrone", "classes": "all", "tracker_preset": cfg.tracker_preset,
                        "device": str(device), "precision": "fp32", "overall": d["OVERALL"],
                        "per_sequence": {k: v for k, v in d.items() if k not in ("OVERALL", "per_class")},
                        "per_class": d.get("per_class"), "frames": n_frames, "track_seconds": round(track_s, 2),
                        "seconds": round(time.time() - t0, 2)}
    o = d["OVERALL"]
    _log(f"evaluation: MOTA {o.get('MOTA')} IDF1 {o.get('IDF1')} HOTA {o.get('HOTA')} (visdrone protocol)")

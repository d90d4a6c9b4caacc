"""The MTTJDT network: ResNet-18 + FPN (per frame, cached) and the FCOSx paired head (per frame pair).

Public API::

    from mttjdt.model import ModelConfig, MTTJDT, build_model, preprocess_frame, load_checkpoint, save_checkpoint
    from mttjdt.model.postprocess import PostprocessConfig, decode_paired, PairedDetections, FrameMeta  # numpy only

    model = build_model(ModelConfig(), backbone_weights=None)  # nn.Module; weights = torchvision resnet18 file
    x, meta = preprocess_frame(image_rgb_uint8, model.cfg)     # x (1,3,H',W') normalised, padded to size_divisor;
                                                              # meta: FrameMeta (scale, padding, original size)
    feats = model.extract(x)                 # tuple of FPN levels (1, C, H'/s, W'/s): the per-frame cached part
    raw = model.head(feats_prev, feats_cur)  # dict: 'cls_logits' (B,L,10), 'id_logits' (B,L,1),
                                             # 'reg' (B,L,8) pixel distances l,t,r,b of the t-1 box then the t box,
                                             # 'ctr' (B,L,1) quality: centre-ness or IoU (used only when cfg.uses_quality)
    points, strides = model.locations(x.shape[-2:])   # (L,2) float32 xy pixel positions, (L,) strides
    post = postprocess_config_for(model.cfg)           # PostprocessConfig with use_quality set for this model
    dets = decode_paired({k: v[0].numpy() for k, v in raw.items()}, points, strides, post, meta)
    # dets.boxes_xyxy (N,2,4) original pixels (t-1, t), .scores (N,), .classes (N,) VisDrone ids 1..10, .id_scores (N,)

    save_checkpoint(path, model, model.cfg, extra={...})   # atomic
    model, cfg, extra = load_checkpoint(path)              # eval mode; InputError on a foreign/corrupt file

Memory Sharing: ``extract`` runs once per frame; keep its output and pass it as ``feats_prev`` at the next frame.
``head`` fuses the two frames per level by channel concatenation and a 3x3 fusion conv (see ``mttjdt.model.head``).
``model(prev, cur)`` (``forward``) = both halves, for training.

Ablation switches (Table 2): BM = ``ModelConfig(get_point=False)`` (+ ``PostprocessConfig(nms="hard")``);
M1 = ``get_point=True`` (default); M2 = ``cls_attention=True``; M3 = ``PostprocessConfig(nms="soft")`` (default).
"""

from __future__ import annotations

from mttjdt.model.config import ModelConfig
from mttjdt.model.postprocess import (
    FrameMeta,
    PairedDetections,
    PostprocessConfig,
    decode_paired,
    distance2bbox,
)

# torch-backed names load on first use, so ``import mttjdt.model.postprocess`` (the ONNX engine) and
# ``mttjdt.model.ModelConfig`` never import torch.
_LAZY = {
    "ResNet18": "mttjdt.model.backbone",
    "resnet18": "mttjdt.model.backbone",
    "load_backbone_weights": "mttjdt.model.backbone",
    "load_checkpoint": "mttjdt.model.checkpoint",
    "read_checkpoint": "mttjdt.model.checkpoint_file",
    "save_checkpoint": "mttjdt.model.checkpoint_file",
    "MTTJDT": "mttjdt.model.detector",
    "build_model": "mttjdt.model.detector",
    "compute_locations": "mttjdt.model.detector",
    "normalize_images": "mttjdt.model.detector",
    "preprocess_frame": "mttjdt.model.detector",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'mttjdt.model' has no attribute {name!r}")


__all__ = [
    "ModelConfig",
    "MTTJDT",
    "build_model",
    "preprocess_frame",
    "normalize_images",
    "compute_locations",
    "load_checkpoint",
    "save_checkpoint",
    "read_checkpoint",
    "resnet18",
    "ResNet18",
    "load_backbone_weights",
    "PostprocessConfig",
    "PairedDetections",
    "FrameMeta",
    "decode_paired",
    "distance2bbox",
    "postprocess_config_for",
]


def postprocess_config_for(model_cfg: ModelConfig, tuned: dict | None = None, **overrides) -> PostprocessConfig:
    """A PostprocessConfig matching the model (the quality output in scores iff the model trains one: BM's
    centre-ness or ``iou_quality``), then ``tuned`` (settings stored with the model: a checkpoint's
    ``extra["postprocess"]`` or an ONNX export's ``model.json``, e.g. per-class thresholds chosen on a
    validation split), then ``overrides``."""
    from mttjdt.config import from_dict, to_dict

    base = to_dict(PostprocessConfig(use_quality=model_cfg.uses_quality))
    base.update(tuned or {})
    base.update(overrides)
    return from_dict(PostprocessConfig, base, where="postprocess.")

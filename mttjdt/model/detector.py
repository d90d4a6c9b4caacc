"""The MTTJDT network: ResNet-18 -> FPN per frame (cached), FCOSx head on the (t-1, t) pair.

``extract`` is the per-frame half (run once per frame while tracking; its output is what Memory Sharing caches),
``head`` the pair half, ``forward(prev, cur)`` both for training (the two frames go through the backbone as one
batch). ``locations`` gives the pixel position and stride of every output location, in the order of the
flattened outputs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from mttjdt.model.backbone import BackboneWeights, ResNet18, load_backbone_weights
from mttjdt.model.config import ModelConfig
from mttjdt.model.fpn import FPN
from mttjdt.model.head import FCOSxHead
from mttjdt.model.postprocess import FrameMeta
from mttjdt.model.preprocess import normalize_resize_pad

__all__ = ["MTTJDT", "build_model", "preprocess_frame", "normalize_images", "compute_locations"]


class MTTJDT(nn.Module):
    """Joint detection and tracking network; see :mod:`mttjdt.model` for the contract of each method."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.backbone = ResNet18(cfg.backbone_width)
        self.fpn = FPN(cfg.stage_channels, cfg.fpn_levels, cfg.fpn_channels)
        self.head = FCOSxHead(
            cfg.fpn_channels,
            cfg.num_classes,
            cfg.strides,
            num_convs=cfg.head_convs,
            fusion_channels=cfg.fusion_channels,
            cls_attention=cfg.cls_attention,
            reg_exp_cap=cfg.reg_exp_cap,
            cls_prior=cfg.cls_prior,
        )
        # Normalisation constants as buffers (not persistent: they come from the config).
        self.register_buffer("pixel_mean", torch.tensor(cfg.pixel_mean).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("pixel_std", torch.tensor(cfg.pixel_std).view(1, 3, 1, 1), persistent=False)

    def extract(self, images: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """Normalised frames (B, 3, H, W), H and W multiples of ``size_divisor`` -> FPN levels (B, C, H/s, W/s)."""
        if images.ndim != 4 or images.shape[1] != 3:
            raise ValueError(f"extract: expected (B, 3, H, W) images, got {tuple(images.shape)}")
        d = self.cfg.size_divisor
        if images.shape[-1] % d or images.shape[-2] % d:
            raise ValueError(f"extract: H and W must be multiples of {d} (use preprocess_frame), got {tuple(images.shape[-2:])}")
        return self.fpn(self.backbone(images))

    def forward(self, images_prev: torch.Tensor, images_cur: torch.Tensor, prev_grad: bool = True) -> dict[str, torch.Tensor]:
        """Both frames through ``extract``, then ``head``: the training path.

        ``prev_grad=False`` extracts frame t-1 without autograd (as the streaming cache does): the backbone learns
        from frame t only and a training step costs about a third less; the head still sees both frames.
        """
        if not prev_grad:
            with torch.no_grad():
                feats_prev = self.extract(images_prev)
            return self.head(tuple(f.detach() for f in feats_prev), self.extract(images_cur))
        b = images_prev.shape[0]
        feats = self.extract(torch.cat([images_prev, images_cur], dim=0))  # each (2B, C, h, w)
        return self.head(tuple(f[:b] for f in feats), tuple(f[b:] for f in feats))

    def normalize(self, images_uint8: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) uint8 RGB (or float 0..255) -> normalised float32."""
        return (images_uint8.float() - self.pixel_mean) / self.pixel_std

    def locations(self, hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Pixel centres (L, 2) float32 xy and strides (L,) float32 of every output location for input size hw."""
        return compute_locations(self.cfg, hw)

    def load_backbone_weights(self, weights: str | Path | BackboneWeights) -> None:
        """Strictly load backbone weights into the backbone, nothing else: a torchvision resnet18 state-dict file or
        the ``backbone.*`` tensors of an mttjdt checkpoint / packaged model
        (:func:`mttjdt.model.backbone.load_backbone_weights`)."""
        load_backbone_weights(self.backbone, weights)


def compute_locations(cfg: ModelConfig, hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Locations of a padded input of size ``hw`` = (H, W): ``points`` (L, 2) xy, ``strides`` (L,).

    Location (i, j) of a level with stride s sits at pixel (j * s + s // 2, i * s + s // 2) (FCOS); order is level,
    then row, then column, matching the flattened head outputs.
    """
    h, w = int(hw[0]), int(hw[1])
    pts, strides = [], []
    for s in cfg.strides:
        hl, wl = -(-h // s), -(-w // s)
        ys, xs = np.meshgrid(np.arange(hl), np.arange(wl), indexing="ij")  # (hl, wl) each
        p = np.stack([xs.reshape(-1), ys.reshape(-1)], axis=1).astype(np.float32) * s + s // 2  # (hl*wl, 2)
        pts.append(p)
        strides.append(np.full(len(p), s, dtype=np.float32))
    return np.concatenate(pts, axis=0), np.concatenate(strides, axis=0)


def build_model(cfg: ModelConfig | None = None, backbone_weights: str | Path | BackboneWeights | None = None) -> MTTJDT:
    """A fresh model (random initialisation from torch's RNG); with ``backbone_weights`` its backbone then starts
    from them and the FPN and head keep their fresh initialisation.

    ``backbone_weights``: a torchvision resnet18 ImageNet state-dict file, or an mttjdt model checkpoint or packaged
    model's name whose ``backbone.*`` tensors are copied (its ``backbone_width`` must equal ``cfg.backbone_width``);
    strict key and shape check, InputError otherwise (:func:`mttjdt.model.backbone.load_backbone_weights`).
    """
    model = MTTJDT(cfg or ModelConfig())
    if backbone_weights is not None:
        model.load_backbone_weights(backbone_weights)
    return model


def normalize_images(images_uint8: torch.Tensor, cfg: ModelConfig) -> torch.Tensor:
    """(B, 3, H, W) uint8 RGB -> normalised float32 with the config's mean/std."""
    mean = torch.tensor(cfg.pixel_mean, dtype=torch.float32).view(1, 3, 1, 1)
    std = torch.tensor(cfg.pixel_std, dtype=torch.float32).view(1, 3, 1, 1)
    return (images_uint8.float() - mean) / std


def preprocess_frame(image_rgb: np.ndarray, cfg: ModelConfig, scale: float | None = None,
                     channels_last: bool = False) -> tuple[torch.Tensor, FrameMeta]:
    """One RGB uint8 frame (H, W, 3) -> normalised tensor (1, 3, H', W') padded (bottom/right, zeros after
    normalisation = the mean colour) to a multiple of ``cfg.size_divisor``, and the :class:`FrameMeta` mapping
    boxes back to the original pixels. ``scale`` resizes the frame first (bilinear, half-pixel centres; 1 = native
    size; None = the model's ``cfg.input_scale``). The work: :func:`mttjdt.model.preprocess.normalize_resize_pad`.

    ``channels_last``: return the (H', W', 3) buffer itself as an NCHW tensor in the channels_last memory layout
    (no copy: what a channels_last network reads); False = a contiguous NCHW tensor.
    """
    a, meta = normalize_resize_pad(image_rgb, cfg.pixel_mean, cfg.pixel_std, cfg.size_divisor,
                                   cfg.input_scale if scale is None else scale)
    x = torch.from_numpy(a).permute(2, 0, 1)[None]  # (H', W', 3) -> (1, 3, H', W'), channels_last strides
    return (x if channels_last else x.contiguous()), meta

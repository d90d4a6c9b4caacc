"""The model's frozen configuration (no torch import: the ONNX engine and the CLI read it cheaply)."""

from __future__ import annotations

from dataclasses import dataclass

from mttjdt.data.categories import NUM_MODEL_CLASSES

__all__ = ["ModelConfig", "RESNET18_STAGE_CHANNELS", "INFERENCE_ONLY_FIELDS"]

#: ModelConfig fields that change how frames are fed to the network, not its weights: a checkpoint's weights fit
#: any value of them (fine-tuning from a checkpoint that differs only here is allowed; the run inherits them).
INFERENCE_ONLY_FIELDS = ("input_scale",)
#: Accepted range of ``ModelConfig.input_scale`` (below, objects vanish; above, a 960x540 frame no longer fits).
INPUT_SCALE_RANGE = (0.25, 4.0)

#: Output channels of ResNet-18's layer1..layer4 at the standard width 64 (C2..C5).
RESNET18_STAGE_CHANNELS = (64, 128, 256, 512)


@dataclass(frozen=True)
class ModelConfig:
    """Architecture of the MTTJDT network (ResNet-18 + FPN + FCOSx paired head) and its ablation switches.

    Everything that changes the parameter shapes or the meaning of the raw outputs lives here, so a checkpoint
    carries it and a mismatch is detected on load.
    """

    #: Number of object classes (VisDrone 1..10 -> model classes 0..9). Fixed by the data set.
    num_classes: int = NUM_MODEL_CLASSES
    #: Base width of the ResNet-18 (torchvision: 64). Only 64 loads torchvision ImageNet weights; smaller values
    #: make tiny models for tests. Raising it widens every stage (cost grows ~quadratically).
    backbone_width: int = 64
    #: FPN output levels as ResNet stage indices: 3 -> P3 (stride 8), 4 -> P4 (16), 5 -> P5 (32). Paper FCOS uses
    #: P3-P7; the small objects of UAV video live on P3, so P3-P5 is the default. Adding lower levels (2 = stride
    #: 4) finds smaller objects at ~10x the head cost on a CPU.
    fpn_levels: tuple[int, ...] = (3, 4, 5)
    #: Channels of every FPN level and of the head. FCOS: 256; 96 trains in minutes on 2 CPU cores.
    fpn_channels: int = 96
    #: Number of 3x3 conv + GroupNorm + ReLU layers in each head tower (classification, regression). FCOS: 4.
    head_convs: int = 2
    #: Channels of the fusion conv that merges the (t-1, t) feature concatenation (Memory Sharing); 0 = fpn_channels.
    fusion_channels: int = 0
    #: M1 ``get_point``: positives from the centre region, unreliable far-apart pairs disregarded, CIoU
    #: localisation; the centre-ness output is then not trained and not used in scores. False = BM (FCOS
    #: centre-ness + standard positive sampling).
    get_point: bool = True
    #: M2 ``cls_attention``: the classification tower's features (through a sigmoid) multiply the fused features
    #: before the regression tower. The paper found it hurts (Table 2); off by default.
    cls_attention: bool = False
    #: IoU-aware scoring (not in the paper; IoU-Net / IoU-aware RetinaNet): the quality output ("ctr") is trained
    #: to predict the IoU of the location's frame-t box with its ground truth, and detection scores become
    #: ``sqrt(cls * quality)``, so well-localised boxes outrank poorly localised ones in (soft-)NMS and in the
    #: tracker's high/low split. Replaces centre-ness when ``get_point`` is False. Off = the paper's heads.
    iou_quality: bool = False
    #: Images are padded (bottom/right) to a multiple of this; must be a multiple of the largest stride.
    size_divisor: int = 32
    #: Per-channel RGB mean and std (0..255 scale) used to normalise frames; ImageNet's, so torchvision weights fit.
    pixel_mean: tuple[float, ...] = (123.675, 116.28, 103.53)
    pixel_std: tuple[float, ...] = (58.395, 57.12, 57.375)
    #: Upper bound on the exponent of the regression output (distances = exp(min(x, cap)) * stride); keeps early
    #: training from overflowing. Raising it allows larger boxes per level.
    reg_exp_cap: float = 8.0
    #: Prior probability of the classification logits at initialisation (FCOS/RetinaNet: 0.01).
    cls_prior: float = 0.01
    #: Inference only (not in the paper): every frame is resized by this factor before the network, and boxes are
    #: mapped back to the frame's pixels; 1 = native size. Training crops ignore it (they keep
    #: ``AugmentConfig.scale_range``), so a model trained at native scale can run larger: raising it finds the
    #: 5-10 px pedestrians, people and motors better (on VisDrone-DET a larger input gave about +12 mAP) at about
    #: ``input_scale ** 2`` times the network's cost, and shrinks what the coarsest level sees of large objects.
    #: Chosen per packaged model on a validation split (its card); a fine-tuned model inherits its parent's.
    input_scale: float = 1.0

    def __post_init__(self):
        if self.num_classes < 1:
            raise ValueError("num_classes must be >= 1")
        if self.backbone_width < 1:
            raise ValueError("backbone_width must be >= 1")
        if not self.fpn_levels or sorted(set(self.fpn_levels)) != list(self.fpn_levels):
            raise ValueError(f"fpn_levels must be increasing and unique, got {self.fpn_levels}")
        if min(self.fpn_levels) < 2 or max(self.fpn_levels) > 5:
            raise ValueError(f"fpn_levels must lie in 2..5 (ResNet stages C2..C5), got {self.fpn_levels}")
        if self.fpn_channels < 1 or self.head_convs < 0 or self.fusion_channels < 0:
            raise ValueError("fpn_channels must be >= 1, head_convs and fusion_channels >= 0")
        if self.size_divisor % max(self.strides) != 0:
            raise ValueError(f"size_divisor {self.size_divisor} must be a multiple of the largest stride {max(self.strides)}")
        if len(self.pixel_mean) != 3 or len(self.pixel_std) != 3 or min(self.pixel_std) <= 0:
            raise ValueError("pixel_mean and pixel_std need 3 values, std > 0")
        if not 0.0 < self.cls_prior < 1.0:
            raise ValueError("cls_prior must lie in (0, 1)")
        lo, hi = INPUT_SCALE_RANGE
        if not lo <= self.input_scale <= hi:
            raise ValueError(f"input_scale must lie in [{lo}, {hi}], got {self.input_scale}")

    @property
    def strides(self) -> tuple[int, ...]:
        """Stride in pixels of each FPN level (2**level)."""
        return tuple(2**lvl for lvl in self.fpn_levels)

    @property
    def stage_channels(self) -> tuple[int, ...]:
        """Channels of C2..C5 at this backbone width."""
        return tuple(c * self.backbone_width // 64 for c in RESNET18_STAGE_CHANNELS)

    @property
    def quality_target(self) -> str | None:
        """What the quality output ('ctr') is trained on: "iou" (``iou_quality``), "centerness" (BM), or None (M1:
        not trained, not used)."""
        if self.iou_quality:
            return "iou"
        return None if self.get_point else "centerness"

    @property
    def uses_quality(self) -> bool:
        """Whether the quality output is trained and multiplied into detection scores."""
        return self.quality_target is not None

"""Where every configuration's backbone starts from (``AblationConfig.backbone_weights``, ``--backbone-weights``).

The source is read once before any work (:func:`read_backbone_init`): a torchvision ``resnet18`` ImageNet file, or
an mttjdt model checkpoint / packaged model's name (only its ``backbone.*`` tensors are used). For a checkpoint,
every configuration's model config takes its ``backbone_width`` (:func:`mttjdt.studies.ablate.plan.plan_runs`);
:func:`check_backbone_fits` then loads the tensors into a throwaway backbone of each planned width, so a source
that does not fit fails before the first training rather than inside it. The file's SHA-256 is the source's
identity in the models' fingerprints: other weights (or a changed file) train new models.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Literal

if TYPE_CHECKING:
    from mttjdt.model.backbone import BackboneWeights

__all__ = ["BackboneInit", "read_backbone_init", "check_backbone_fits"]


@dataclass(frozen=True)
class BackboneInit:
    """What the ablation records of its backbone weights (in the model manifests and ``table.md``)."""

    #: As given: a file path or a packaged model's name.
    spec: str
    #: The file it resolved to.
    path: Path
    #: ``"torchvision"`` (a resnet18 state-dict file) or ``"mttjdt"`` (a model checkpoint / packaged model).
    kind: Literal["torchvision", "mttjdt"]
    #: Hex SHA-256 of the file: its identity in the fingerprints.
    sha256: str
    #: The checkpoint's ``backbone_width``, which every configuration takes; None for a torchvision file.
    backbone_width: int | None = None

    @property
    def description(self) -> str:
        """One line for ``table.md``, e.g. ``"`m.pt` (mttjdt checkpoint, backbone_width 32; sha256 1a2b3c4d…)"``."""
        what = ("torchvision resnet18 weights" if self.kind == "torchvision"
                else f"mttjdt checkpoint, backbone_width {self.backbone_width} taken by every configuration")
        return f"`{self.spec}` ({what}; sha256 {self.sha256[:12]}…)"


def read_backbone_init(spec: str | Path) -> tuple[BackboneInit, "BackboneWeights"]:
    """Resolve and read ``spec`` (:func:`mttjdt.model.backbone.read_backbone_weights`; InputError when it is no
    weights file nor packaged model, or unreadable); return its record and the tensors read."""
    from mttjdt.model.backbone import read_backbone_weights
    from mttjdt.model.zoo import sha256_file

    weights = read_backbone_weights(spec)
    init = BackboneInit(spec=str(spec), path=weights.path, kind=weights.kind, sha256=sha256_file(weights.path),
                        backbone_width=weights.backbone_width)
    return init, weights


def check_backbone_fits(weights: "BackboneWeights", widths: Iterable[int]) -> None:
    """Load ``weights`` into a fresh ResNet-18 of each of ``widths``: InputError (naming the problem and the fix)
    when they do not fit one of them."""
    from mttjdt.model.backbone import ResNet18, load_backbone_weights

    for width in sorted(set(widths)):
        load_backbone_weights(ResNet18(width), weights)

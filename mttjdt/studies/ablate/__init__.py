"""The paper's ablation (Table 2) on any data, as one resumable run — plus a tracker-level ablation at fixed
detections.

What a configuration name means (``"BM+M1+M3+M4"``; the order of the modules does not matter, ``BM`` is implied):

* **BM** — the base model: FCOS centre-ness and standard positive sampling (``ModelConfig(get_point=False)``),
  plain NMS (``PostprocessConfig(nms="hard")``), chaining-only association (CTracker-style, see
  :func:`chaining_only_tracker`).
* **M1** ``get_point`` — ``ModelConfig(get_point=True)``: centre-region positives, CIoU instead of centre-ness.
* **M2** ``cls_attention`` — ``ModelConfig(cls_attention=True)``.
* **M3** Gaussian soft-NMS over paired boxes — ``PostprocessConfig(nms="soft")``.
* **M4** ChainingX — the ``mttjdt`` tracker preset (Kalman + chain cue, low-score second association, a buffer of
  lost tracks) instead of chaining-only association.

Only M1 and M2 change the network, so configurations that differ in M3/M4 alone share one trained model, whose
network runs once over the evaluation split and is decoded with and without soft-NMS (M3); configurations that
differ in M4 alone share one set of detections, re-tracked by :func:`mttjdt.infer.stream.retrack_cache`. Every
run goes through three cached stages, each a folder with a ``stage.json`` holding the fingerprint of everything
that determines it::

    OUT/models/<label>-s<seed>-<fp>/      model.pt, last.pt     model config, train config (seed, budget), data,
                                                                SHA-256 of the backbone weights (if any)
    OUT/detections/<label>-s<seed>-<fp>/  <seq>.dets.npz        + post-processing config, precision, evaluation data
    OUT/runs/<config>/seed<seed>/          results/, metrics.json  + tracker config, protocol, classes

A stage whose ``stage.json`` says ``done`` with the same fingerprint is reused, never recomputed; so an interrupted
ablation resumes where it stopped, raising ``repeats`` only trains the new seeds, and changing the protocol only
re-evaluates. Repeat ``r`` uses seed ``seed + r``.

``AblationConfig.backbone_weights`` starts every configuration's backbone from a torchvision resnet18 file or from
an mttjdt checkpoint / packaged model (its backbone only; every configuration then takes its ``backbone_width``);
FPN and head start fresh and everything trains for the budget (:mod:`mttjdt.studies.ablate.backbone`).

Outputs (``OUT/``): ``table.md`` / ``table.csv`` (mean ± std over repeats of MOTA, MOTP, IDF1, Prcn, Rcll, IDP, IDR,
FN, FP, IDSW, HOTA; rates in percent; ``table.md`` also gives each configuration's difference to BM, marked where
it exceeds twice the spread over seeds, see :func:`differences_to_reference`), ``runs.csv`` (every run, rates as
fractions), ``paper_table2.csv`` (the paper's numbers, labelled), ``plots/<metric>.png``, ``tracker_table.md`` /
``tracker_table.csv`` and ``plots/trackers.png`` (the tracker-level ablation) and ``ablation.json`` (the
configuration and where each run lives). Each run's per-sequence metrics are in
``runs/<config>/seed<seed>/metrics.json`` and its tracker output in ``.../results/`` (the input of
``mttjdt analyze --pred``).

The network-facing work (train, detect, evaluate) goes through an :class:`AblationStages` object;
:class:`TorchStages` is the real one, tests can hand in a fake to check the bookkeeping alone.

Layout of this package (everything above is importable from ``mttjdt.studies.ablate`` itself):
:mod:`~mttjdt.studies.ablate.plan` (configuration names, budget, :class:`AblationConfig`, :func:`plan_runs`),
:mod:`~mttjdt.studies.ablate.stages` (:class:`AblationStages`, :class:`TorchStages`),
:mod:`~mttjdt.studies.ablate.manifests` (fingerprints, ``stage.json``), :mod:`~mttjdt.studies.ablate.splits`
(split fingerprints, first-frames subsets), :mod:`~mttjdt.studies.ablate.tables`, :mod:`~mttjdt.studies.ablate.plots`,
:mod:`~mttjdt.studies.ablate.backbone` (``--backbone-weights``: where every backbone starts from),
:mod:`~mttjdt.studies.ablate.tracker` (the tracker-level ablation) and :mod:`~mttjdt.studies.ablate.run`
(:func:`run_ablation`).
"""

from __future__ import annotations

from mttjdt.studies.ablate.backbone import BackboneInit, check_backbone_fits, read_backbone_init
from mttjdt.studies.ablate.manifests import MANIFEST
from mttjdt.studies.ablate.plan import (
    PAPER_CONFIGS,
    AblationConfig,
    Budget,
    Modules,
    RunSpec,
    chaining_only_tracker,
    parse_configs,
    plan_runs,
    tracker_for,
)
from mttjdt.studies.ablate.plots import write_plots, write_tracker_plot
from mttjdt.studies.ablate.run import AblationResult, run_ablation
from mttjdt.studies.ablate.splits import first_frames_split, split_fingerprint
from mttjdt.studies.ablate.stages import CHECKPOINT_NAME, AblationStages, TorchStages, retrack_dir
from mttjdt.studies.ablate.tables import (
    LOWER_IS_BETTER,
    METRICS,
    REFERENCE_CONFIG,
    SPREAD_FACTOR,
    differences_to_reference,
    format_differences_md,
    format_table_md,
    format_tracker_table_md,
    pick_metrics,
    summarize_runs,
)
from mttjdt.studies.ablate.tracker import TrackerVariant, default_tracker_variants, run_tracker_ablation

__all__ = [
    "PAPER_CONFIGS",
    "METRICS",
    "Modules",
    "Budget",
    "AblationConfig",
    "RunSpec",
    "TrackerVariant",
    "AblationStages",
    "TorchStages",
    "AblationResult",
    "parse_configs",
    "chaining_only_tracker",
    "tracker_for",
    "plan_runs",
    "split_fingerprint",
    "run_ablation",
    "summarize_runs",
    "format_table_md",
    "default_tracker_variants",
    "run_tracker_ablation",
    "retrack_dir",
    # module-level names of the former single module, kept importable from here
    "LOWER_IS_BETTER",
    "MANIFEST",
    "CHECKPOINT_NAME",
    "pick_metrics",
    "first_frames_split",
    "write_plots",
    "write_tracker_plot",
    "format_tracker_table_md",
    # added with the package
    "REFERENCE_CONFIG",
    "SPREAD_FACTOR",
    "differences_to_reference",
    "format_differences_md",
    "BackboneInit",
    "read_backbone_init",
    "check_backbone_fits",
]

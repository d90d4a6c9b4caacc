"""One factor at a time: held-out synthetic sequences that differ only in one factor (object size, density, light,
camera motion, occlusion, frame stride), tracked with one model and both tracker presets, scored per level.

:mod:`~mttjdt.studies.sweep.factors` (what each factor's levels mean as benchmark settings),
:mod:`~mttjdt.studies.sweep.run` (:class:`SweepConfig`, :func:`run_sweep`: the resumable stages) and
:mod:`~mttjdt.studies.sweep.report` (summary over seeds, markdown, plot, :func:`rank_factors`).
``mttjdt sweep FACTOR`` is the command line of :func:`run_sweep`.
"""

from __future__ import annotations

from mttjdt.studies.sweep.factors import FACTORS, Factor, Level, factor, parse_levels
from mttjdt.studies.sweep.report import collect_sweeps, format_sweep_md, rank_factors, summarize_sweep, write_sweep_plot
from mttjdt.studies.sweep.run import (
    HELD_OUT_SEED,
    SWEEP_METRICS,
    TRACKER_PRESETS,
    SweepConfig,
    SweepResult,
    compose_strided,
    level_characteristics,
    level_split,
    level_split_config,
    run_sweep,
    strided_split,
)

__all__ = ["FACTORS", "Factor", "Level", "factor", "parse_levels", "SweepConfig", "SweepResult", "run_sweep",
           "strided_split", "compose_strided", "level_split_config", "level_split", "level_characteristics", "TRACKER_PRESETS", "SWEEP_METRICS",
           "HELD_OUT_SEED", "summarize_sweep", "format_sweep_md", "write_sweep_plot", "rank_factors", "collect_sweeps"]

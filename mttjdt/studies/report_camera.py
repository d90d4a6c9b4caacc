"""The report blocks of ChainingX on plain detections (``mttjdt report``'s ``camera_sources`` and
``camera_sources_row`` generators), written from the CSVs of ``mttjdt bench tracker --camera-motion DIR --plain``
(``plain_rows_summary.csv``) and ``scripts/camera_sources_study.py`` (``synthetic_sources.csv``), one folder."""

from __future__ import annotations

from pathlib import Path

from mttjdt.errors import InputError

__all__ = ["camera_sources_block", "camera_sources_row_block"]


def _folder(sources: dict[str, Path], gen: str) -> Path:
    if len(sources) != 1:
        raise InputError(f"the {gen} generator takes one folder, got {len(sources)}")
    return next(iter(sources.values()))


def _summary(d: Path):
    from mttjdt.studies.report_io import read_csv as _read_csv

    return _read_csv(d / "plain_rows_summary.csv")


def _vs(s, col: str):
    """(mean, ci_low, ci_high, p) of ChainingX-from-the-boxes minus column ``col`` over the runs."""
    from mttjdt.studies.ablate.effects import paired_t

    diff = (s["chainingx_plain_IDF1"] - s[col]).to_numpy(float)
    lo, hi, p = paired_t(diff)
    return float(diff.mean()), lo, hi, p


def _same_detections(d: Path) -> str:
    """The check that the peers' committed rows are on these detections: the paired ChainingX rows recomputed by
    ``--plain`` (``plain_rows.csv``) against the committed ones (``camera_motion_rows.csv``), as a sentence."""
    from mttjdt.studies.report_io import read_csv

    if not (d / "plain_rows.csv").is_file() or not (d / "camera_motion_rows.csv").is_file():
        return ""
    a = read_csv(d / "plain_rows.csv")
    b = read_csv(d / "camera_motion_rows.csv")
    a = a[a["cmc"] == "chain"][["seed", "sequence", "IDF1"]]
    b = b[b["tracker"] == "mttjdt/ChainingX"][["seed", "sequence", "IDF1"]]
    m = a.merge(b, on=["seed", "sequence"])
    return (f" The peers' rows were made on the same detections: the paired ChainingX rows recomputed here differ "
            f"from the committed ones by at most {(m['IDF1_x'] - m['IDF1_y']).abs().max():.1e} IDF1 on {len(m)} of "
            f"{len(a)} runs.")


def camera_sources_block(sources: dict[str, Path]) -> str:
    """The page's tables: the camera-motion benchmark (means, the paired comparisons with interval and Holm's p,
    the estimate's error) and the synthetic splits (every source on the packaged model's detections)."""
    from mttjdt.studies.ablate.effects import ALPHA, holm
    from mttjdt.studies.report_io import read_csv as _read_csv

    d = _folder(sources, "camera_sources")
    s = _summary(d)
    n, n_seq = len(s), s["sequence"].nunique()
    seeds = ", ".join(str(int(x)) for x in sorted(s["seed"].unique()))
    rows = [("ChainingX, camera motion from the boxes (no paired boxes)", "chainingx_plain_IDF1"),
            ("ChainingX, no compensation (no paired boxes)", "chainingx_plain_nocmc_IDF1"),
            ("ChainingX given the true motion (no paired boxes)", "chainingx_plain_truecmc_IDF1"),
            ("ChainingX with the paired boxes (the joint detector's output)", "chainingx_paired_IDF1"),
            ("BoT-SORT given the true motion (best of the peers' true-motion BoT-SORTs per run)", "oracle_IDF1"),
            ("best peer of each run (any tracker, any setting)", "best_peer_IDF1")]
    out = [f"{n_seq} real UAV camera motions x scene seeds {seeds} ({n} runs), the same detections for every "
           "tracker; IDF1 at IoU 0.5 (py-motmetrics)." + _same_detections(d), "",
           "| tracker (plain detections unless said) | mean IDF1 | ChainingX from the boxes better on |",
           "|---|---:|---|"]
    for label, col in rows:
        if col == "chainingx_plain_IDF1":
            out.append(f"| **{label}** | **{s[col].mean():.4f}** | |")
            continue
        g = s["chainingx_plain_IDF1"] - s[col]
        out.append(f"| {label} | {s[col].mean():.4f} | {int((g > 0).sum())} of {n} runs |")
    tests = {"the true-motion BoT-SORT": _vs(s, "oracle_IDF1"), "ChainingX with paired boxes":
             _vs(s, "chainingx_paired_IDF1"), "ChainingX given the true motion": _vs(s, "chainingx_plain_truecmc_IDF1")}
    p_holm = holm([t[3] for t in tests.values()])
    out += ["", f"ChainingX from the boxes minus (per run, mean [95% interval], p after Holm's correction across the "
            f"{len(tests)} comparisons; **bold**: p_holm < {ALPHA:g}):", ""]
    for (what, (m, lo, hi, _)), q in zip(tests.items(), p_holm):
        txt = f"{m:+.4f} [{lo:+.4f}, {hi:+.4f}], p_holm {q:.2g}"
        out.append(f"- {what}: " + (f"**{txt}**" if q < ALPHA else f"{txt} (not resolved at {n} runs)"))
    g = s["gain_vs_oracle"]
    worst = s.loc[g.idxmin()]
    out += ["", f"Behind the true-motion BoT-SORT on {int((g < 0).sum())} of {n} runs, by more than 0.01 on "
            f"{int((g < -0.01).sum())}; the worst: {worst['sequence']} (seed {int(worst['seed'])}) by "
            f"{-worst['gain_vs_oracle']:.4f}.",
            f"The estimate against the true motion, at the image centre, per run: median error "
            f"{s['est_err_median_px'].median():.2f} px (runs from {s['est_err_median_px'].min():.2f} to "
            f"{s['est_err_median_px'].max():.2f}), 95th percentile {s['est_err_p95_px'].median():.2f} px "
            f"(worst run {s['est_err_p95_px'].max():.2f}); frames without an estimate: "
            f"{100 * s['est_missing'].mean():.2f}%. Tracker update with the estimate: "
            f"{s['ms_per_frame'].median():.2f} ms a frame (median over runs).", ""]
    syn = _read_csv(d / "synthetic_sources.csv")
    scored = syn[syn["MOTA"].notna()]
    out += ["The packaged model's detections of synthetic splits (which have frames and their true motion), tracked "
            "by `mttjdt track-dets` from each source (official VisDrone protocol, all classes, %):", "",
            "| split | camera motion from | MOTA | IDF1 | HOTA | IDSW |", "|---|---|---:|---:|---:|---:|"]
    for _, r in scored.iterrows():
        out.append(f"| {r['split']} | {r['camera_motion']} | {100 * r['MOTA']:.1f} | {100 * r['IDF1']:.1f} | "
                   f"{100 * r['HOTA']:.1f} | {int(r['IDSW'])} |")
    cost = syn[syn["flow_ms_median"].notna()] if "flow_ms_median" in syn else syn.iloc[0:0]
    if len(cost):
        parts = [f"{r['split']} {r['flow_ms_median']:.1f} ms median, {r['flow_ms_p90']:.1f} ms at the 90th "
                 f"percentile ({int(r['frames'])} frames)" for _, r in cost.iterrows()]
        out += ["", "The frames' estimate (sparse optical flow at half size) per 960x540 frame: " + "; ".join(parts)
                + "."]
    if "cpu_with_s" in syn:
        for _, r in syn[syn["cpu_with_s"].notna()].iterrows():
            out += ["", f"The boxes' estimate in the tracker speed benchmark's whole process ({int(r['frames'])} frames "
                    f"x {r['dets_per_frame']:.0f} detections, `track-dets --preset bytetrack` with and without "
                    f"`--set detection_motion=true`, fresh processes, medians of {int(r['runs'])} interleaved): CPU "
                    f"{r['cpu_without_s']:.2f} s -> {r['cpu_with_s']:.2f} s "
                    f"({100 * (r['cpu_with_s'] / r['cpu_without_s'] - 1):+.0f}%, "
                    f"{1e3 * (r['cpu_with_s'] - r['cpu_without_s']) / r['frames']:.2f} ms a frame), wall "
                    f"{r['wall_without_s']:.2f} s -> {r['wall_with_s']:.2f} s."]
    return "\n".join(out) + "\n"


def camera_sources_row_block(sources: dict[str, Path]) -> str:
    """The README's rows: ChainingX on plain detections beside the true-motion BoT-SORT, on the same detections."""
    from mttjdt.studies.ablate.effects import paired_t

    d = _folder(sources, "camera_sources_row")
    s = _summary(d)
    g = s["gain_vs_oracle"]
    n = len(s)
    lo, hi, p = paired_t(g.to_numpy(float))
    return "\n".join([
        "| the same 34 runs, **plain detections** (paired boxes dropped; IDF1) | IDF1 | ChainingX better on |",
        "|---|---:|---|",
        f"| **mttjdt ChainingX**, camera motion estimated from the boxes | **{s['chainingx_plain_IDF1'].mean():.3f}** | |",
        f"| ChainingX, no compensation | {s['chainingx_plain_nocmc_IDF1'].mean():.3f} | |",
        f"| BoT-SORT + true motion (the best of the original, boxmot and trackers BoT-SORTs per run) | "
        f"{s['oracle_IDF1'].mean():.3f} | {int((g > 0).sum())} of {n} runs (behind by more than 0.01 on "
        f"{int((g < -0.01).sum())}); ChainingX minus it {g.mean():+.3f} [{lo:+.3f}, {hi:+.3f}], "
        f"p {p:.1g} (one test) |"]) + "\n"

"""Tables of issue 24 from the CSVs of `mttjdt bench tracker --peers` (docs/peers.md and the README).

    python scripts/peers_report.py --camera runs/peers/seed0.csv runs/peers/seed1.csv \
        --detections runs/peers/detections.csv --out docs/peers

Writes into --out: ``camera_motion_rows.csv`` (every tracker x sequence x scene seed), ``camera_motion_summary.csv``
(per sequence and seed: ChainingX, the true-motion BoT-SORT, the best peer), ``camera_motion_per_tracker.md`` (each
tracker family at its best grid point per sequence, means over the 17 x 2 runs), ``camera_motion_per_sequence.md``
(ChainingX against the oracle and the best peer, mean of the seeds) and ``detections.md`` (the packaged model's
detections: every tracker, VisDrone protocol). Prints the headline numbers.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from mttjdt.bench.peers import summarize
from mttjdt.fileio import atomic_write_text


def _md(df: pd.DataFrame, floats: dict[str, str]) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---:" if c in floats else "---" for c in cols) + "|"]
    for r in df.itertuples(index=False):
        cells = []
        for c, v in zip(cols, r):
            cells.append(format(v, floats[c]) if c in floats and pd.notna(v) else ("" if pd.isna(v) else str(v)))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def camera_tables(csvs: list[Path], out: Path) -> None:
    rows = pd.concat([pd.read_csv(p) for p in csvs], ignore_index=True)
    rows = rows.drop_duplicates(["seed", "sequence", "tracker"], keep="last")
    atomic_write_text(out / "camera_motion_rows.csv", rows.to_csv(index=False))
    ok = rows[rows["error"].isna()] if "error" in rows else rows
    summary = summarize(ok.to_dict("records"))
    atomic_write_text(out / "camera_motion_summary.csv", summary.to_csv(index=False))

    # each family at its best grid point per (seed, sequence), then means over the runs
    best = ok.loc[ok.groupby(["seed", "sequence", "family"])["IDF1"].idxmax()]
    n_runs = ok.groupby(["seed", "sequence"]).ngroups
    fam = best.groupby("family").agg(runs=("IDF1", "size"), IDF1=("IDF1", "mean"), HOTA=("HOTA", "mean"),
                                     AssA=("AssA", "mean"), MOTA=("MOTA", "mean"), IDSW=("IDSW", "mean"),
                                     ms_per_frame=("ms_per_frame", "median")).reset_index()
    ours = best[best["family"] == "mttjdt/ChainingX"].set_index(["seed", "sequence"])["IDF1"]
    wins = {}
    for f, g in best.groupby("family"):
        g = g.set_index(["seed", "sequence"])["IDF1"]
        wins[f] = int((ours.reindex(g.index) > g).sum()) if f != "mttjdt/ChainingX" else None
    fam["ChainingX better on"] = [f"{wins[f]} of {n}" if wins[f] is not None else "" for f, n in
                                  zip(fam["family"], fam["runs"])]
    fam = fam.sort_values("IDF1", ascending=False)
    errors = rows[rows["error"].notna()] if "error" in rows else rows.iloc[:0]
    text = (f"Each tracker family at its best grid point per run, means over {n_runs} runs (17 sequences x scene "
            "seeds); IDF1 by py-motmetrics at IoU 0.5, HOTA/AssA/MOTA by the MOT protocol; ms/frame: median of the "
            "runs' median update times.\n\n")
    text += _md(fam.rename(columns={"ms_per_frame": "ms/frame", "IDSW": "IDSW (mean)"}),
                {"IDF1": ".4f", "HOTA": ".4f", "AssA": ".4f", "MOTA": ".4f", "IDSW (mean)": ".1f", "ms/frame": ".2f"})
    if len(errors):
        text += "\nNot scored (stopped by the time budget, or no compensation hook):\n\n"
        for tracker, g in errors.groupby("tracker"):
            text += f"- `{tracker}`: {g['error'].iloc[0]}\n"
    atomic_write_text(out / "camera_motion_per_tracker.md", text)

    per_seq = summary.groupby("sequence", sort=True).agg(
        frames=("frames", "first"), ChainingX=("mttjdt_IDF1", "mean"), oracle=("oracle_IDF1", "mean"),
        best_peer=("best_peer_IDF1", "mean"), min_gain_vs_oracle=("gain_vs_oracle", "min"),
        ChainingX_MOTA=("mttjdt_MOTA", "mean"), oracle_MOTA=("oracle_MOTA", "mean")).reset_index()
    per_seq["gain vs oracle"] = per_seq["ChainingX"] - per_seq["oracle"]
    per_seq["gain vs best peer"] = per_seq["ChainingX"] - per_seq["best_peer"]
    text = ("IDF1, mean of the scene seeds; oracle = the better true-motion BoT-SORT (boxmot's or roboflow "
            "trackers', best grid point) per run; `min gain` = the worse seed's gain over the oracle.\n\n")
    text += _md(per_seq[["sequence", "frames", "ChainingX", "oracle", "best_peer", "gain vs oracle",
                         "min_gain_vs_oracle", "gain vs best peer", "ChainingX_MOTA", "oracle_MOTA"]],
                {c: "+.4f" if "gain" in c else ".4f" for c in per_seq.columns if c not in ("sequence", "frames")})
    atomic_write_text(out / "camera_motion_per_sequence.md", text)
    print(f"runs: {len(summary)}; mean IDF1 ChainingX {summary.mttjdt_IDF1.mean():.4f}, oracle "
          f"{summary.oracle_IDF1.mean():.4f}, best peer {summary.best_peer_IDF1.mean():.4f}; gain vs oracle "
          f"{summary.gain_vs_oracle.mean():+.4f} (worse on {int((summary.gain_vs_oracle < 0).sum())}), vs best peer "
          f"{summary.gain_vs_best_peer.mean():+.4f} (worse on {int((summary.gain_vs_best_peer < 0).sum())}); "
          f"MOTA ChainingX {summary.mttjdt_MOTA.mean():.4f} vs oracle {summary.oracle_MOTA.mean():.4f}")
    print(summary[summary.gain_vs_oracle < 0].to_string())


def detection_table(csv: Path, out: Path) -> None:
    df = pd.read_csv(csv)
    ok = (df[df["error"].isna()] if "error" in df else df).copy()
    for c in ("MOTA", "IDF1", "HOTA", "AssA"):
        ok[c] = 100 * ok[c]
    ok = ok.sort_values("IDF1", ascending=False)[["tracker", "MOTA", "IDF1", "HOTA", "AssA", "IDSW", "ms_per_frame"]]
    text = ("The packaged default model's detections of the demo's held-out split (`mttjdt track`'s detection "
            "caches), VisDrone protocol over the split, percent; ChainingX = `mttjdt track`'s own results (packaged "
            "thresholds), its ms/frame the tracker time `mttjdt track` measured.\n\n")
    text += _md(ok.rename(columns={"ms_per_frame": "ms/frame"}),
                {"MOTA": ".1f", "IDF1": ".1f", "HOTA": ".1f", "AssA": ".1f", "IDSW": ".0f", "ms/frame": ".2f"})
    bad = df[df["error"].notna()] if "error" in df else df.iloc[:0]
    if len(bad):
        text += "\nNot scored:\n\n" + "".join(f"- `{r.tracker}`: {r.error}\n" for r in bad.itertuples())
    atomic_write_text(out / "detections.md", text)
    print(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--camera", nargs="*", type=Path, default=[], help="CSVs of --camera-motion --peers runs")
    ap.add_argument("--detections", type=Path, default=None, help="CSV of a --detections --peers run")
    ap.add_argument("--out", type=Path, default=Path("docs/peers"))
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    if a.camera:
        camera_tables(a.camera, a.out)
    if a.detections:
        detection_table(a.detections, a.out)


if __name__ == "__main__":
    main()

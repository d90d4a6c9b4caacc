"""The speed report of the packaged models from `scripts/speed_all.sh`'s CSVs (docs/speed.md reads it).

    python scripts/speed_report.py BENCH_DIR [--no-cards]

BENCH_DIR holds one `mttjdt bench model --csv` file per model and CPU kind, named MODEL__KIND.csv (KIND: amx,
avx2, avx2-restricted, ...). Writes BENCH_DIR/../bench_table.md (every model x kind x engine: ms per stage, fps,
the card's held-out MOTA / IDF1), BENCH_DIR/../speed_accuracy.png (fps against demo-val MOTA, every packaged model
x engine, both CPU kinds, the issue's targets drawn), and, unless --no-cards, each card's ``speed`` field (what
`mttjdt models` lists): per kind the engine `mttjdt track` takes by itself and the fastest one measured.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: How each kind was measured (the AVX2 rows of an AMX machine are kernel-restricted, not an AMD).
KIND_NOTES = {
    "amx": "Intel Xeon (Sapphire Rapids, AMX), 2 cores",
    "avx2-restricted": "the same Intel with torch's kernels restricted to AVX2 (ATEN_CPU_CAPABILITY=avx2 "
                       "ONEDNN_MAX_CPU_ISA=AVX2); an AVX2-only AMD measured ~1.25x slower in torch fp32",
    "avx2": "an AVX2-only machine, 2 cores",
}
#: The engine `mttjdt track` runs by itself on each kind (mttjdt.precision: bf16 where native, else fp32; NHWC).
AUTO_ENGINE = {"amx": "torch-bf16", "avx2-restricted": "torch-cl", "avx2": "torch-cl"}
SPLIT = "demo_val_seed0"


def read_bench(bench_dir: Path):
    import pandas as pd

    frames = []
    for f in sorted(bench_dir.glob("*__*.csv")):
        model, kind = f.stem.split("__", 1)
        df = pd.read_csv(f)
        df = df[(df["pipeline"] == "cache") & (df["processes"] > 0)]
        frames.append(df.assign(model=model, kind=kind))
    if not frames:
        raise SystemExit(f"no MODEL__KIND.csv files in {bench_dir}")
    return pd.concat(frames, ignore_index=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bench_dir", type=Path)
    ap.add_argument("--no-cards", action="store_true", help="do not write the cards' speed field")
    args = ap.parse_args()

    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mttjdt.fileio import atomic_write_text
    from mttjdt.model.zoo import list_models

    df = read_bench(args.bench_dir)
    cards = {c["name"]: c for c in list_models()}
    score = {n: (c.get("scores") or {}).get(SPLIT, {}) for n, c in cards.items()}
    out_dir = args.bench_dir.parent

    lines = ["| model | CPU kind | engine | backbone ms | head ms | decode ms | tracker ms | end to end ms | fps | "
             "GFLOP | demo val MOTA / IDF1 |", "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for (model, kind), g in df.groupby(["model", "kind"], sort=False):
        s = score.get(model, {})
        acc = f"{100 * s['MOTA']:.1f} / {100 * s['IDF1']:.1f}" if "MOTA" in s else "-"
        for r in g.sort_values("e2e_ms").itertuples():
            auto = " (auto)" if AUTO_ENGINE.get(kind) == r.engine else ""
            lines.append(f"| {model} | {kind} | {r.engine}{auto} | {r.backbone_ms:.1f} | {r.head_ms:.1f} | "
                         f"{r.decode_ms:.1f} | {r.tracker_ms:.1f} | {r.e2e_ms:.1f} | **{r.fps:.1f}** | "
                         f"{r.gflops_per_frame:.1f} | {acc} |")
    notes = "\n".join(f"- **{k}**: {v}" for k, v in KIND_NOTES.items() if k in set(df["kind"]))
    atomic_write_text(out_dir / "bench_table.md",
                      "Every packaged model, 960x540 frames of the demo's held-out split, 2 threads, end to end "
                      "(`mttjdt bench model`, medians of 3 processes x 8 frames; made by `scripts/speed_all.sh`):\n\n"
                      + "\n".join(lines) + "\n\n" + notes + "\n")

    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    markers = {"amx": "o", "avx2-restricted": "s", "avx2": "D"}
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (model, g) in enumerate(df.groupby("model", sort=False)):
        s = score.get(model, {})
        if "MOTA" not in s:
            continue
        # the points of one model share a MOTA: the most accurate model's labels go above its points, the others'
        # below, slanted, at two alternating distances, so that neighbours a few percent apart in fps do not print
        # over each other (nor over the other model's row)
        up = s["MOTA"] >= max((score.get(m, {}).get("MOTA", -1.0) for m in df["model"].unique()))
        for j, r in enumerate(g.sort_values("fps").itertuples()):
            ax.scatter(r.fps, 100 * s["MOTA"], marker=markers.get(r.kind, "^"), color=colors[i % len(colors)],
                       s=46, edgecolor="k", linewidth=0.5)
            dist = 5 if j % 2 == 0 else 22
            ax.annotate(f"{r.engine}", (r.fps, 100 * s["MOTA"]), fontsize=6.5, xytext=(1, dist if up else -dist),
                        textcoords="offset points", rotation=30 if up else -30, ha="left",
                        va="bottom" if up else "top", rotation_mode="anchor",
                        arrowprops=dict(arrowstyle="-", lw=0.4, color="grey") if dist > 5 else None)
        ax.scatter([], [], color=colors[i % len(colors)], label=model)
    for k, m in markers.items():
        if k in set(df["kind"]):
            ax.scatter([], [], marker=m, color="grey", label=k)
    moti = [100 * score[m]["MOTA"] for m in df["model"].unique() if "MOTA" in score.get(m, {})]
    ax.set_xscale("log")
    ax.set_xlim(min(2.5, df["fps"].min() * 0.8), max(40.0, df["fps"].max() * 1.25))
    ax.set_ylim(min(moti + [40.0]) - 3.0, max(moti + [40.0]) + 2.0)
    ax.set_xticks([3, 5, 10, 15, 20, 30])
    ax.get_xaxis().set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.get_xaxis().set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.axvline(15, color="grey", ls="--", lw=0.8)
    ax.axvline(30, color="grey", ls=":", lw=0.8)
    ax.axhline(40, color="grey", ls="-.", lw=0.8)
    y0 = ax.get_ylim()[0]
    ax.text(15.3, y0 + 0.4, "15 fps: AVX2 target", fontsize=7, color="grey")
    ax.text(30.5, y0 + 0.4, "30 fps: AMX target", fontsize=7, color="grey")
    ax.text(ax.get_xlim()[1] * 0.97, 40.15, "MOTA 40: the fast model's floor", fontsize=7, color="grey", ha="right")
    ax.set_xlabel("frames per second, 960x540, 2 threads, end to end (log)")
    ax.set_ylabel("demo val MOTA (%)")
    ax.set_title("Packaged models: speed against accuracy, both CPU kinds")
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out_dir / "speed_accuracy.png", dpi=130)
    print(f"wrote {out_dir / 'bench_table.md'} and {out_dir / 'speed_accuracy.png'}")

    if not args.no_cards:
        weights_dir = ROOT / "mttjdt" / "model" / "weights"
        for model, g in df.groupby("model", sort=False):
            card_path = weights_dir / f"{model}.json"
            if not card_path.is_file():
                continue
            card = json.loads(card_path.read_text())
            kinds = {}
            for kind, gk in g.groupby("kind", sort=False):
                best = gk.sort_values("e2e_ms").iloc[0]
                auto = gk[gk["engine"] == AUTO_ENGINE.get(kind, "")]
                kinds[kind] = {
                    "auto_engine": AUTO_ENGINE.get(kind),
                    "auto_fps": round(float(auto["fps"].iloc[0]), 2) if len(auto) else None,
                    "fastest_engine": str(best["engine"]), "fastest_fps": round(float(best["fps"]), 2),
                    "how": KIND_NOTES.get(kind, kind),
                }
            card["speed"] = {"frame": "960x540", "threads": 2, "end_to_end": True,
                             "command": "scripts/speed_all.sh data/demo/val (mttjdt bench model --weights NAME --data "
                                        "data/demo/val --sizes 960x540 --threads 2 --no-recompute)",
                             "kinds": kinds}
            atomic_write_text(card_path, json.dumps(card, indent=2, default=float) + "\n")
            print(f"card {card_path.name}: speed " + ", ".join(f"{k} {v['auto_fps']} fps" for k, v in kinds.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Inference-only design points of the packaged models: what a cheaper frame costs in accuracy (docs/speed.md).

    python scripts/speed_design.py --val data/demo/val --calib data/tune16 --out runs/speed_design
        [--models NAME,...] [--scales 1.0,1.1,1.2] [--int8-bits 7,8]

For each packaged model and each input scale: track the held-out split (`mttjdt track`, torch, the engine chosen by
itself, the packaged per-class thresholds), score it (`mttjdt eval`, VisDrone protocol), and time it end to end at
960x540 on 2 threads (`mttjdt bench model`) in the engine this CPU runs by itself and, on an AMX / AVX-512 Intel,
restricted to AVX2 (torch fp32 NHWC). For each model at its own scale and each int8 weight range: export static
int8 graphs (calibrated on --calib), track and score them with ONNX Runtime (7-bit weights compute exactly on an
AVX2-only CPU, so their accuracy here is theirs there). Every step is skipped when its output exists (resumable).
Writes OUT/design.csv and OUT/design.md.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
MTTJDT = os.environ.get("MTTJDT", str(ROOT / ".venv" / "bin" / "mttjdt"))
AVX2 = {"ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2"}


def sh(args: list[str], env: dict | None = None) -> None:
    print("+", " ".join(args), flush=True)
    subprocess.run(args, check=True, env={**os.environ, **(env or {})})


def scored(val: Path, pred: Path, track_args: list[str]) -> dict:
    out = pred / "eval.json"
    if not out.is_file():
        sh([MTTJDT, "track", "--data", str(val), "--out", str(pred), "--threads", "2", "--no-progress", *track_args])
        sh([MTTJDT, "eval", "--gt", str(val), "--pred", str(pred), "--json", str(out)])
    return json.loads(out.read_text())["OVERALL"]


def timed(weights: str, val: Path, csv: Path, engines: str, scale: float | None, env: dict | None = None) -> list[dict]:
    import pandas as pd

    if not csv.is_file():
        args = [MTTJDT, "bench", "model", "--weights", weights, "--data", str(val), "--sizes", "960x540",
                "--threads", "2", "--no-recompute", "--engines", engines, "--csv", str(csv)]
        if scale is not None:
            args += ["--input-scale", str(scale)]
        sh(args, env)
    return pd.read_csv(csv).to_dict("records")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--val", type=Path, required=True)
    ap.add_argument("--calib", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--models", default=None, help="packaged model names (default: all)")
    ap.add_argument("--scales", default="1.0,1.1,1.2")
    ap.add_argument("--int8-bits", default="7,8")
    ap.add_argument("--int8-models", default=None, help="models to export int8 graphs of (default: all)")
    args = ap.parse_args()

    import pandas as pd

    from mttjdt.fileio import atomic_write_text
    from mttjdt.model.zoo import list_models
    from mttjdt.precision import detect_capabilities

    caps = detect_capabilities()
    kind = caps.kind.replace(" ", "").replace("-", "").lower()
    cards = {c["name"]: c for c in list_models()}
    names = args.models.split(",") if args.models else list(cards)
    rows = []
    for name in names:
        own = float(cards[name]["model_config"]["input_scale"])
        for s in sorted({float(x) for x in args.scales.split(",")} | {own}):
            d = args.out / name / f"scale{s:g}"
            d.mkdir(parents=True, exist_ok=True)
            acc = scored(args.val, d / "track", ["--weights", name, "--set", f"model.input_scale={s}"])
            variant = f"input scale {s:g}" + (" (own)" if s == own else "")
            runs = [(kind, timed(name, args.val, d / f"bench_{kind}.csv", "auto", s))]
            if kind != "avx2":
                runs.append(("avx2-restricted", timed(name, args.val, d / "bench_avx2-restricted.csv", "torch-cl", s, AVX2)))
            for run_kind, bench_rows in runs:
                rows += [{"model": name, "variant": variant, "kind": run_kind, "engine": r["engine"], "fps": r["fps"],
                          "e2e_ms": r["e2e_ms"], "gflop": r["gflops_per_frame"], "MOTA": acc["MOTA"],
                          "IDF1": acc["IDF1"], "HOTA": acc.get("HOTA")} for r in bench_rows]
        int8_models = args.int8_models.split(",") if args.int8_models else names
        for bits in [int(b) for b in args.int8_bits.split(",") if b] if name in int8_models else []:
            d = args.out / name / f"int8_w{bits}"
            if not (d / "onnx" / "model.json").is_file():
                sh([MTTJDT, "export", "--weights", name, "--out", str(d / "onnx"), "--int8", "--calib-data",
                    str(args.calib), "--weight-bits", str(bits)])
            acc = scored(args.val, d / "track", ["--engine", "onnx", "--model", str(d / "onnx"), "--precision", "int8"])
            rows.append({"model": name, "variant": f"ONNX Runtime int8, {bits}-bit weights", "kind": kind,
                         "engine": "onnx-int8", "fps": float("nan"), "e2e_ms": float("nan"), "gflop": float("nan"),
                         "MOTA": acc["MOTA"], "IDF1": acc["IDF1"], "HOTA": acc.get("HOTA")})
    df = pd.DataFrame(rows)
    atomic_write_text(args.out / "design.csv", df.to_csv(index=False))
    lines = ["| model | variant | CPU kind | engine | GFLOP | end to end ms | fps | MOTA | IDF1 |", "|---|---|---|---|---:|---:|---:|---:|---:|"]
    for r in df.itertuples():
        fps = "" if r.fps != r.fps else f"{r.fps:.1f}"
        ms = "" if r.e2e_ms != r.e2e_ms else f"{r.e2e_ms:.1f}"
        gf = "" if r.gflop != r.gflop else f"{r.gflop:.1f}"
        lines.append(f"| {r.model} | {r.variant} | {r.kind} | {r.engine} | {gf} | {ms} | {fps} | {100 * r.MOTA:.1f} | "
                     f"{100 * r.IDF1:.1f} |")
    atomic_write_text(args.out / "design.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""How fast could a narrower network be? Network time of a ladder of architectures cut from the fast packaged model
(issue 23): each config is pruned from ``mttjdt-synth-w16-fast-v1`` (``mttjdt.model.prune``; untrained, so its
accuracy is not measured here: only its exact speed), timed by ``mttjdt bench model`` (960x540, 2 threads, one
process per config, the feature cache on) at each input scale, on this CPU kind; ``--avx2`` restricts torch's
kernels to AVX2 (``ATEN_CPU_CAPABILITY=avx2 ONEDNN_MAX_CPU_ISA=AVX2``: the AVX2-only kind, here on an Intel).

    python scripts/speed_ladder.py --out docs/speed/design/ladder.csv [--avx2] [--scales 1.3,1.2,1.1]

The end-to-end estimate adds, to the candidate's backbone + head, the rest of the fast model's measured frame
(preprocessing, decode, soft-NMS, tracker: an untrained network's decode sees hundreds of garbage boxes, so its
own decode time means nothing): 3.5 ms (AMX bf16) and 4.8 ms (AVX2 fp32 NHWC) from docs/speed/bench_table.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
#: name -> ModelConfig changes from the fast model (w16, FPN/head 48 channels, 2 convs per tower).
LADDER = {
    "fast w16 f48 h2": {},
    "w16 f32 h2": {"fpn_channels": 32},
    "w16 f48 h1": {"head_convs": 1},
    "w16 f32 h1": {"fpn_channels": 32, "head_convs": 1},
    "w16 f24 h1": {"fpn_channels": 24, "head_convs": 1},
    "w12 f32 h1": {"backbone_width": 12, "fpn_channels": 32, "head_convs": 1},
}
#: The rest of the fast model's frame (ms): e2e - backbone - head, docs/speed/bench_table.md.
REST_MS = {"torch-bf16": 3.5, "torch-cl": 4.8}


def make_checkpoints(folder: Path) -> dict[str, Path]:
    from mttjdt.model.checkpoint import load_checkpoint
    from mttjdt.model.checkpoint_file import save_checkpoint
    from mttjdt.model.prune import prune_to

    teacher, cfg, _ = load_checkpoint("mttjdt-synth-w16-fast-v1")
    out = {}
    for name, change in LADDER.items():
        c = dataclasses.replace(cfg, **change)
        out[name] = folder / (name.replace(" ", "_") + ".pt")
        save_checkpoint(out[name], prune_to(teacher, c), c, {"note": "speed study only: pruned, not trained"})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--avx2", action="store_true", help="restrict torch's kernels to AVX2 (the other CPU kind)")
    ap.add_argument("--scales", default="1.3,1.2,1.1")
    ap.add_argument("--repeats", type=int, default=2)
    a = ap.parse_args()
    engine = "torch-cl" if a.avx2 else "torch-bf16"
    env = dict(os.environ)
    if a.avx2:
        env.update(ATEN_CPU_CAPABILITY="avx2", ONEDNN_MAX_CPU_ISA="AVX2")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        ckpts = make_checkpoints(Path(tmp))
        for name, path in ckpts.items():
            for s in a.scales.split(","):
                csv = Path(tmp) / "row.csv"
                cmd = [sys.executable, "-m", "mttjdt", "bench", "model", "--weights", str(path), "--sizes", "960x540",
                       "--engines", engine, "--threads", "2", "--repeats", str(a.repeats), "--frames", "8",
                       "--no-recompute", "--input-scale", s, "--csv", str(csv)]
                subprocess.run(cmd, check=True, env=env, cwd=ROOT, stdout=subprocess.DEVNULL)
                r = pd.read_csv(csv).iloc[0]
                net = float(r["backbone_ms"] + r["head_ms"])
                rows.append({"config": name, "input_scale": float(s), "kind": "AVX2 restricted" if a.avx2 else "AMX",
                             "engine": engine, "gflop": float(r["gflops_per_frame"]),
                             "backbone_ms": float(r["backbone_ms"]), "head_ms": float(r["head_ms"]),
                             "e2e_estimate_ms": net + REST_MS[engine], "fps_estimate": 1e3 / (net + REST_MS[engine]),
                             "load_avg_1m": float(r["load_avg_1m"])})
                print(rows[-1], flush=True)
    df = pd.DataFrame(rows)
    if a.out.exists():
        old = pd.read_csv(a.out)
        df = pd.concat([old[old["kind"] != df["kind"].iloc[0]], df], ignore_index=True)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(a.out, index=False)
    print(df.to_string())


if __name__ == "__main__":
    main()

"""The learning curve (README): held-out MOTA, IDF1 and mAP50 against training compute.

    python scripts/learning_curve.py OUT.png SCORES.json [SCORES.json ...]

Each SCORES.json is written by scripts/study_eval.py; a file may be given as SCORES.json:OFFSET to add OFFSET
steps of earlier training (a run continued from another model's weights, e.g. 4334 for a continuation of
mttjdt-synth-w32-v1). Compute is given in demo-equivalent CPU minutes: the demo's 2-core machine runs 1,840 steps
of the cpu config in 10 minutes (README), so minutes = steps / 184. Prints the points as a markdown table too.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

STEPS_PER_CPU_MINUTE = 184.0


def main(out: Path, files: list[Path]) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = []
    for spec in files:
        path, _, offset = str(spec).partition(":")
        f = Path(path)
        s = json.loads(f.read_text())
        t = s["tracking_with_thresholds"]
        steps = s["step"] + int(offset or 0)
        pts.append((steps / STEPS_PER_CPU_MINUTE, steps, 100 * t["MOTA"], 100 * t["IDF1"],
                    s["detection"]["ap50"], str(f.parent)))
    pts.sort()
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    x = [p[0] for p in pts]
    ax[0].plot(x, [p[2] for p in pts], "o-", label="MOTA")
    ax[0].plot(x, [p[3] for p in pts], "s-", label="IDF1")
    ax[0].set_ylabel("% (held-out, visdrone protocol, 10 classes)")
    ax[1].plot(x, [p[4] for p in pts], "o-", color="tab:green", label="mAP50")
    ax[1].set_ylabel("mAP50 (10 classes)")
    for a in ax:
        a.set_xlabel("training compute (CPU minutes on 2 cores, demo-equivalent)")
        a.grid(alpha=0.3)
        a.legend()
    scale = {json.loads(Path(str(p).partition(":")[0]).read_text()).get("input_scale", 1.0) for p in files}
    fig.suptitle("Learning curve of the packaged models' training (EMA weights, per-class thresholds, input scale "
                 + "/".join(f"{v:g}" for v in sorted(scale)) + ")")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print("| CPU minutes | steps | MOTA | IDF1 | mAP50 | source |\n|---|---|---|---|---|---|")
    for p in pts:
        print(f"| {p[0]:.0f} | {p[1]:,} | {p[2]:.1f}% | {p[3]:.1f}% | {p[4]:.3f} | {p[5]} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(Path(sys.argv[1]), [Path(a) for a in sys.argv[2:]]))

"""The points of the packaged models' learning curves, one CSV row per model x held-out split
(docs/learning_curve/points.csv, read by the ``learning_curve`` report block).

    python scripts/curve_points.py OUT.csv MACHINE LINE:STAGE:MODEL:TOTAL_STEPS:TRAIN_SEED:PARENT_SEED:EVAL_DIR [...]

MACHINE says where the evaluations ran and in which precision (study_eval.py runs torch with precision auto:
``"AVX2, torch fp32"``); it goes into every row.

    python scripts/curve_points.py steps OUT.csv LINE=SOURCE[,SOURCE...]=MACHINE [...]

writes docs/learning_curve/steps.csv: the median seconds a training step of LINE takes. A SOURCE is a run's
``log.jsonl`` (its logged ``step_s`` after the first 100 steps; threads from the ``config.json`` beside it) or a study's
``costs.csv`` (``wall_s / steps`` of its timed AVX2 trainings; threads from its rows).

EVAL_DIR holds one folder per held-out split (``demo_val``, ``eval3000``), each written by scripts/study_eval.py
(``scores.json``: tracked with the current tracker preset, per-class thresholds chosen on tune16 with the F1
objective). STAGE numbers the line's stages (0, 1, ...; the runs of one stage with different seeds share it).
TOTAL_STEPS counts every stage of the model's line (a continuation adds its parent's steps; the fast
line counts from the pruning);
TRAIN_SEED is the seed of the model's last stage (rows of the same LINE and STAGE with different seeds are the seed
spread of that stage); PARENT_SEED the TRAIN_SEED of the previous stage's run this one continued (``-`` for a line's
first stage).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SPLITS = ("demo_val", "eval3000")
COLUMNS = ("line", "stage", "model", "total_steps", "train_seed", "parent_seed", "split", "input_scale", "MOTA", "IDF1", "HOTA", "FP", "FN",
           "IDSW", "mAP50", "machine")


def rows_of(spec: str, machine: str) -> list[dict]:
    try:
        line, stage, model, steps, seed, parent, folder = spec.split(":", 6)
        stage_i, steps_i, seed_i = int(stage), int(steps), int(seed)
        parent_i = None if parent == "-" else int(parent)
    except ValueError:
        raise SystemExit(f"expected LINE:STAGE:MODEL:TOTAL_STEPS:TRAIN_SEED:PARENT_SEED:EVAL_DIR, got {spec!r}") from None
    rows = []
    for split in SPLITS:
        path = Path(folder) / split / "scores.json"
        if not path.is_file():
            raise SystemExit(f"{path}: no scores.json (run scripts/study_eval.py)")
        s = json.loads(path.read_text())
        t = s["tracking_with_thresholds"]
        rows.append({"line": line, "stage": stage_i, "model": model, "total_steps": steps_i, "train_seed": seed_i,
                     "parent_seed": parent_i, "split": split,
                     "input_scale": s["input_scale"], "MOTA": t["MOTA"], "IDF1": t["IDF1"], "HOTA": t["HOTA"],
                     "FP": int(t["FP"]), "FN": int(t["FN"]), "IDSW": int(t["IDSW"]),
                     "mAP50": s["detection"]["ap50"], "machine": machine})
    return rows


WARMUP_STEPS = 100  # the first logged steps of a run include start-up and the warm-up's cache misses


def step_row(spec: str) -> dict:
    import pandas as pd

    try:
        line, sources, machine = spec.split("=", 2)
    except ValueError:
        raise SystemExit(f"expected LINE=SOURCE[,SOURCE...]=MACHINE, got {spec!r}") from None
    times, threads = [], set()
    for src in sources.split(","):
        path = Path(src)
        if path.name == "costs.csv":
            c = pd.read_csv(path)
            t = c[(c["stage"] == "train") & c["wall_s"].notna() & (c["cpu_kind"] == "AVX2")]
            times += list(t["wall_s"] / t["steps"])
            threads |= set(int(v) for v in t["threads"])
        else:
            logs = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
            times += [r["step_s"] for r in logs if "step_s" in r and r.get("step", 0) > WARMUP_STEPS]
            threads.add(int(json.loads((path.parent / "config.json").read_text())["num_threads"]))
    if not times or len(threads) != 1:
        raise SystemExit(f"{spec}: expected timed steps at one thread count, got {len(times)} at {sorted(threads)}")
    return {"line": line, "threads": threads.pop(), "step_s": float(pd.Series(times).median()), "machine": machine,
            "source": ", ".join(str(Path(s)) for s in sources.split(","))}


def main_steps(out: Path, specs: list[str]) -> int:
    import pandas as pd

    from mttjdt.fileio import atomic_write_text

    table = pd.DataFrame([step_row(s) for s in specs])
    atomic_write_text(out, table.to_csv(index=False, float_format="%.4g"))
    print(table.to_string(index=False))
    return 0


def main(out: Path, machine: str, specs: list[str]) -> int:
    import pandas as pd

    from mttjdt.fileio import atomic_write_text

    rows = [r for spec in specs for r in rows_of(spec, machine)]
    if not rows:
        raise SystemExit("give at least one LINE:STAGE:MODEL:TOTAL_STEPS:TRAIN_SEED:PARENT_SEED:EVAL_DIR")
    table = pd.DataFrame(rows, columns=list(COLUMNS)).sort_values(["line", "stage", "train_seed", "split"])
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, table.to_csv(index=False, float_format="%.6g"))
    print(table.to_string(index=False))
    return 0


if __name__ == "__main__":
    if len(sys.argv) < 4:
        raise SystemExit(__doc__)
    if sys.argv[1] == "steps":
        raise SystemExit(main_steps(Path(sys.argv[2]), sys.argv[3:]))
    raise SystemExit(main(Path(sys.argv[1]), sys.argv[2], sys.argv[3:]))

#!/usr/bin/env python
"""The demo's fine-tune recipe measured against the packaged model it starts from (issue 36: "the demo's
fine-tuning must not make the model worse").

    python scripts/finetune_recipe.py --out runs/ft --lr 3e-5 5e-4 --train-seed 0 1 --train-seconds 400 \\
        --csv docs/finetune/runs.csv

Each run is ``mttjdt demo`` (``run_demo``) on the same benchmark (seed 0: the demo's own splits) with one fine-tune
peak learning rate, one training seed and one source of the fine-tuned model's per-class thresholds
(``--thresholds``), a fixed training budget (``--train-seconds``; the demo's own budget depends on the machine's
tracking speed), always reporting the fine-tuned model (no choice on the tune split, so the
recipe itself is measured), no recording. Every run shares OUT/data (synthesized once) and the packaged model's
tracking of the held-out split (tracked once: same weights, thresholds and engine). Writes one CSV row per run:
learning rate, training seed, optimizer steps, training seconds, and on the demo's held-out split MOTA / IDF1 /
HOTA of the fine-tuned and of the packaged model (fractions). A run already in the CSV is kept (a rerun resumes).

``--lr 0`` is the control without fine-tuning: the packaged weights themselves as the run's model (0 steps), so
that ``--thresholds tune`` measures what choosing the per-class thresholds again on the tune split does alone.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

COLUMNS = ["lr", "train_seed", "thresholds", "steps", "train_s", "precision", "mota_ft", "idf1_ft", "hota_ft",
           "mota_packaged", "idf1_packaged", "hota_packaged"]


def _steps(run_dir: Path) -> tuple[int, float]:
    """Optimizer steps and seconds of the run's fine-tune (its checkpoint's own record, so a run that reused a
    trained model reports that training's)."""
    from mttjdt.model import load_checkpoint

    extra = load_checkpoint(run_dir / "train" / "model.pt")[2]
    return int(extra["step"]), float(extra["elapsed_s"])


def _place_packaged(path: Path) -> None:
    """The packaged default model's weights as a finished run's model.pt, without its per-class thresholds (the
    demo then takes them from where ``--thresholds`` says)."""
    from mttjdt.model import load_checkpoint, save_checkpoint
    from mttjdt.model.zoo import default_model_name

    if path.is_file():
        return
    model, model_cfg, extra = load_checkpoint(default_model_name())
    path.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(path, model, model_cfg, {k: v for k, v in extra.items() if k != "postprocess"})


def main(argv=None) -> int:
    from mttjdt.fileio import atomic_write_text
    from mttjdt.studies.demo import DemoConfig, run_demo

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="folder of the runs (OUT/data is shared)")
    ap.add_argument("--lr", type=float, nargs="+", required=True,
                    help="fine-tune peak learning rates (0: no fine-tuning, the packaged weights as they are)")
    ap.add_argument("--train-seed", type=int, nargs="+", default=[0], help="training seeds (default 0)")
    ap.add_argument("--train-seconds", type=float, default=400.0, help="fine-tune budget of every run (default 400)")
    ap.add_argument("--precision", default="auto", choices=("auto", "fp32", "bf16"))
    ap.add_argument("--thresholds", default="packaged", choices=("packaged", "tune"),
                    help="the fine-tuned model's per-class thresholds (DemoConfig.fine_tune_thresholds; default "
                         "packaged)")
    ap.add_argument("--csv", type=Path, required=True, help="one row per run (a rerun keeps the rows it finds)")
    args = ap.parse_args(argv)

    rows = pd.read_csv(args.csv).to_dict("records") if args.csv.is_file() else []
    done = {(float(r["lr"]), int(r["train_seed"]), r["thresholds"]) for r in rows}
    # the packaged model's tracking of the held-out split, from an earlier run if there is one (the same for all)
    shared_packaged = next((m.parent for m in sorted(args.out.glob("*/results_packaged/manifest.json"))), None)
    for lr in args.lr:
        for seed in args.train_seed:
            if (lr, seed, args.thresholds) in done:
                continue
            run = args.out / f"lr{lr:g}_seed{seed}_thr-{args.thresholds}"
            run.mkdir(parents=True, exist_ok=True)
            data = run / "data"
            if not data.exists():
                (args.out / "data").mkdir(parents=True, exist_ok=True)
                data.symlink_to((args.out / "data").resolve(), target_is_directory=True)
            packaged = run / "results_packaged"
            if shared_packaged is not None and not packaged.exists():
                packaged.symlink_to(shared_packaged.resolve(), target_is_directory=True)
            if lr == 0:
                _place_packaged(run / "train" / "model.pt")
            cfg = DemoConfig(train_seed=seed, finetune_lr=lr or 1e-9, train_seconds=args.train_seconds, total_seconds=0,
                             keep_better_on_tune=False, record=False, precision=args.precision,
                             fine_tune_thresholds=args.thresholds)
            s = run_demo(run, cfg, progress=False, log=lambda m: print(m, file=sys.stderr, flush=True))
            shared_packaged = shared_packaged or packaged
            o, p = s["overall"], s["packaged"]["overall"]
            rows.append({"lr": lr, "train_seed": seed, "thresholds": args.thresholds,
                         **dict(zip(("steps", "train_s"), _steps(run) if lr else (0, 0.0))),
                         "precision": s["engine"]["precision"],
                         "mota_ft": o["MOTA"], "idf1_ft": o["IDF1"], "hota_ft": o["HOTA"],
                         "mota_packaged": p["MOTA"], "idf1_packaged": p["IDF1"], "hota_packaged": p["HOTA"]})
            args.csv.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(args.csv, pd.DataFrame(rows, columns=COLUMNS).to_csv(index=False))
            print(f"lr {lr:g} seed {seed}: MOTA {100 * o['MOTA']:.1f} (packaged {100 * p['MOTA']:.1f}), "
                  f"IDF1 {100 * o['IDF1']:.1f} ({100 * p['IDF1']:.1f})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

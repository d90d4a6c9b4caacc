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

``--confirm-data SPLIT --confirm-csv FILE`` tracks each run's model (done now or before) and the packaged model
once on another held-out split as well (``mttjdt track`` with the same precision, then the demo's protocol), one
row per run in FILE with the same columns: the recipe is compared on the demo's split and confirmed on this one.

``--lr 0`` is the control without fine-tuning: the packaged weights themselves as the run's model (0 steps), so
that ``--thresholds tune`` measures what choosing the per-class thresholds again on the tune split does alone.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd

COLUMNS = ["lr", "train_seed", "thresholds", "freeze", "mix", "steps", "train_s", "precision", "mota_ft", "idf1_ft",
           "hota_ft", "mota_packaged", "idf1_packaged", "hota_packaged"]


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


def _read_rows(path: Path) -> list[dict]:
    """The rows of a runs CSV, with the columns added since (``freeze`` none, ``mix`` 1) filled in."""
    if not path.is_file():
        return []
    table = pd.read_csv(path)
    if "freeze" not in table:  # rows written before --freeze existed trained everything
        table.insert(COLUMNS.index("freeze"), "freeze", "none")
    if "mix" not in table:  # nor were they interpolated
        table.insert(COLUMNS.index("mix"), "mix", 1.0)
    return table.reindex(columns=COLUMNS).to_dict("records")


def _key(row: dict) -> tuple:
    return float(row["lr"]), int(row["train_seed"]), row["thresholds"], row["freeze"], float(row["mix"])


def _track_and_score(weights: str, data: Path, res: Path, precision: str) -> dict:
    """``mttjdt track`` (a rerun skips finished sequences), then the demo's protocol (VisDrone rules, all
    classes): the OVERALL scores."""
    from mttjdt.eval import evaluate

    cli = str(Path(sys.executable).with_name("mttjdt"))
    subprocess.run([cli, "track", "--data", str(data), "--out", str(res), "--weights", weights, "--precision",
                    precision, "--no-progress"], check=True)
    return evaluate(data, res, protocol="visdrone", classes="all").overall


def _confirm(args, runs: list[tuple[dict, Path]]) -> None:
    """Each run's model and the packaged one on ``args.confirm_data``, rows appended to ``args.confirm_csv``."""
    from mttjdt.fileio import atomic_write_text
    from mttjdt.model.zoo import default_model_name

    rows = _read_rows(args.confirm_csv)
    done = {_key(r) for r in rows}
    split = args.confirm_data.resolve()
    packaged = None
    for row, run in runs:
        if _key(row) in done:
            continue
        if packaged is None:
            packaged = _track_and_score(default_model_name(), split, args.out / f"confirm_{split.name}_packaged",
                                        args.precision)
        o = _track_and_score(str(run / "train" / "model.pt"), split, run / f"confirm_{split.name}",
                             args.precision)
        rows.append({**row, "mota_ft": o["MOTA"], "idf1_ft": o["IDF1"], "hota_ft": o["HOTA"],
                     "mota_packaged": packaged["MOTA"], "idf1_packaged": packaged["IDF1"],
                     "hota_packaged": packaged["HOTA"]})
        args.confirm_csv.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.confirm_csv, pd.DataFrame(rows, columns=COLUMNS).to_csv(index=False))
        print(f"{split.name}: lr {row['lr']:g} seed {row['train_seed']} freeze {row['freeze']} mix "
              f"{row['mix']:g}: MOTA {100 * o['MOTA']:.1f} (packaged {100 * packaged['MOTA']:.1f}), IDF1 "
              f"{100 * o['IDF1']:.1f} ({100 * packaged['IDF1']:.1f})", flush=True)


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
    ap.add_argument("--freeze", default="none", choices=("none", "batchnorm", "backbone"),
                    help="what the fine-tune leaves fixed (DemoConfig.finetune_freeze; default none)")
    ap.add_argument("--mix", type=float, default=1.0,
                    help="share of the fine-tuned weights, the rest the packaged model's (DemoConfig.finetune_mix; "
                         "default 1). Below 1 a run reuses the weights of the run with the same lr, seed, "
                         "thresholds and freeze at mix 1 where it exists, so that the rows pair")
    ap.add_argument("--csv", type=Path, required=True, help="one row per run (a rerun keeps the rows it finds)")
    ap.add_argument("--confirm-data", type=Path, default=None,
                    help="another held-out split to track every run's model and the packaged one on")
    ap.add_argument("--confirm-csv", type=Path, default=None, help="its rows (needed with --confirm-data)")
    args = ap.parse_args(argv)
    if (args.confirm_data is None) != (args.confirm_csv is None):
        ap.error("--confirm-data and --confirm-csv go together")

    rows = _read_rows(args.csv)
    by_key = {_key(r): r for r in rows}
    asked: list[tuple[dict, Path]] = []  # (row, run folder) of every run asked for, for --confirm-data
    # the packaged model's tracking of the held-out split, from an earlier run if there is one (the same for all)
    shared_packaged = next((m.parent for m in sorted(args.out.glob("*/results_packaged/manifest.json"))), None)
    for lr in args.lr:
        for seed in args.train_seed:
            freeze_tag = "" if args.freeze == "none" else f"_freeze-{args.freeze}"
            trained = args.out / f"lr{lr:g}_seed{seed}_thr-{args.thresholds}{freeze_tag}"
            run = trained if args.mix == 1 else trained.with_name(f"{trained.name}_mix{args.mix:g}")
            key = (lr, seed, args.thresholds, args.freeze, args.mix)
            if key in by_key:
                asked.append((by_key[key], run))
                continue
            run.mkdir(parents=True, exist_ok=True)
            if run != trained and (trained / "train" / "model.pt").is_file() and not (run / "train").exists():
                (run / "train").mkdir(parents=True)  # a copy: the demo interpolates it in place
                shutil.copyfile(trained / "train" / "model.pt", run / "train" / "model.pt")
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
                             fine_tune_thresholds=args.thresholds, finetune_freeze=args.freeze, finetune_mix=args.mix)
            s = run_demo(run, cfg, progress=False, log=lambda m: print(m, file=sys.stderr, flush=True))
            shared_packaged = shared_packaged or packaged
            o, p = s["overall"], s["packaged"]["overall"]
            rows.append({"lr": lr, "train_seed": seed, "thresholds": args.thresholds, "freeze": args.freeze,
                         "mix": args.mix,
                         **dict(zip(("steps", "train_s"), _steps(run) if lr else (0, 0.0))),
                         "precision": s["engine"]["precision"],
                         "mota_ft": o["MOTA"], "idf1_ft": o["IDF1"], "hota_ft": o["HOTA"],
                         "mota_packaged": p["MOTA"], "idf1_packaged": p["IDF1"], "hota_packaged": p["HOTA"]})
            args.csv.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(args.csv, pd.DataFrame(rows, columns=COLUMNS).to_csv(index=False))
            asked.append((rows[-1], run))
            print(f"lr {lr:g} seed {seed} freeze {args.freeze} mix {args.mix:g}: MOTA {100 * o['MOTA']:.1f} "
                  f"(packaged {100 * p['MOTA']:.1f}), "
                  f"IDF1 {100 * o['IDF1']:.1f} ({100 * p['IDF1']:.1f})", flush=True)
    if args.confirm_data is not None:
        _confirm(args, asked)
    return 0


if __name__ == "__main__":
    sys.exit(main())

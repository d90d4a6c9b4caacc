"""``mttjdt demo``: the main job on the embedded default (the synthetic benchmark)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo",
        help="the main job: synthesize, fine-tune the packaged model, track, evaluate, record (~15 min on 2 cores)",
        description="Synthesize the default UAV benchmark, track its held-out sequences with the packaged "
        "pretrained model, fine-tune that model on the benchmark's training split for a bounded time (or, with "
        "--from-scratch, train the CPU config from zero), choose per-class detection thresholds on a separate "
        "tune split, track the held-out sequences again, evaluate under the official VisDrone "
        "protocol (all 10 classes), write metrics.md (packaged and fine-tuned model side by side) and a Rerun "
        "recording. Tracking and training run in the precision this machine runs best (--precision auto: bf16 where "
        "it is native, e.g. AMX, fp32 where it is emulated, e.g. AVX2-only CPUs); the first line says which. "
        "Rerunning continues where a previous run stopped.",
    )
    p.add_argument("--out", type=Path, default=Path("runs/demo"), help="output folder (default runs/demo)")
    p.add_argument("--benchmark", default="demo", choices=("demo", "ci", "tiny"), help="benchmark size preset")
    p.add_argument("--train-seconds", type=float, default=600.0,
                   help="training time budget, at most (default 600; see --total-seconds)")
    p.add_argument("--total-seconds", type=float, default=840.0,
                   help="wall-clock target of the whole demo: fine-tuning gets what the other stages leave, measured "
                        "on this machine (default 840; 0 = always --train-seconds)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--from-scratch", action="store_true", help="train the CPU config from zero (no packaged model)")
    p.add_argument("--pretrained", default="", metavar="NAME",
                   help="the packaged model to fine-tune (default: the default one; `mttjdt models` lists them)")
    p.add_argument("--precision", choices=("auto", "fp32", "bf16"), default="auto",
                   help="precision of tracking and training (default auto: decided from this machine's CPU)")
    p.add_argument("--no-record", action="store_true", help="skip the Rerun recording")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from mttjdt.studies.demo import DemoConfig, run_demo
    from mttjdt.errors import InputError
    from mttjdt.fileio import check_writable

    check_writable(args.out, "dir")
    try:
        cfg = DemoConfig(benchmark=args.benchmark, seed=args.seed, train_seconds=args.train_seconds,
                         total_seconds=args.total_seconds,
                         record=not args.no_record, from_scratch=args.from_scratch, pretrained=args.pretrained,
                         precision=args.precision)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    summary = run_demo(args.out, cfg)
    o = summary["overall"]
    if summary["packaged"] is not None:
        po = summary["packaged"]["overall"]
        print(f"packaged model {summary['packaged']['name']} as shipped: MOTA {100 * po['MOTA']:.1f}%  "
              f"IDF1 {100 * po['IDF1']:.1f}%")
    print()
    print(open(summary["metrics_md"]).read())
    print(f"MOTA {100 * o['MOTA']:.1f}%  IDF1 {100 * o['IDF1']:.1f}%  HOTA {100 * o.get('HOTA', float('nan')):.1f}%  "
          f"(visdrone protocol, all 10 classes)")
    print(f"metrics:   {summary['metrics_md']}  {summary['metrics_json']}")
    print(f"results:   {summary['results']}")
    print(f"model:     {summary['checkpoint']}")
    if summary["recording"]:
        print(f"recording: {summary['recording']}   (open: .venv/bin/rerun {summary['recording']})")
    return 0

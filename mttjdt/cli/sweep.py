"""``mttjdt sweep``: one factor at a time on held-out synthetic sequences, with one model and both tracker presets."""

from __future__ import annotations

_FACTOR_HELP = ("size (ground resolution px/m: 4,6,8,11,15), density (objects/frame: 10,25,50,100), light "
                "(day,day@0.5,dusk,night,night@0.5), camera (hover,slow_pan,fast_pan,forward,jerky), occlusion "
                "(occluder multiplier: 0,1,2,4), stride (keep every k-th frame: 1,2,3,4); defaults in brackets")


def register(subparsers) -> None:
    from mttjdt.cli.executor_args import add_executor_args

    p = subparsers.add_parser(
        "sweep",
        help="what breaks tracking, one factor at a time: synthesize, detect, track with three trackers, score per level",
        description=(
            "Synthesize held-out sequences that differ only in FACTOR (same seeds, scenes and camera paths at every "
            "level), detect with one model, track with each of --trackers (default: the mttjdt and bytetrack presets and "
            "mttjdt with the chain cue off), evaluate, and write "
            "OUT/sweep.csv (long form: factor, level, seed, tracker, level_x, MOTA, IDF1, HOTA, DetA, AssA, Rcll, Prcn, "
            "IDSW, FP, FN and the level's measured characteristics), summary.csv (mean, std, min, max over seeds), "
            "sweep.md and plots/FACTOR.png. Finished stages are reused: rerun to resume, add --seeds or levels to "
            "compute only the new ones. Factors: " + _FACTOR_HELP + "."
        ),
    )
    p.add_argument("factor", metavar="FACTOR", help="size, density, light, camera, occlusion or stride")
    p.add_argument("--levels", default=None, help="comma-separated levels (default: the factor's own, see above)")
    p.add_argument("--seeds", type=int, default=2, help="scene seeds per level (default 2)")
    p.add_argument("--seed", type=int, default=None, help="first scene seed (default 5000: held out from training)")
    p.add_argument("--sequences", type=int, default=2, help="sequences per level and seed (default 2)")
    p.add_argument("--frames", type=int, default=90, help="frames per sequence at stride 1 (default 90)")
    p.add_argument("--size", default="960x540", metavar="WxH", help="frame size (default 960x540)")
    p.add_argument("--weights", default=None, metavar="NAME|FILE",
                   help="detector: a packaged model's name or a checkpoint (default: the default packaged model)")
    p.add_argument("--trackers", default="mttjdt,bytetrack,mttjdt-nochain",
                   help="trackers (default mttjdt,bytetrack,mttjdt-nochain: the last is the mttjdt preset with the "
                        "chain cue off, so the sweep measures the chain cue per factor)")
    p.add_argument("--protocol", choices=("visdrone", "mot"), default="visdrone", help="evaluation protocol")
    p.add_argument("--classes", choices=("all", "challenge"), default="all", help="scored classes")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
                   help="a synthetic-benchmark setting for every level (SynthConfig field, e.g. tree_density=0)")
    p.add_argument("--precision", choices=("auto", "fp32", "bf16"), default="auto",
                   help="network precision (default auto: bf16 where native, else fp32)")
    p.add_argument("--threads", type=int, default=0,
                   help="torch threads per detection (0 = torch's default; with --executor ray, 1)")
    p.add_argument("--workers", type=int, default=1, help="synthesis processes (default 1)")
    p.add_argument("--out", required=True, metavar="OUT_DIR", help="output folder (reused on a rerun)")
    p.add_argument("--uncontrolled", action="store_true",
                   help="let the other factors vary as the benchmark draws them per sequence (default: every other "
                        "factor held at its base level: 8 px/m, 50 objects per frame, day, slow pan, default occluders)")
    p.add_argument("--characteristics-only", action="store_true",
                   help="synthesize the levels and write OUT/characteristics.csv and OUT/confounds.csv (each level's "
                        "measured characteristics against the base level's) without a model: check a design first")
    p.add_argument("--no-plot", action="store_true", help="do not write plots/FACTOR.png")
    add_executor_args(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(run=run)


def run(args) -> int:
    from mttjdt.errors import InputError
    from mttjdt.fileio import check_writable
    from mttjdt.cli.executor_args import executor_from_args, task_threads
    from mttjdt.studies.sweep import HELD_OUT_SEED, SweepConfig, run_sweep

    check_writable(args.out, "dir")
    executor = executor_from_args(args)  # first: a missing Ray fails before any work
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise InputError(f"--size: expected WxH (e.g. 960x540), got {args.size!r}") from None
    try:
        cfg = SweepConfig(
            factor=args.factor, levels=tuple(args.levels.split(",")) if args.levels else None, seeds=args.seeds,
            seed=HELD_OUT_SEED if args.seed is None else args.seed, sequences=args.sequences, frames=args.frames,
            width=w, height=h, base_overrides=tuple(args.overrides), weights=args.weights,
            precision=args.precision, trackers=tuple(t.strip() for t in args.trackers.split(",") if t.strip()),
            protocol=args.protocol, classes=args.classes, threads=task_threads(args), workers=args.workers,
            plots=not args.no_plot, controlled=not args.uncontrolled,
        )
        cfg.level_specs  # parse the levels now: a bad one is an error before any work
    except ValueError as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(str(exc)) from None
    if args.characteristics_only:
        return _characteristics_only(cfg, args)
    with executor:
        res = run_sweep(cfg, args.out, progress=not args.no_progress, progress_line=lambda s: print(s, flush=True),
                        executor=executor)
    s = res.summary
    for tracker, g in s.groupby("tracker", sort=False):
        print(f"tracker {tracker}:")
        for _, r in g.iterrows():
            print(f"  {cfg.factor}={r['level']:>10}  MOTA {100 * r['MOTA_mean']:5.1f}  IDF1 {100 * r['IDF1_mean']:5.1f}"
                  f"  HOTA {100 * r['HOTA_mean']:5.1f}  IDSW {r['IDSW_mean']:6.1f}  (n={int(r['n'])})")
    c = res.counts
    print(f"detected {c['detected']} (level, seed) split(s), reused {c['reused_detections']}; tracked {c['tracked']} "
          f"run(s), reused {c['reused_runs']}")
    print(f"written: {', '.join(str(p) for p in res.files)}")
    return 0


def _characteristics_only(cfg, args) -> int:
    from pathlib import Path

    from mttjdt.fileio import atomic_write
    from mttjdt.studies.sweep import level_characteristics
    from mttjdt.studies.sweep.stats import confounds

    chars = level_characteristics(cfg, args.out, progress=not args.no_progress)
    table = confounds(chars)
    out = Path(args.out)
    for name, df in (("characteristics.csv", chars), ("confounds.csv", table)):
        with atomic_write(out / name) as fh:
            df.to_csv(fh, index=False, float_format="%.6g")
    bad = table[~table["within"]]
    print(f"{len(bad)} of {int((~table['swept']).sum())} (level, characteristic) cells move by more than 10% from "
          f"the base level without being swept")
    for _, r in bad.iterrows():
        print(f"  {r['level']:>10}  {r['what']:<40} {r['value']:10.4g} vs {r['base']:10.4g}  {100 * r['relative']:+.0f}%")
    print(f"written: {out / 'characteristics.csv'}, {out / 'confounds.csv'}")
    return 0

"""``mttjdt ablate``: the paper's Table 2 ablation (and a tracker-level ablation) on any data, resumable."""

from __future__ import annotations

DEFAULT_CONFIGS = "BM,BM+M1,BM+M1+M2,BM+M1+M3,BM+M1+M3+M4"
#: Runs per configuration unless --repeats says otherwise: three seeds give a spread to judge differences by.
DEFAULT_REPEATS = 3
_SET_TARGETS = ("model", "train", "post", "tracker")


def register(subparsers) -> None:
    from mttjdt.cli.executor_args import add_executor_args

    p = subparsers.add_parser(
        "ablate",
        help="train, track and evaluate the ablation configurations of the paper's Table 2",
        description=(
            "Train (or reuse) every configuration on the same data, seed and budget; track the evaluation split; "
            "evaluate; write OUT/table.md, table.csv (mean ± std over repeats), the paper's Table 2 beside it, "
            "plots/<metric>.png, and a tracker-level ablation at fixed detections (tracker_table.md). "
            "Finished stages are reused: rerunning continues an interrupted ablation and never retrains a "
            "finished model (a changed setting, including a changed default of the training config, makes a new "
            "fingerprint and so a new model beside the old one). "
            "Configurations: BM (centre-ness, NMS, chaining-only association), M1 get_point + CIoU, "
            "M2 cls_attention, M3 soft-NMS, M4 ChainingX."
        ),
    )
    p.add_argument("--data", metavar="DIR", help="a folder with train/ and val/ split folders")
    p.add_argument("--train", metavar="DIR", help="the training split (instead of DIR/train)")
    p.add_argument("--val", metavar="DIR", help="the evaluation split (instead of DIR/val)")
    p.add_argument("--out", required=True, metavar="OUT_DIR", help="output folder (reused on a rerun)")
    p.add_argument("--configs", default=DEFAULT_CONFIGS, help=f"comma-separated configurations (default: {DEFAULT_CONFIGS})")
    p.add_argument("--budget", default="300", help="training budget per configuration: steps (300) or minutes (5m)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first repeat; repeat r uses seed + r")
    p.add_argument("--repeats", type=int, default=DEFAULT_REPEATS,
                   help=f"runs per configuration, seeds SEED..SEED+N-1 (default: {DEFAULT_REPEATS}); table.md gives "
                        "mean ± std over them and marks differences to BM beyond twice the spread")
    p.add_argument("--protocol", choices=("visdrone", "mot"), default="visdrone", help="evaluation protocol")
    p.add_argument("--classes", choices=("all", "challenge"), default="all", help="scored classes")
    p.add_argument("--config", default=None, metavar="NAME|FILE",
                   help="base training config: cpu (default), paper, or a .json/.toml file")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="TARGET.KEY=VALUE",
                   help="override a field of every configuration's model.*, train.*, post.* (decoding/NMS) or "
                        "tracker.* config, e.g. --set model.fpn_channels=64 --set tracker.track_buffer=30; "
                        "module switches (M1..M4) are applied before post.*/tracker.* and after model.*")
    p.add_argument("--backbone-weights", default=None, metavar="SPEC",
                   help="where every configuration's backbone starts from: a torchvision resnet18 ImageNet "
                        "state-dict file (needs model.backbone_width=64), or an mttjdt checkpoint or packaged model "
                        "name (`mttjdt models`), whose backbone is copied and whose backbone_width every "
                        "configuration takes; FPN and head train from scratch for the budget")
    p.add_argument("--no-tracker-ablation", action="store_true", help="skip the tracker-level ablation")
    p.add_argument("--tracker-ablation-from", default=None, metavar="CONFIG",
                   help="configuration whose detections the tracker ablation re-tracks (default: last with M1+M3)")
    p.add_argument("--threads", type=int, default=0,
                   help="torch threads per training / detection (0 = torch's default; with --executor ray, 1)")
    p.add_argument("--device", default="cpu", help="torch device (cpu, cuda, ...)")
    p.add_argument("--eval-frames", type=int, default=0, metavar="N",
                   help="evaluate on the first N frames of each evaluation sequence only (0 = all; cheaper)")
    p.add_argument("--precision", choices=("auto", "fp32", "bf16"), default="auto",
                   help="precision of detection (and of training unless --set train.precision=...): auto "
                        "(default: bf16 where the CPU/GPU runs it natively, e.g. AMX, else fp32), fp32 or bf16")
    add_executor_args(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(run=run)


def split_overrides(items: list[str]) -> dict[str, tuple[str, ...]]:
    """``["model.a=1", "tracker.b=2"]`` -> ``{"model": ("a=1",), "tracker": ("b=2",), ...}``."""
    from mttjdt.config import parse_override
    from mttjdt.errors import InputError

    out: dict[str, list[str]] = {t: [] for t in _SET_TARGETS}
    for item in items:
        name, value = parse_override(item)
        target, _, rest = name.partition(".")
        if target not in out or not rest:
            raise InputError(f"--set {item}: expected TARGET.KEY=VALUE with TARGET one of {list(_SET_TARGETS)}")
        out[target].append(f"{rest}={value}")
    return {k: tuple(v) for k, v in out.items()}


def run(args) -> int:
    import dataclasses
    from pathlib import Path

    from mttjdt.cli.executor_args import executor_from_args, task_threads
    from mttjdt.studies.ablate import AblationConfig, Budget, TorchStages, run_ablation
    from mttjdt.train.config import load_train_config
    from mttjdt.errors import InputError

    from mttjdt.fileio import check_writable

    check_writable(args.out, "dir")
    executor = executor_from_args(args)  # first: a missing Ray fails before any work
    if args.data is None and (args.train is None or args.val is None):
        raise InputError("give --data DIR (with train/ and val/) or both --train and --val")
    train_dir = Path(args.train) if args.train else Path(args.data) / "train"
    val_dir = Path(args.val) if args.val else Path(args.data) / "val"
    sets = split_overrides(args.overrides)
    try:
        cfg = AblationConfig(
            configs=args.configs, budget=Budget.parse(args.budget), seed=args.seed, repeats=args.repeats,
            protocol=args.protocol, classes=args.classes, model_overrides=sets["model"],
            train_overrides=sets["train"], post_overrides=sets["post"], tracker_overrides=sets["tracker"],
            tracker_ablation=not args.no_tracker_ablation, tracker_ablation_from=args.tracker_ablation_from,
            device=args.device, threads=task_threads(args), backbone_weights=args.backbone_weights,
            inference_precision=args.precision, eval_frames=args.eval_frames,
        )
    except ValueError as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(str(exc)) from None
    from mttjdt.precision import choose_torch

    base_train = load_train_config(args.config)
    if args.precision != "auto" and not any(o.startswith("precision=") for o in sets["train"]):
        base_train = dataclasses.replace(base_train, precision=args.precision)  # an explicit choice wins
    choice = choose_torch(cfg.inference_precision, device=cfg.device)
    print(choice.line(), flush=True)
    stages = TorchStages(device=cfg.device, frame_rate=cfg.frame_rate, threads=cfg.threads,
                         base_train=base_train, backbone_weights=cfg.backbone_weights,
                         precision=choice.precision)
    with executor:
        res = run_ablation(cfg, train_dir, val_dir, args.out, stages=stages, progress=not args.no_progress,
                           executor=executor)
    out = Path(args.out)
    print((out / "table.md").read_text().split("\n## ")[0].rstrip())
    c = res.counts
    print(f"\ntrained {c['trained']} model(s), reused {c['reused_model']}; tracked {c['tracked']} run(s), reused "
          f"{c['reused_run']}")
    print(f"tables: {out / 'table.md'}, {out / 'table.csv'}" + (f", {out / 'tracker_table.md'}"
                                                               if res.tracker_table is not None else ""))
    print(f"plots: {out / 'plots'}")
    return 0

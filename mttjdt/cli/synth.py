"""``mttjdt synth``: write a synthetic UAV benchmark split (or a preset's train/val pair) in the VisDrone layout."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT (e.g. 960x540), got {text!r}") from None
    if w < 64 or h < 64:
        raise argparse.ArgumentTypeError(f"expected a frame size of at least 64x64, got {text!r}")
    return w, h


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "synth",
        help="write a synthetic UAV benchmark (VisDrone layout: sequences/, annotations/)",
        description="Write a synthetic UAV multi-object-tracking split: OUT_DIR/sequences/<seq>/0000001.jpg..., "
        "OUT_DIR/annotations/<seq>.txt, OUT_DIR/camera_motion/GMC-<seq>.txt and a manifest. The same seed gives "
        "identical files; an existing split made with the same settings is reused. With --preset, OUT_DIR gets "
        "the preset's train/ and val/ splits instead.",
    )
    p.add_argument("out_dir", metavar="OUT_DIR", nargs="?", default=None,
                   help="output folder (or --out, as every other command that writes a folder takes it)")
    p.add_argument("--out", dest="out_flag", default=None, metavar="OUT_DIR", help="output folder (same as OUT_DIR)")
    p.add_argument("--sequences", type=int, default=2, help="number of sequences (default 2)")
    p.add_argument("--frames", type=int, default=100, help="frames per sequence (default 100)")
    p.add_argument("--size", type=_size, default=(960, 540), metavar="WxH", help="frame size (default 960x540)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--split-name", default="synth",
                   help="prefix of the sequence names, <name>_s<seed>_<index> (default 'synth')")
    p.add_argument("--preset", choices=("demo", "ci", "tiny"), default=None,
                   help="write the preset benchmark's train/ and val/ splits into OUT_DIR (ignores the size options)")
    p.add_argument("--config", metavar="FILE", default=None,
                   help="a .json/.toml file of SynthConfig fields (applied before --set; the size options win)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override any SynthConfig field (e.g. --set tree_density=2 --set camera.max_zoom=1.5)")
    p.add_argument("--workers", type=int, default=1,
                   help="render this many sequences in parallel processes (same files; default 1)")
    p.add_argument("--force", action="store_true", help="regenerate even if the split exists with the same settings")
    p.add_argument("--no-progress", dest="no_progress", action="store_true", help="no progress bar")
    p.add_argument("--quiet", dest="no_progress", action="store_true", help=argparse.SUPPRESS)  # the old name
    p.set_defaults(run=run)


def run(args) -> int:
    from mttjdt.config import apply_overrides
    from mttjdt.data.synth import SynthConfig, generate_split, make_benchmark
    from mttjdt.errors import InputError
    from mttjdt.fileio import check_writable

    if args.out_dir and args.out_flag and Path(args.out_dir) != Path(args.out_flag):
        raise InputError(f"two output folders given: OUT_DIR {args.out_dir!r} and --out {args.out_flag!r}")
    args.out_dir = args.out_dir or args.out_flag
    if not args.out_dir:
        raise InputError("synth: expected an output folder (OUT_DIR or --out DIR)")
    check_writable(args.out_dir, "dir", what="OUT_DIR")
    if args.preset is not None:
        out = make_benchmark(args.out_dir, args.preset, seed=args.seed, progress=not args.no_progress,
                             workers=args.workers)
        for split in ("train", "val"):
            m = out["manifests"][split]
            state = "reused" if m["skipped"] else f"{m['frames_per_second']} frames/s"
            print(f"{out[split]}: {len(m['sequences'])} sequences x {m['config']['num_frames']} frames ({state})")
        return 0
    if args.sequences < 1 or args.frames < 1:
        raise InputError(f"--sequences and --frames: expected >= 1, got {args.sequences} and {args.frames}")
    import dataclasses

    from mttjdt.config import load_config_file

    base = load_config_file(SynthConfig, args.config) if args.config else SynthConfig()
    try:
        cfg = dataclasses.replace(base, num_sequences=args.sequences, num_frames=args.frames, width=args.size[0],
                                  height=args.size[1], split_name=args.split_name)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    cfg = apply_overrides(cfg, args.set)
    m = generate_split(args.out_dir, cfg, seed=args.seed, progress=not args.no_progress, force=args.force,
                       workers=args.workers)
    if m["skipped"]:
        print(f"{args.out_dir}: already holds this split (same settings and seed); nothing to do")
    else:
        print(f"{args.out_dir}: {m['frames']} frames in {m['seconds']} s ({m['frames_per_second']} frames/s)")
    for s in m["sequences"]:
        print("  " + json.dumps({k: s[k] for k in ("name", "regime", "light", "objects_per_frame", "tracks",
                                                  "median_box_side_px")}))
    return 0

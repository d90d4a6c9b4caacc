"""``mttjdt bench layers``: where the network's time goes, per layer, per engine (table + CSV)."""

from __future__ import annotations

import argparse

from mttjdt.errors import InputError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "layers",
        help="per-layer ms, GFLOPs and GFLOP/s of the streaming network (backbone blocks, FPN, head per level)",
        description="Profiles one streaming frame of the network (extract on the new frame + head on the cached "
        "pair, the backbone's BatchNorms folded as `mttjdt track` runs it) with a hook on every layer, in each "
        "engine asked for; prints the median ms, convolution GFLOPs, GFLOP/s and share of every unit (stem, "
        "BasicBlocks, FPN lateral/output per level, head fusion/towers/outputs per level, and what no layer "
        "accounts for). To see the other CPU kind on this machine, restrict the kernels: ATEN_CPU_CAPABILITY=avx2 "
        "ONEDNN_MAX_CPU_ISA=AVX2 (docs/cpu-kinds.md).",
    )
    p.add_argument("--weights", default=None, metavar="CKPT",
                   help="checkpoint or packaged model name (default: the default packaged model)")
    p.add_argument("--size", default="960x540", metavar="WxH", help="frame size before the model's input scale (default 960x540)")
    p.add_argument("--engines", default="torch", metavar="E[,E...]",
                   help="torch (fp32), torch-cl (fp32 channels_last), torch-bf16 (default: torch)")
    p.add_argument("--frames", type=int, default=10, metavar="N", help="timed frames (default 10)")
    p.add_argument("--warmup", type=int, default=3, metavar="N", help="untimed frames first (default 3)")
    p.add_argument("--threads", type=int, default=None, metavar="N", help="threads (default: torch's)")
    p.add_argument("--input-scale", type=float, default=None, metavar="S", help="run at this input scale instead of the model's")
    p.add_argument("--csv", metavar="FILE", help="also write every row to this CSV file")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from mttjdt.bench.layers import ENGINES, LayerProfileConfig, format_layer_table, profile_layers
    from mttjdt.cli.export import parse_size
    from mttjdt.model import load_checkpoint
    from mttjdt.model.zoo import default_model_name
    from mttjdt.precision import choose_torch

    engines = [e.strip() for e in args.engines.split(",") if e.strip()]
    unknown = [e for e in engines if e not in ENGINES]
    if unknown or not engines:
        raise InputError(f"--engines: unknown {', '.join(unknown) or '(none)'}; known: {', '.join(ENGINES)}")
    if args.frames < 1 or args.warmup < 0:
        raise InputError(f"--frames must be >= 1 and --warmup >= 0, got {args.frames} and {args.warmup}")
    h, w = parse_size(args.size, "--size")
    if args.csv:
        from mttjdt.fileio import check_writable

        check_writable(args.csv, "file", what="--csv")
    weights = args.weights or default_model_name()
    model, cfg, _ = load_checkpoint(weights)
    if args.input_scale is not None:
        try:
            cfg = dataclasses.replace(cfg, input_scale=args.input_scale)
        except ValueError as exc:
            raise InputError(f"--input-scale: {exc}") from None
    import torch

    print(f"cpu capability: {torch.backends.cpu.get_cpu_capability()}; {choose_torch('auto').line()}")
    all_rows = []
    for engine in engines:
        rows = profile_layers(model, cfg, LayerProfileConfig(frame_wh=(w, h), engine=engine, frames=args.frames,
                                                              warmup=args.warmup, threads=args.threads))
        print(format_layer_table(rows, title=f"\n{weights} at {w}x{h} x{cfg.input_scale:g}, {engine}, "
                                              f"{torch.get_num_threads()} threads"))
        all_rows += [{"weights": str(weights), "size": f"{w}x{h}", "input_scale": cfg.input_scale, "engine": engine,
                      "threads": torch.get_num_threads(), "capability": torch.backends.cpu.get_cpu_capability(),
                      **r.to_dict()} for r in rows]
    if args.csv:
        import pandas as pd

        from mttjdt.fileio import atomic_write_text

        atomic_write_text(args.csv, pd.DataFrame(all_rows).to_csv(index=False))
        print(f"wrote {args.csv}")
    return 0

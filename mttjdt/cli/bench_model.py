"""``mttjdt bench model``: per-stage speed of the streaming pipeline per resolution and engine (table + CSV)."""

from __future__ import annotations

import argparse

from mttjdt.errors import InputError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "model",
        help="model speed: backbone/head/decode/tracker ms, fps, GFLOPs per engine and resolution",
        description="Times the streaming pipeline (with the feature cache, and without it: both frames through the "
        "backbone) for each resolution and engine, each configuration in its own process, repeated; prints "
        "medians. Without --weights a random-init model of the default config is timed (decode and tracker then "
        "see few detections: give a trained checkpoint and --data for realistic decode/tracker times).",
    )
    p.add_argument("--sizes", default="640x384,1088x608", metavar="WxH[,WxH...]",
                   help="frame sizes (default 640x384,1088x608)")
    p.add_argument("--engines", default=None, metavar="E[,E...]",
                   help="engines: torch (fp32, NCHW: the reference), torch-cl (fp32 NHWC), torch-bf16, onnx, "
                        "onnx-int8, openvino, openvino-int8, openvino-bf16, or auto (the torch engine this machine "
                        "chooses); default: all of them less the bf16 ones where bf16 is emulated (e.g. AVX2-only "
                        "CPUs) and the openvino ones where openvino is not installed")
    p.add_argument("--repeats", type=int, default=3, metavar="N", help="processes per configuration (default 3)")
    p.add_argument("--frames", type=int, default=8, metavar="N", help="timed frames per process (default 8)")
    p.add_argument("--warmup", type=int, default=2, metavar="N", help="untimed frames per process (default 2)")
    p.add_argument("--threads", type=int, default=None, metavar="N", help="threads (default: all cores)")
    p.add_argument("--weights", metavar="CKPT", help="checkpoint or packaged model name to time (default: random init)")
    p.add_argument("--data", metavar="DIR",
                   help="take frames (resized) from this VisDrone split / image folder / video instead of synthetic ones")
    p.add_argument("--input-scale", type=float, default=None, metavar="S",
                   help="run the network at this input scale instead of the model's (frames resized by S before it; "
                        "what `mttjdt track --set model.input_scale=S` costs)")
    p.add_argument("--no-recompute", action="store_true", help="skip the no-feature-cache pipeline")
    p.add_argument("--csv", metavar="FILE", help="also write every row to this CSV file")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mttjdt.cli.export import parse_size
    from mttjdt.bench.model import ENGINES, BenchConfig, format_table, run_benchmark, write_csv

    from mttjdt.bench.model import engines_for
    sizes = tuple(parse_size(s.strip(), "--sizes") for s in args.sizes.split(",") if s.strip())
    requested = None
    if args.engines is not None:
        requested = tuple(e.strip() for e in args.engines.split(",") if e.strip())
        unknown = [e for e in requested if e not in ENGINES and e != "auto"]
        if unknown:
            raise InputError(f"--engines: unknown {', '.join(unknown)}; known: {', '.join(ENGINES)}, auto")
    if args.csv:
        from mttjdt.fileio import check_writable

        check_writable(args.csv, "file", what="--csv")
    if args.weights:
        from mttjdt.model.zoo import resolve_weights

        args.weights = str(resolve_weights(args.weights))  # a path, or a packaged model's name (hash-checked)
    choice = _torch_choice(args.weights, args.threads)
    print(f"{choice.line()} -- what `mttjdt track` runs here", flush=True)
    engines, note = engines_for(requested, choice)
    if note:
        print(note, flush=True)
    if args.data and not Path(args.data).exists():
        raise InputError("benchmark data not found", args.data)
    try:
        cfg = BenchConfig(sizes=sizes, engines=engines, repeats=args.repeats, frames=args.frames,
                          warmup=args.warmup, threads=args.threads, recompute=not args.no_recompute,
                          input_scale=args.input_scale)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    import signal

    def _terminate(signum, frame):  # `kill PID`: stop the running benchmark process too (see subprocess.run)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        rows = run_benchmark(cfg, weights=args.weights, data=args.data, log=lambda m: print(m, flush=True))
    finally:
        signal.signal(signal.SIGTERM, previous)
    print()
    print(format_table(rows))
    if args.csv:
        write_csv(args.csv, rows)
        print(f"\nwrote {args.csv}")
    return 0 if all(r.processes for r in rows) else 1


def _torch_choice(weights: str | None, threads: int | None):
    """The torch engine ``mttjdt track`` picks here for these weights: where the CPU's flags cannot tell (AVX-512
    BF16 without AMX) that is the cached probe of the model itself (:func:`mttjdt.precision.choose_torch`), so
    ``auto`` in ``--engines`` times what ``track`` runs."""
    from mttjdt.precision import choose_torch, detect_capabilities

    caps = detect_capabilities()
    if weights is None or caps.amx_bf16 or not caps.avx512_bf16:
        return choose_torch("auto", caps=caps)
    import torch

    from mttjdt.model import load_checkpoint

    if threads:
        torch.set_num_threads(int(threads))  # the probe is cached per thread count, as track's is
    model, model_cfg, _ = load_checkpoint(weights)
    return choose_torch("auto", model, model_cfg, caps=caps)

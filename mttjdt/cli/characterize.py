"""``mttjdt characterize``: the paper's per-sequence dataset characteristics (size, center_move, density, ...)."""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "characterize",
        help="per-sequence dataset characteristics (paper Sec. V-A): size, center_move, density, brightness, SCDB",
        description="Print the per-sequence characteristics of a VisDrone-layout split (or of every split in a "
        "folder, e.g. train/ and val/) and optionally write them as CSV. Definitions: mttjdt.data.characteristics.",
    )
    p.add_argument("data_dir", metavar="DATA_DIR", help="a split folder (sequences/, annotations/) or a folder of splits")
    p.add_argument("--csv", metavar="FILE", default=None, help="also write the table to FILE (CSV)")
    p.add_argument("--frame-step", type=int, default=1, metavar="K",
                   help="measure brightness on every K-th frame (default 1: all frames)")
    p.add_argument("--no-progress", dest="no_progress", action="store_true", help="no progress bar")
    p.add_argument("--quiet", dest="no_progress", action="store_true", help=argparse.SUPPRESS)  # the old name
    p.set_defaults(run=run)


def run(args) -> int:
    import pandas as pd

    from mttjdt.data.characteristics import characterize
    from mttjdt.fileio import atomic_write_text, check_writable

    if args.csv:
        check_writable(args.csv, "file", what="--csv")
    df = characterize(args.data_dir, frame_step=args.frame_step, progress=not args.no_progress)
    with pd.option_context("display.max_columns", None, "display.width", 200):
        print(df.round(3).to_string())
    if args.csv:
        atomic_write_text(args.csv, df.to_csv(float_format="%.6g"))
        print(f"wrote {args.csv}")
    return 0

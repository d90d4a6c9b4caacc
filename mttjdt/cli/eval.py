"""``mttjdt eval``: score a results folder against a ground-truth folder and print the paper's table."""

from __future__ import annotations

#: Columns printed in percent (rates); the others are counts.
_PERCENT = ("IDF1", "IDP", "IDR", "Rcll", "Prcn", "MOTA", "MOTP", "HOTA", "DetA", "AssA", "LocA")
_HEAD = {"num_objects": "#objects"}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "eval",
        help="score tracker results (VisDrone toolkit or MOTChallenge protocol)",
        description="Score one result file per sequence (<pred>/<seq>.txt) against a ground-truth folder "
        "(VisDrone: annotations/ + sequences/; MOTChallenge: <seq>/gt/gt.txt). Rates print in percent; JSON and "
        "CSV hold fractions.",
    )
    p.add_argument("--gt", required=True, help="ground-truth folder")
    p.add_argument("--pred", required=True, help="folder of result files <seq>.txt")
    p.add_argument("--protocol", choices=("visdrone", "mot"), default="visdrone",
                   help="visdrone: the official VisDrone2019-MOT toolkit's rules; mot: MOTChallenge (py-motmetrics)")
    p.add_argument("--classes", choices=("all", "challenge"), default="all",
                   help="all: the 10 categories (as the paper); challenge: the toolkit's 5")
    p.add_argument("--json", default=None, help="write the scores as JSON here")
    p.add_argument("--csv", default=None, help="write the table (and per-class rows) as CSV here")
    p.add_argument("--per-class", action="store_true", help="also print one row per category")
    p.add_argument("--plot", default=None, metavar="FILE.png",
                   help="also draw MOTA and IDF1 per class as bars (the overall values dashed) into this PNG")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override an EvalConfig threshold, e.g. --set iou_threshold=0.6 (repeatable)")
    p.set_defaults(run=run)


def format_table(rows: dict[str, dict]) -> str:
    """Fixed-width text of metric dicts (rows) in the paper's column order; rates in percent."""
    import math

    from mttjdt.eval.metrics import METRIC_KEYS

    heads = [_HEAD.get(k, k) for k in METRIC_KEYS]
    cells = []
    for name, m in rows.items():
        line = [name]
        for k in METRIC_KEYS:
            v = m[k]
            if k in _PERCENT:
                line.append("-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.1f}")
            else:
                line.append(str(int(v)))
        cells.append(line)
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(["sequence"] + heads)]
    out = [" ".join(h.rjust(w) if i else h.ljust(w) for i, (h, w) in enumerate(zip(["sequence"] + heads, widths)))]
    for c in cells:
        out.append(" ".join(v.rjust(w) if i else v.ljust(w) for i, (v, w) in enumerate(zip(c, widths))))
    return "\n".join(out)


def run(args) -> int:
    from mttjdt.config import apply_overrides
    from mttjdt.eval import EvalConfig, evaluate

    from mttjdt.fileio import check_writable

    for path, flag in ((args.json, "--json"), (args.csv, "--csv"), (args.plot, "--plot")):
        if path:
            check_writable(path, "file", what=flag)
    config = apply_overrides(EvalConfig(), args.set)
    result = evaluate(args.gt, args.pred, protocol=args.protocol, classes=args.classes, config=config)
    rows = dict(result.per_sequence)
    rows["OVERALL"] = result.overall
    print(f"protocol {args.protocol}, classes {args.classes} ({len(result.sequences)} sequences)")
    print(format_table(rows))
    if args.per_class:
        print()
        print(format_table({f"class:{k}": v for k, v in result.per_class.items()}))
    if args.json:
        result.write_json(args.json)
        print(f"wrote {args.json}")
    if args.csv:
        result.write_csv(args.csv)
        print(f"wrote {args.csv}")
    if args.plot:
        from mttjdt.eval.plot import per_class_bars

        per_class_bars(result.per_class, result.overall, args.plot,
                       title=f"{args.protocol} protocol, {len(result.sequences)} sequences (dashed: all classes)")
        print(f"wrote {args.plot}")
    return 0

"""``mttjdt analyze``: the paper's failure analysis (Table 3 layout, Fig. 7) for a folder of tracker results."""

from __future__ import annotations


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "analyze",
        help="per-sequence table (paper's Table 3 layout) and Fig. 7: characteristics vs MOTA/IDF1, fit vs SCDB",
        description=(
            "Evaluate the results in RES_DIR against the split DIR per sequence and relate MOTA and IDF1 to each "
            "sequence's characteristics (size, center_move, density, brightness, people, vehicles, occlusion, "
            "SCDB). Writes OUT_DIR/table3.md + table3.csv, characteristics.csv, fits.csv (linear fit and Pearson r "
            "of MOTA/IDF1 against every characteristic), fig7a.png (normalised plots) and fig7b.png (vs SCDB)."
        ),
    )
    p.add_argument("--data", required=True, metavar="DIR", help="the split the results are for (sequences/ + annotations/)")
    p.add_argument("--pred", required=True, metavar="RES_DIR", help="tracker results, one <sequence>.txt each")
    p.add_argument("--out", required=True, metavar="OUT_DIR", help="output folder")
    p.add_argument("--protocol", choices=("visdrone", "mot"), default="visdrone", help="evaluation protocol")
    p.add_argument("--classes", choices=("all", "challenge"), default="all", help="scored classes")
    p.add_argument("--fit-against", default="SCDB", help="characteristic of the headline fit (default: SCDB)")
    p.set_defaults(run=run)


def run(args) -> int:
    from mttjdt.studies.analyze import AnalyzeConfig, analyze
    from mttjdt.errors import InputError
    from mttjdt.fileio import check_writable

    check_writable(args.out, "dir")

    try:
        cfg = AnalyzeConfig(protocol=args.protocol, classes=args.classes, fit_against=args.fit_against)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    res = analyze(args.data, args.pred, args.out, cfg)
    t = res.table3
    cols = ["MOTA", "IDF1", "IDSW", "# objects"]
    print(t[cols].to_string(float_format=lambda v: f"{v:.1f}"))
    head = res.fits[res.fits["x"] == cfg.fit_against]
    for _, f in head.iterrows():
        print(f"{f['y']} vs {cfg.fit_against}: slope {f['slope']:.2f} per normalised unit, r = {f['r']:.2f} "
              f"(n = {int(f['n'])})")
    print(f"written: {', '.join(str(p) for p in res.files)}")
    return 0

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
            "of MOTA/IDF1 against every characteristic), fig7a.png (normalised plots) and fig7b.png (vs SCDB). "
            "With --errors instead: why each error happened - every FN, FP and ID switch gets a cause (never "
            "detected: tiny/dark/occluded/truncated/crowd; below the threshold; removed by NMS; birth delay; lost "
            "track; duplicate; mislocalised; wrong class; background; ID switch after an occlusion, after low "
            "scores, at a camera jerk, by a chain link, among neighbours) and each cause the MOTA/IDF1 the run would "
            "have with those errors fixed, and what each repair on ground-truth identity gains (id switch, missed, wrong class, "
            "mislocalised, duplicate, background, with an interaction row so they sum to 100 - MOTA), overall and "
            "per class: OUT_DIR/errors.csv, errors_by_cause.csv/.md/.png, repairs.csv, causes_by_class.csv. The evidence is read "
            "from the results folder (<seq>.dets.npz, <seq>.events.csv, as mttjdt track writes them), the split "
            "(camera_motion/, images) and, with --weights, the network's candidates before suppression."
        ),
    )
    p.add_argument("--data", required=True, metavar="DIR", help="the split the results are for (sequences/ + annotations/)")
    p.add_argument("--pred", required=True, metavar="RES_DIR", help="tracker results, one <sequence>.txt each")
    p.add_argument("--out", required=True, metavar="OUT_DIR", help="output folder")
    p.add_argument("--protocol", choices=("visdrone", "mot"), default="visdrone", help="evaluation protocol")
    p.add_argument("--classes", choices=("all", "challenge"), default="all", help="scored classes")
    p.add_argument("--fit-against", default="SCDB", help="characteristic of the headline fit (default: SCDB)")
    p.add_argument("--errors", action="store_true", help="attribute every error to a cause and cost each cause")
    p.add_argument("--dets", default=None, metavar="DIR",
                   help="--errors: the tracker's input detections (<seq>.dets.npz; default: those in RES_DIR)")
    p.add_argument("--weights", default=None, metavar="NAME|FILE",
                   help="--errors: run this model once more to see its candidates before suppression and thresholds "
                        "(tells 'removed by NMS' and 'below the threshold' from 'never detected')")
    p.add_argument("--threads", type=int, default=0, help="--errors --weights: torch threads (0 = torch's default)")
    p.add_argument("--no-progress", action="store_true", help="--errors: no progress bars")
    p.set_defaults(run=run)


def run(args) -> int:
    from mttjdt.studies.analyze import AnalyzeConfig, analyze
    from mttjdt.errors import InputError
    from mttjdt.fileio import check_writable

    check_writable(args.out, "dir")
    if args.errors:
        return _errors(args)
    if args.dets or args.weights:
        raise InputError("--dets and --weights go with --errors")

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


def _errors(args) -> int:
    from pathlib import Path

    from mttjdt.errors import InputError
    from mttjdt.studies.errors import ErrorAnalysisConfig, analyze_errors

    try:
        cfg = ErrorAnalysisConfig(protocol=args.protocol, classes=args.classes, threads=args.threads)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    if args.dets is not None and not Path(args.dets).is_dir():
        raise InputError("--dets: expected a folder of <seq>.dets.npz", args.dets)
    res = analyze_errors(args.data, args.pred, args.out, cfg, weights=args.weights, det_dir=args.dets,
                         progress=not args.no_progress, engine_line=lambda s: print(s, flush=True))
    b = res.base
    print(f"MOTA {100 * b['MOTA']:.1f}%  IDF1 {100 * b['IDF1']:.1f}%  FN {int(b['FN'])}  FP {int(b['FP'])}  "
          f"IDSW {int(b['IDSW'])}")
    t = res.by_cause
    for r in t.itertuples(index=False):
        print(f"  {r.kind:4} {r.cause:32} {r.count:7,}  {100 * r.share:5.1f}%  dMOTA {100 * r.dMOTA:+6.2f}  "
              f"dIDF1 {100 * r.dIDF1:+6.2f}")
    print("repairs on ground-truth identity (the rows sum to 100 - MOTA):")
    for r in res.repairs[res.repairs["scope"] == "all"].itertuples(index=False):
        print(f"  {r.repair:13} {r.count:7,}  count/GT {100 * r.count_over_gt:6.2f}  dMOTA {100 * r.dMOTA:+6.2f}  "
              f"dIDF1 {100 * r.dIDF1:+6.2f}")
    print(f"written: {', '.join(str(p) for p in res.files)}")
    return 0

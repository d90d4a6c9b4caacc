"""``mttjdt export --weights CKPT --out DIR [--int8 --calib-data DIR]``: the model as two ONNX graphs + model.json."""

from __future__ import annotations

import argparse

from mttjdt.errors import InputError


def parse_size(text: str, flag: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT`` (e.g. 1088x608) -> (H, W)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"{flag}: expected WIDTHxHEIGHT like 1088x608, got {text!r}") from None
    if w < 1 or h < 1:
        raise InputError(f"{flag}: width and height must be positive, got {text!r}")
    return h, w


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "export",
        help="export a checkpoint as ONNX graphs (backbone + head) for `mttjdt track --engine onnx`",
        description="Write backbone.onnx (one frame -> FPN levels), head.onnx (features of t-1 and t -> raw maps) "
        "with dynamic height and width, and model.json (strides, classes, normalisation, config, hashes). "
        "With --int8 also backbone.int8.onnx and head.int8.onnx (static int8 QDQ calibrated on --calib-data).",
    )
    p.add_argument("--weights", required=True, metavar="CKPT", help="checkpoint written by `mttjdt train`, or a packaged model's name (`mttjdt models`)")
    p.add_argument("--out", required=True, metavar="DIR", help="export folder (created; files replaced atomically)")
    p.add_argument("--opset", type=int, default=18, help="ONNX opset (default 18)")
    p.add_argument("--trace-size", default="320x256", metavar="WxH",
                   help="frame size traced for the export (any; the graphs accept every multiple of 32)")
    p.add_argument("--no-verify", action="store_true", help="skip the torch vs ONNX Runtime check after export")
    p.add_argument("--int8", action="store_true", help="also write static int8 graphs (needs --calib-data)")
    p.add_argument("--calib-data", metavar="DIR",
                   help="calibration frames: a VisDrone split (sequences/), an image folder or a video")
    p.add_argument("--calib-pairs", type=int, default=16, metavar="N", help="frame pairs to calibrate on (default 16)")
    p.add_argument("--calib-method", choices=("minmax", "entropy", "percentile"), default="minmax",
                   help="activation range estimate (default minmax)")
    p.add_argument("--quantizer", choices=("onnxruntime", "nncf"), default="onnxruntime",
                   help="with --int8: the post-training quantizer -- onnxruntime (default: quantize_static with "
                        "--calib-method and --weight-bits) or nncf (OpenVINO's NNCF with its own preset and bias "
                        "correction, for --engine openvino; needs the [openvino] extra)")
    p.add_argument("--weight-bits", type=int, choices=(7, 8), default=8,
                   help="int8 weight range: 8 (default: the accurate one -- MOTA within 0.1 of fp32 on the demo's "
                        "held-out split -- on CPUs with VNNI; without VNNI, e.g. AVX2-only CPUs, ONNX Runtime sums "
                        "pairs of products in 16 bits, which 8-bit weights overflow, so `mttjdt track` runs such an "
                        "export in fp32 there) or 7 (computes exactly on every x86 CPU, costs ~0.6 MOTA points; "
                        "run it with --precision int8)")
    p.add_argument("--accuracy-data", metavar="DIR", default=None,
                   help="with --int8: track this VisDrone split (a tune split, never the one you report) with the "
                        "fp32 and the int8 graphs on OpenVINO and record both MOTA / IDF1 in model.json; "
                        "`--precision auto` on the openvino engine takes int8 only where the loss there, plus "
                        "1.645 times its error over the split's sequences, is at most 1 MOTA point (so give it "
                        "many sequences: 12 x 60 frames left an error of 0.35-0.8 points)")
    p.add_argument("--threads", type=int, default=None, help="--accuracy-data: inference threads")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mttjdt.fileio import check_writable

    check_writable(args.out, "dir")
    if args.int8 and not args.calib_data:
        raise InputError("--int8 needs --calib-data DIR (frames to calibrate the int8 ranges on)")
    if args.calib_data and not args.int8:
        raise InputError("--calib-data is only used with --int8")
    if args.accuracy_data and not args.int8:
        raise InputError("--accuracy-data measures the int8 graphs: it goes with --int8")
    if args.accuracy_data and not (Path(args.accuracy_data) / "annotations").is_dir():
        raise InputError("--accuracy-data: expected a VisDrone split with annotations/", args.accuracy_data)
    if args.calib_pairs < 1:
        raise InputError(f"--calib-pairs must be >= 1, got {args.calib_pairs}")
    trace_hw = parse_size(args.trace_size, "--trace-size")
    from mttjdt.model.zoo import resolve_weights

    weights = resolve_weights(args.weights)  # a path, or a packaged model's name (hash-checked)
    calib_pairs = qcfg = None
    if args.int8:
        from mttjdt.deploy.quantize import QuantizeConfig, calibration_pairs

        try:  # settings first: a bad combination fails before the export
            qcfg = QuantizeConfig(num_pairs=args.calib_pairs, calibrate_method=args.calib_method,
                                  reduce_range=args.weight_bits == 7, quantizer=args.quantizer)
        except ValueError as exc:
            raise InputError(str(exc).replace("calibrate_method", "--calib-method").replace(
                "reduce_range", "--weight-bits 7")) from None
        if args.quantizer == "nncf":
            import nncf  # noqa: F401  (missing: one line naming the [openvino] extra, before any work)
        calib_pairs = calibration_pairs(args.calib_data, args.calib_pairs)  # read first: fail before exporting

    from mttjdt.deploy.export import ExportConfig, export_checkpoint

    try:
        export_cfg = ExportConfig(opset=args.opset, trace_hw=trace_hw,
                                  verify_hw=None if args.no_verify else trace_hw)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    manifest = export_checkpoint(weights, args.out, export_cfg)
    ver = manifest.data.get("verification")
    if ver:
        worst = max(ver["max_abs_diff"].values())
        print(f"verified: torch vs ONNX Runtime max |diff| {worst:.2e} at {ver['hw'][1]}x{ver['hw'][0]}")
    if args.int8:
        from mttjdt.deploy.quantize import quantize_export

        manifest = quantize_export(args.out, calib_pairs, qcfg, calibration_source=str(args.calib_data))
        print(f"int8 ({args.quantizer}): calibrated on {len(calib_pairs)} frame pairs from {args.calib_data}")
        if args.accuracy_data:
            from mttjdt.deploy.accuracy import record_int8_accuracy
            from mttjdt.deploy.export import read_manifest

            from mttjdt.precision import choose_engine

            acc = record_int8_accuracy(args.out, args.accuracy_data, "openvino", threads=args.threads)
            manifest = read_manifest(args.out)
            print(f"int8 accuracy on {acc['split']} (OpenVINO, {acc['sequences']} sequences): MOTA "
                  f"{100 * acc['mota_int8']:.1f} against fp32 {100 * acc['mota_fp32']:.1f}, IDF1 "
                  f"{100 * acc['idf1_int8']:.1f} against {100 * acc['idf1_fp32']:.1f} (recorded in model.json)")
            print("openvino auto here: " + choose_engine("openvino", int8_variant=manifest.variants["int8"]).line())
    for variant, parts in manifest.variants.items():
        for part in ("backbone", "head"):
            f = Path(args.out) / parts[part]["file"]
            print(f"{variant:5s} {part:8s} {f}  ({f.stat().st_size / 1e6:.1f} MB)")
    print(f"manifest {Path(args.out) / 'model.json'}")
    return 0

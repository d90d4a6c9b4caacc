"""``mttjdt models``: the packaged (pretrained) models, and packaging a checkpoint as one."""

from __future__ import annotations


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "models",
        help="list the packaged pretrained models (names usable wherever weights are asked for)",
        description="List the models shipped inside the package: name, file, SHA-256, and a summary of each "
        "model card (the default model first): its held-out MOTA / IDF1 / HOTA and its measured frames/s on each CPU "
        "kind (engine chosen by itself, and the fastest one; docs/speed.md). Any --weights / --init-weights / --backbone-weights option accepts "
        "a listed name as well as a path (an existing path wins); the file's SHA-256 is checked on every load. "
        "--package CKPT --name NAME writes a new packaged model (fp16) from a training checkpoint.",
    )
    p.add_argument("--json", action="store_true",
                   help="print a JSON list of the cards (default model first), each with name, path, sha256")
    p.add_argument("--package", metavar="CKPT", default=None,
                   help="package this checkpoint (e.g. RUN_DIR/model.pt) as fp16 weights with a card")
    p.add_argument("--name", default=None, help="with --package: the packaged model's name")
    p.add_argument("--card", metavar="FILE", default=None,
                   help="with --package: a JSON file of card fields (training, scores, postprocess, command, ...)")
    p.add_argument("--default", action="store_true", help="with --package: make it the default model")
    p.add_argument("--tune-data", metavar="DIR", default=None,
                   help="with --package: choose per-class detection thresholds on this validation split (never "
                   "the split you report) and store them with the model")
    p.add_argument("--input-scale", type=float, default=None, metavar="S",
                   help="with --package: resize frames by S before the network (ModelConfig.input_scale; default: "
                   "the checkpoint's); thresholds from --tune-data are chosen at this scale")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="with --package: where to write it (default: the package's mttjdt/model/weights/)")
    p.set_defaults(run=run)


def run(args) -> int:
    import json

    from mttjdt.errors import InputError
    from mttjdt.model.zoo import list_models

    if args.package:
        from mttjdt.train.package import package_model
        from mttjdt.fileio import check_writable

        if args.out:
            check_writable(args.out, "dir")

        if not args.name:
            raise InputError("--package needs --name")
        extra = {}
        if args.card:
            try:
                extra = json.loads(open(args.card).read())
            except (OSError, ValueError) as exc:
                raise InputError(f"unreadable card fields ({exc})", args.card) from None
        postprocess = None
        if args.tune_data:
            import tempfile

            from mttjdt.train.thresholds import thresholds_for_checkpoint

            with tempfile.TemporaryDirectory(prefix="mttjdt-tune-") as work:
                thresholds, report = thresholds_for_checkpoint(args.package, args.tune_data, work, progress=True,
                                                              input_scale=args.input_scale)
            postprocess = {"class_score_thresholds": list(thresholds)}
            extra = {**extra, "thresholds": {"tune_data": str(args.tune_data), "report": report}}
            print("per-class thresholds: " + ", ".join(f"{r['class']}:{r['threshold']:g}" for r in report))
        card = package_model(args.package, args.name, extra, out_dir=args.out, default=args.default,
                             postprocess=postprocess, input_scale=args.input_scale)
        print(f"packaged {card['name']}: {card['file']} ({card['size_bytes'] / 2**20:.1f} MiB), sha256 {card['sha256']}")
        return 0
    cards = list_models()
    if args.json:
        print(json.dumps(cards, indent=2, default=float))
        return 0
    if not cards:
        print("no packaged models")
        return 0
    for card in cards:
        flag = " (default)" if card.get("default") else ""
        print(f"{card['name']}{flag}")
        print(f"  path     {card['path']}")
        print(f"  sha256   {card['sha256']}")
        if card.get("architecture"):
            print(f"  model    {card['architecture']}")
        scores = card.get("scores") or {}
        for split, s in scores.items():
            if isinstance(s, dict):
                shown = ", ".join(f"{k} {v:.3f}" if k == "mAP50" else f"{k} {100 * v:.1f}%"
                                  for k, v in s.items() if k in ("MOTA", "IDF1", "HOTA", "mAP50")
                                  and isinstance(v, (int, float)))
                print(f"  {split:<8} {shown}")
        speed = card.get("speed") or {}
        if speed.get("kinds"):
            shown = " | ".join(f"{kind} {v['auto_fps']:.1f} fps ({v['auto_engine']})"
                               + (f", {v['fastest_fps']:.1f} ({v['fastest_engine']})"
                                  if v.get("fastest_engine") != v.get("auto_engine") else "")
                               for kind, v in speed["kinds"].items() if v.get("auto_fps") is not None)
            print(f"  speed    {speed.get('frame', '')}, {speed.get('threads', '')} threads, end to end: {shown}")
    return 0

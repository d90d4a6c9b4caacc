"""``mttjdt train``: train MTTJDT on a VisDrone-layout split (``torchrun ... -m mttjdt train`` for DDP)."""

from __future__ import annotations


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "train",
        help="train the MTTJDT network on frame pairs of a VisDrone-layout split",
        description="Train MTTJDT. Configs: 'cpu' (default: AdamW, warm-up + cosine over a time budget, "
        "precision auto -- bf16 where native, else fp32 -- "
        "random crops; for the synthetic benchmark on a CPU) or 'paper' (Adam 5e-5, 50 epochs, step decays), "
        "or a .json/.toml file; --set overrides single fields (e.g. --set max_steps=500 --set "
        "model.get_point=false). Writes RUN_DIR/last.pt (resumable), model.pt, config.json, log.jsonl.",
    )
    p.add_argument("--data", required=True, help="a VisDrone split folder (sequences/ + annotations/)")
    p.add_argument("--out", required=True, help="run folder for checkpoints and logs")
    p.add_argument("--config", default=None, help="named config (cpu, paper) or a .json/.toml file (default: cpu)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field (dotted for nested: loss.weight_reading=plain); repeatable")
    p.add_argument("--resume", action="store_true",
                   help="continue from RUN_DIR/last.pt with its saved config (--set may extend the budget)")
    p.add_argument("--backbone-weights", default=None, metavar="WEIGHTS",
                   help="start the backbone from a torchvision resnet18 ImageNet state-dict file (e.g. "
                   "resnet18-f37072fd.pth; needs model.backbone_width=64) or from an mttjdt checkpoint / packaged "
                   "model name (its backbone.* tensors only); strictly checked")
    p.add_argument("--init-weights", default=None, metavar="WEIGHTS",
                   help="start from these model weights (a checkpoint path or a packaged model name, see `mttjdt "
                   "models`) with a fresh optimizer and schedule: fine-tuning; the model config must match")
    p.add_argument("--prune", action="store_true",
                   help="with --init-weights: the run's model may be narrower (model.backbone_width, "
                   "model.fpn_channels, model.head_convs smaller); the weights are pruned to it first, keeping each "
                   "layer's strongest channels (how the fast packaged model starts)")
    p.add_argument("--eval-data", default=None, metavar="DIR",
                   help="after training, report detection AP50/precision/recall on this held-out split")
    p.add_argument("--eval-frames", type=int, default=0, metavar="N",
                   help="evaluate only the first N frames of each held-out sequence (0 = all)")
    p.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")
    p.set_defaults(run=run)


def run(args) -> int:
    import json
    from pathlib import Path

    from mttjdt.train.config import load_train_config
    from mttjdt.train.loop import train
    from mttjdt.errors import InputError
    from mttjdt.fileio import check_writable

    check_writable(args.out, "dir")
    last = Path(args.out) / "last.pt"
    resuming = bool(args.resume and last.is_file())
    cfg = None if resuming else load_train_config(args.config, args.overrides)
    if args.prune and not args.init_weights:
        raise InputError("--prune needs --init-weights (the wider model to prune)")
    if cfg is not None and args.init_weights:
        import dataclasses

        from mttjdt.model.checkpoint import with_inference_fields_of

        # a fine-tuned model inherits its parent's input scale unless --set model.input_scale=... says otherwise
        explicit = {o.split("=", 1)[0].strip()[len("model."):] for o in args.overrides or [] if o.startswith("model.")}
        cfg = dataclasses.replace(cfg, model=with_inference_fields_of(cfg.model, args.init_weights, keep=explicit))
    if resuming and args.config:
        import warnings

        warnings.warn("--resume continues with the run's saved config; --config is ignored", stacklevel=1)
    summary = train(args.data, args.out, cfg, resume=args.resume, backbone_weights=args.backbone_weights,
                    progress_bar=not args.no_progress, overrides_on_resume=args.overrides if resuming else None,
                    init_weights=args.init_weights, prune=args.prune)
    import os

    if int(os.environ.get("RANK", 0)) == 0:
        print(f"trained {summary['step']} steps in {summary['elapsed_s']:.0f} s; model: {Path(args.out) / 'model.pt'}")
        if args.eval_data:
            from mttjdt.train.detection_eval import evaluate_detections
            from mttjdt.fileio import atomic_write_text
            from mttjdt.model import load_checkpoint

            model, _, _ = load_checkpoint(Path(args.out) / "model.pt")
            metrics = evaluate_detections(model, args.eval_data, max_frames_per_sequence=args.eval_frames)
            atomic_write_text(Path(args.out) / "detection_metrics.json", json.dumps(metrics, indent=2) + "\n")
            print(f"held-out detection: AP50 {metrics['ap50']:.3f} (class-agnostic {metrics['ap50_agnostic']:.3f}), "
                  f"precision {metrics['precision']:.3f}, recall {metrics['recall']:.3f} at score "
                  f"{metrics['score_threshold']}; pair link accuracy {metrics['pair_link_acc']:.3f}")
    return 0

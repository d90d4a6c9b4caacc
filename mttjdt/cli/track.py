"""``mttjdt track``: detect and track, frame by frame, on a VisDrone split, an image folder or a video."""

from __future__ import annotations

import argparse
from pathlib import Path

from mttjdt.errors import InputError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "track",
        help="detect + track frame by frame (torch or ONNX Runtime), write VisDrone result files",
        description=(
            "Streaming MTTJDT: each frame's backbone runs once (its features are cached for the next frame), the "
            "head pairs frames t-1 and t, paired boxes are decoded and soft-NMSed, and ChainingX links them. "
            "Writes <seq>.txt (VisDrone results), <seq>.events.csv (tracker events) and <seq>.dets.npz "
            "(detections, for re-tracking without the network) per sequence into --out; reruns skip finished "
            "sequences unless --overwrite."
        ),
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--data", type=Path, help="a VisDrone split folder (sequences/ [annotations/])")
    src.add_argument("--source", help="your own footage: a folder of images, a video file, a stream URL "
                                      "(rtsp://, http://, ...: passed to OpenCV unchanged) or a camera index (0)")
    p.add_argument("--out", type=Path, required=True, help="output folder for result files")
    p.add_argument("--engine", choices=("auto", "torch", "onnx", "openvino"), default="auto",
                   help="network runtime: auto (default: with --model, openvino where it is installed, else onnx; "
                        "without, torch), torch, onnx (ONNX Runtime) or openvino (OpenVINO; both run an export, "
                        "--model DIR)")
    p.add_argument("--weights", type=Path, help="engine torch: a checkpoint from `mttjdt train` or a packaged model's "
                   "name (`mttjdt models`; default: the default packaged model)")
    p.add_argument("--model", type=Path, help="folder from `mttjdt export` (engines onnx and openvino)")
    p.add_argument("--seq", action="append", default=None, help="only these sequences (repeat or comma-separate)")
    p.add_argument("--preset", choices=("mttjdt", "bytetrack"), default="mttjdt", help="tracker preset")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
                   help="override a setting: tracker.<field>=v, post.<field>=v (e.g. post.nms=hard) or "
                        "model.input_scale=v (resize frames by v before the network; default: the model's)")
    p.add_argument("--no-chain", action="store_true",
                   help="do not give the tracker the paired previous-frame boxes (IoU/Kalman association only)")
    p.add_argument("--device", default="cpu", help="torch device (cpu, cuda, cuda:1)")
    p.add_argument("--providers", default=None,
                   help="onnx engine: comma-separated execution providers (default: best available)")
    p.add_argument("--precision", choices=("auto", "fp32", "bf16", "int8"), default="auto",
                   help="auto (default: decided from this machine -- torch bf16 where bf16 is native, e.g. AMX, "
                        "fp32 where it is emulated, e.g. AVX2-only CPUs; onnx int8 where the export has int8 graphs "
                        "that run accurately here), or fp32, bf16 (torch) or int8 (onnx, `mttjdt export --int8`); "
                        "the first line printed names the choice and why")
    p.add_argument("--threads", type=int, default=None, help="intra-op threads of the runtime")
    p.add_argument("--frame-rate", type=float, default=None,
                   help="frames per second (scales the lost-track buffer); default: the video's or stream's own, "
                        "else 30")
    p.add_argument("--rrd", type=Path, default=None,
                   help="also record a Rerun .rrd while tracking (re-tracks every sequence, finished or not)")
    p.add_argument("--camera-motion", default="auto", metavar="auto|paired|frames|none|FILE",
                   help="where the camera's motion comes from (default auto: a GMC-<seq>.txt in the split's "
                        "camera_motion/ folder -- unless the split is a synthetic benchmark, whose files are the "
                        "true motion -- else the model's paired boxes); paired: the paired boxes (the chain); "
                        "frames: sparse optical flow on the frames; none: no compensation; FILE: a GMC file or a "
                        "folder of GMC-<seq>.txt")
    p.add_argument("--video-out", type=Path, default=None, metavar="FILE.mp4",
                   help="also write an annotated video: every frame with the tracks' boxes, identities and short "
                        "trails (one source: a video, an image folder, a stream, or one --seq of a split)")
    p.add_argument("--online-classes", action="store_true",
                   help="write each result row's class as the tracker's vote had it at that frame (default: every "
                        "row of a track gets the class its whole life voted for)")
    p.add_argument("--overwrite", action="store_true", help="re-track sequences that are already done")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(run=run)


def split_overrides(overrides: list[str]) -> tuple[list[str], list[str], list[str]]:
    """``tracker.x=1`` / ``post.y=2`` / ``model.input_scale=1.5`` -> (tracker, post, model overrides) without their
    prefixes; ``model.`` takes only the inference-only fields (the weights fix the rest)."""
    from mttjdt.model.config import INFERENCE_ONLY_FIELDS

    tracker, post, model = [], [], []
    for o in overrides:
        head, _, rest = o.partition(".")
        if head == "tracker" and rest:
            tracker.append(rest)
        elif head == "post" and rest:
            post.append(rest)
        elif head == "model" and rest.partition("=")[0].strip() in INFERENCE_ONLY_FIELDS:
            model.append(rest)
        else:
            raise InputError(f"--set {o}: expected tracker.<name>=<value>, post.<name>=<value> or "
                             + " or ".join(f"model.{f}=<value>" for f in INFERENCE_ONLY_FIELDS))
    return tracker, post, model


def build_backend(args, model_overrides: list[str] | None = None):
    """The network runtime and its model config (``model_overrides`` applied: inference-only fields such as
    ``input_scale``), from the CLI arguments."""
    backend, model_cfg, identity = _open_backend(args)
    if model_overrides:
        from mttjdt.config import apply_overrides

        model_cfg = apply_overrides(model_cfg, model_overrides)
        backend.model_cfg = model_cfg  # both backends preprocess with their model_cfg
    return backend, model_cfg, identity


def resolve_engine(args) -> str:
    """``--engine auto``: an export (``--model``) runs on OpenVINO where it is installed (on this project's AVX2
    machine it ran the same graphs 1.3x (fp32) to 1.9x (int8) faster than ONNX Runtime, docs/speed.md), else on
    ONNX Runtime; without an export, torch."""
    if args.engine != "auto":
        return args.engine
    if getattr(args, "model", None) is None:
        return "torch"
    from mttjdt.deploy.openvino_backend import openvino_available

    return "openvino" if openvino_available() else "onnx"


def _open_backend(args):
    engine = resolve_engine(args)
    if engine == "torch" and args.precision == "int8":
        raise InputError("--precision int8 runs on the onnx engine: export with `mttjdt export --int8` and pass "
                         "--model DIR")
    if engine == "onnx" and args.precision == "bf16":
        raise InputError("--precision bf16 runs on the torch and openvino engines (the onnx engine runs fp32 or int8)")
    if engine == "torch":
        from mttjdt.infer.stream import TorchBackend
        from mttjdt.model import load_checkpoint
        from mttjdt.model.zoo import default_model_name, resolve_weights

        spec = args.weights if args.weights is not None else default_model_name()
        weights = resolve_weights(spec)  # a path, or a packaged model's name (hash-checked)
        model, model_cfg, extra = load_checkpoint(weights)
        backend = TorchBackend(model, model_cfg, device=args.device, precision=args.precision,
                               threads=args.threads, tuned_postprocess=extra.get("postprocess"))
        return backend, model_cfg, {"weights": str(weights.resolve()), "mtime": weights.stat().st_mtime}
    if args.model is None:
        raise InputError(f"--engine {engine} needs --model DIR (from `mttjdt export`)")
    if engine == "openvino":
        from mttjdt.deploy.openvino_backend import OpenVinoBackend

        backend = OpenVinoBackend(args.model, threads=args.threads, precision=args.precision)
        return backend, backend.model_cfg, {"model": str(Path(args.model).resolve())}
    from mttjdt.deploy.onnx_backend import OnnxBackend

    providers = args.providers.split(",") if args.providers else None
    backend = OnnxBackend(args.model, providers=providers, threads=args.threads, precision=args.precision)
    return backend, backend.model_cfg, {"model": str(Path(args.model).resolve())}


def run(args: argparse.Namespace) -> int:
    from mttjdt.config import apply_overrides
    from mttjdt.infer.stream import OnlineTracker, config_fingerprint, track_sources
    from mttjdt.infer.sources import from_sequence, open_source
    from mttjdt.model import postprocess_config_for
    from mttjdt.tracking import preset

    from mttjdt.fileio import check_writable

    check_writable(args.out, "dir")
    if args.rrd is not None:
        check_writable(args.rrd, "file", what="--rrd")
    if args.video_out is not None:
        check_writable(args.video_out, "file", what="--video-out")
    if args.frame_rate is not None and not args.frame_rate > 0:
        from mttjdt.errors import InputError

        raise InputError(f"--frame-rate: expected > 0, got {args.frame_rate:g}")
    tracker_over, post_over, model_over = split_overrides(args.overrides)
    tracker_cfg = apply_overrides(preset(args.preset), tracker_over)
    # the inputs are opened (and checked) before the model is loaded: a wrong path fails at once
    if args.data is not None:
        from mttjdt.data.visdrone import open_split

        names = [n for s in (args.seq or []) for n in s.split(",") if n] or None
        split = open_split(args.data, require_annotations=False, sequences=names)
        sources = [from_sequence(s) for s in split.sequences]
    else:
        sources = [open_source(args.source)]
    if args.video_out is not None and len(sources) != 1:
        from mttjdt.errors import InputError

        raise InputError(f"--video-out writes one source's video; the split has {len(sources)} sequences: choose one "
                         "with --seq")
    notes = []  # printed after the engine line (the first line of track names the engine)
    for src in sources:
        if src.kind in ("video", "stream"):
            fps = args.frame_rate if args.frame_rate is not None else src.frame_rate
            said = "asked" if args.frame_rate is not None else "the video's" if src.frame_rate else "default"
            notes.append(f"{src.name}: {fps or 30:g} frames per second ({said})")

    camera_motion, tracker_cfg = _camera_motion_plan(args, sources, tracker_cfg, notes)

    backend, model_cfg, identity = build_backend(args, model_over)
    print(backend.choice.line(), flush=True)
    for line in notes:
        print(line, flush=True)
    post_cfg = apply_overrides(postprocess_config_for(model_cfg, tuned=getattr(backend, "tuned_postprocess", None)),
                               post_over)

    online = OnlineTracker(backend, post_cfg, tracker_cfg, use_chain=not args.no_chain,
                           frame_rate=args.frame_rate or 30)
    fingerprint = config_fingerprint(model_cfg, post_cfg, tracker_cfg,
                                     extra={**identity, "engine": backend.choice.label,
                                            "chain": not args.no_chain, "camera_motion": args.camera_motion,
                                            "class_by_track": not args.online_classes})
    hooks, recorder, video = [], None, None
    if args.rrd is not None:
        from viewer import LiveRecorder  # only viewer/ imports rerun

        recorder = LiveRecorder(args.rrd)
        hooks.append(recorder.on_frame)
    if args.video_out is not None:
        from mttjdt.infer.annotate import VideoAnnotator

        video = VideoAnnotator(args.video_out, args.frame_rate or sources[0].frame_rate or 30.0)
        hooks.append(video.on_frame)

    def on_frame(src, image, out):
        for hook in hooks:
            hook(src, image, out)

    redo = args.overwrite or args.rrd is not None or args.video_out is not None  # a hook needs every frame
    try:
        written = track_sources(sources, online, args.out, fingerprint, overwrite=redo, progress=not args.no_progress,
                                on_frame=on_frame if hooks else None, frame_rate=args.frame_rate,
                                camera_motion=camera_motion, class_by_track=not args.online_classes)
    except BaseException:
        if video is not None:
            video.abort()
        raise
    finally:
        if recorder is not None:
            recorder.close()
    print(f"tracked {len(written)} sequence(s) -> {args.out}")
    if args.rrd is not None:
        print(f"recording: {args.rrd}")
    if video is not None and video.close() is not None:
        print(f"video: {args.video_out} ({video.frames} frames at {video.fps:g} fps)")
    return 0


def _camera_motion_plan(args, sources, tracker_cfg, notes: list[str]):
    """``(camera_motion(source) -> (per-frame callable or None, label), tracker_cfg)`` of ``--camera-motion``, every
    motion file read (strictly) before the model is loaded; each source's choice appended to ``notes``."""
    import dataclasses

    import numpy as np

    from mttjdt.data.camera_motion import read_gmc_frames
    from mttjdt.errors import InputError

    choice = args.camera_motion
    named = choice in ("auto", "paired", "frames", "none")
    if choice == "none":
        tracker_cfg = dataclasses.replace(tracker_cfg, detection_motion=False,
                                          chain_mode="max" if tracker_cfg.chain_mode == "motion" else
                                          tracker_cfg.chain_mode)
    plans: dict[str, tuple] = {}  # source name -> (per-frame callable or None, label, why)
    for src in sources:
        # a split sequence: <split>/sequences/<seq>/<frame>
        root = Path(src.sequence.image_paths[0]).parents[2] if src.kind == "sequence" else None
        synthetic = root is not None and (root / "synth_manifest.json").is_file()
        file, why = None, ""
        if not named:
            path = Path(choice)
            file = path / f"GMC-{src.name}.txt" if path.is_dir() else path
            if not file.is_file():
                raise InputError(f"--camera-motion: no motion file for sequence {src.name}", file)
        elif choice == "auto" and root is not None and (root / "camera_motion" / f"GMC-{src.name}.txt").is_file():
            if synthetic:  # the benchmark's own files are the true motion: an oracle, never taken unasked
                why = " (the synthetic benchmark's true motion is used only when asked: --camera-motion DIR)"
            else:
                file = root / "camera_motion" / f"GMC-{src.name}.txt"
        if file is not None:
            if src.num_frames is None:
                raise InputError("--camera-motion FILE needs a source of known length (a split, images, a video)",
                                 file)
            affines = read_gmc_frames(file, src.num_frames, length_known=True)  # (n, 2, 3)
            plans[src.name] = (lambda t, img, a=affines: a[t - 1], f"file {file}", "")
        elif choice == "frames":
            from mttjdt.tracking.frame_motion import SparseFlowMotion

            def flow(t, img, est=SparseFlowMotion()):
                if t == 1:
                    est.reset()
                return est(np.ascontiguousarray(img[..., ::-1]))  # RGB -> BGR, as OpenCV reads frames
            plans[src.name] = (flow, "frames", " (sparse optical flow)")
        elif choice == "none":
            plans[src.name] = (None, "none", "")
        else:
            plans[src.name] = (None, "paired boxes", why)
    lines = {f"{label}{why}" for _, label, why in plans.values()}
    if len(lines) == 1:
        notes.append(f"camera motion: {next(iter(lines))}")
    else:
        notes.extend(f"{name}: camera motion: {label}{why}" for name, (_, label, why) in plans.items())
    return (lambda src: plans[src.name][:2]), tracker_cfg

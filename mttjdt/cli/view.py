"""``mttjdt view``: a Rerun recording of one tracked sequence, saved as ``.rrd`` or opened in a viewer.

Reads ``RES_DIR/<seq>.txt`` (VisDrone results), and when present ``RES_DIR/<seq>.events.csv`` (tracker events,
or ``--events FILE``) and ``RES_DIR/<seq>.dets.npz`` (paired detections). With ground truth in ``--data`` the
evaluator's per-frame events (FP, misses, ID switches) are recorded too. ``--all`` records every sequence that
has a result file, one Rerun recording each, into one ``.rrd``. Where it goes:

- ``--rrd FILE``: saved there (open it later with ``rerun FILE``, or ``mttjdt view ... --web``);
- ``--web``: served by Rerun's web viewer on 127.0.0.1 (``--port``, ``--grpc-port``) until Ctrl-C or SIGTERM;
- neither: streamed to the native Rerun viewer (needs a display).

Imports of ``viewer`` (and so of ``rerun``) happen inside :func:`run` only.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import warnings
from pathlib import Path

from mttjdt.errors import InputError

DEFAULT_WEB_PORT = 9090
DEFAULT_GRPC_PORT = 9877


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "view",
        help="record a tracked sequence for the Rerun viewer (save .rrd, native viewer, or web viewer)",
        description=__doc__.split("\n\n")[0].replace("``", ""),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--data", type=Path, help="VisDrone split folder (sequences/, annotations/)")
    src.add_argument("--source", type=Path,
                     help="the video file or image folder a run of `mttjdt track --source` was made from (no ground "
                          "truth: tracks, events and detections only)")
    p.add_argument("--pred", required=True, type=Path, help="folder of result files <seq>.txt (mttjdt track --out)")
    p.add_argument("--seq", help="sequence name (default: the first sequence with a result file)")
    p.add_argument("--all", action="store_true",
                   help="every sequence with a result file, one recording each, in one .rrd (needs --rrd or --web)")
    p.add_argument("--rrd", type=Path, help="save the recording to this .rrd file")
    p.add_argument("--events", type=Path, help="tracker events CSV (default: RES_DIR/<seq>.events.csv if present)")
    p.add_argument("--dets", type=Path, help="detection cache .npz (default: RES_DIR/<seq>.dets.npz if present)")
    p.add_argument("--causes", type=Path, metavar="ERRORS_CSV",
                   help="errors.csv of `mttjdt analyze --errors`: one entity per cause of error (video/causes/...)")
    p.add_argument("--no-eval", action="store_true", help="do not record the evaluator's FP / miss / IDSW events")
    p.add_argument("--protocol", default="visdrone", choices=("visdrone", "mot"), help="evaluation rules (errors)")
    p.add_argument("--classes", default="all", choices=("all", "challenge"), help="evaluated class set (errors)")
    p.add_argument("--max-frames", type=int, help="record at most this many frames from the first")
    p.add_argument("--max-image-side", type=int, help="downscale frames to this longer side (0 = full size)")
    p.add_argument("--jpeg-quality", type=int, help="JPEG quality 1..100 of the stored frames")
    p.add_argument("--raw-images", action="store_true", help="store frames uncompressed (large)")
    p.add_argument("--web", action="store_true", help="serve the web viewer on 127.0.0.1 (until Ctrl-C)")
    p.add_argument("--port", type=int, default=DEFAULT_WEB_PORT, help=f"web viewer port (default {DEFAULT_WEB_PORT})")
    p.add_argument("--grpc-port", type=int, default=DEFAULT_GRPC_PORT,
                   help=f"port of the web viewer's data server (default {DEFAULT_GRPC_PORT})")
    p.set_defaults(run=run)


def _pick_sequence(split, pred: Path, name: str | None):
    if name is not None:
        try:
            return split[name]
        except KeyError:
            raise InputError(f"no sequence {name!r} in the split; have {', '.join(split.names)}", split.root) from None
    for seq in split.sequences:
        if (pred / f"{seq.name}.txt").is_file():
            return seq
    raise InputError(f"no result file <seq>.txt for any of the split's sequences ({', '.join(split.names)})", pred)


def _eval_events(seq, result_rows, protocol: str, classes: str):
    """The evaluator's per-frame events, or None (with a warning) when the evaluator is not available."""
    try:
        from mttjdt.eval import event_log
    except ImportError:
        warnings.warn("mttjdt.eval.event_log is not available: FP / miss / IDSW are not recorded", stacklevel=2)
        return None
    from mttjdt.data.visdrone import read_annotation_rows

    gt_rows = read_annotation_rows(seq.annotation_path, allow_empty=True)
    return event_log(gt_rows, result_rows, seq.width, seq.height, protocol=protocol, classes=classes)


def _has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _load_inputs(args, seq):
    """Result rows, tracker events, detection cache and evaluator events of one sequence."""
    import pandas as pd

    from mttjdt.data.visdrone import read_result_rows

    rows = read_result_rows(args.pred / f"{seq.name}.txt")  # (M, 10)
    events_path = (args.events if not args.all else None) or (args.pred / f"{seq.name}.events.csv")
    events = None
    if (args.events is not None and not args.all) or events_path.is_file():
        if not events_path.is_file():
            raise InputError("tracker events file not found", events_path)
        try:
            events = pd.read_csv(events_path)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise InputError(f"not a tracker events CSV: {exc}", events_path) from None
        missing = {"frame", "track_id", "kind"} - set(events.columns)
        if missing:
            raise InputError(f"tracker events CSV lacks columns {sorted(missing)}", events_path)

    dets_path = (args.dets if not args.all else None) or (args.pred / f"{seq.name}.dets.npz")
    dets = None
    if (args.dets is not None and not args.all) or dets_path.is_file():
        from mttjdt.infer.stream import load_detection_cache

        if not dets_path.is_file():
            raise InputError("detection cache not found", dets_path)
        dets = load_detection_cache(dets_path)

    eval_events = None
    if not args.no_eval and seq.annotation_path is not None:
        eval_events = _eval_events(seq, rows, args.protocol, args.classes)
    return rows, events, dets, eval_events


def run(args) -> int:
    from mttjdt.data.visdrone import open_split
    from mttjdt.fileio import check_writable

    if args.rrd is not None:
        check_writable(args.rrd, "file", what="--rrd")
    if not args.pred.is_dir():
        raise InputError("expected a folder of result files (mttjdt track --out)", args.pred)
    causes = None
    if args.causes is not None:
        import pandas as pd

        try:
            causes = pd.read_csv(args.causes)
        except (OSError, ValueError) as exc:
            raise InputError(f"cannot read the errors table: {exc}", args.causes) from None
        need = {"sequence", "frame", "kind", "cause", "x1", "y1", "x2", "y2"}
        if not need <= set(causes.columns):
            raise InputError(f"expected analyze --errors' errors.csv (columns {sorted(need)})", args.causes)
    if args.source is not None:
        from mttjdt.infer.sources import FootageSequence

        if args.all or args.seq is not None:
            raise InputError("--source is one video or image folder: --all and --seq are for --data")
        footage = FootageSequence(args.source)
        if not (args.pred / f"{footage.name}.txt").is_file():
            raise InputError(f"no result file {footage.name}.txt for this footage (mttjdt track --source "
                             f"{args.source} --out {args.pred})", args.pred)
        split, sequences = None, [footage]
    else:
        split = open_split(args.data, require_annotations=False, check_frame_sizes=False)
    if split is None:
        pass
    elif args.all:
        if args.seq is not None:
            raise InputError("--all and --seq exclude each other")
        if args.rrd is None and not args.web:
            raise InputError("--all needs --rrd FILE or --web")
        sequences = [s for s in split.sequences if (args.pred / f"{s.name}.txt").is_file()]
        if not sequences:
            _pick_sequence(split, args.pred, None)  # raises the "no result file" error
    else:
        sequences = [_pick_sequence(split, args.pred, args.seq)]

    import viewer

    overrides = {}
    if args.max_frames is not None:
        overrides["max_frames"] = args.max_frames
    if args.max_image_side is not None:
        overrides["max_image_side"] = args.max_image_side
    if args.jpeg_quality is not None:
        overrides["jpeg_quality"] = args.jpeg_quality
    if args.raw_images:
        overrides["image_encoding"] = "raw"
    try:
        config = viewer.ViewerConfig(**overrides)
    except ValueError as exc:
        raise InputError(str(exc)) from None

    if args.rrd is None and not args.web:
        if not _has_display():
            raise InputError("no display for the native viewer: pass --rrd FILE to save, or --web for the web viewer")
        target = "spawn"
    elif args.rrd is not None:
        target = args.rrd
    else:
        target = Path(tempfile.mkdtemp(prefix="mttjdt-view-")) / f"{sequences[0].name}.rrd"

    parts = []
    for i, seq in enumerate(sequences):
        rows, events, dets, eval_events = _load_inputs(args, seq)
        seq_target = target
        if len(sequences) > 1:
            seq_target = Path(target).with_name(f".{Path(target).name}.part{i}")
            parts.append(seq_target)
        seq_causes = causes[causes["sequence"] == seq.name] if causes is not None else None
        viewer.record_sequence(seq_target, seq, rows, events_df=events, eval_events_df=eval_events, dets=dets,
                               config=config, error_causes_df=seq_causes)
        n_frames = min(seq.num_frames, config.max_frames or seq.num_frames)
        where = "native viewer" if target == "spawn" else str(target)
        print(f"{seq.name}: {n_frames} frames, {len(rows)} track boxes -> {where}")
    path = None if target == "spawn" else Path(target)
    if parts:
        viewer.merge_rrds(parts, path)
        for p in parts:
            p.unlink(missing_ok=True)
    if path is not None:
        print(f"recording: {path} ({path.stat().st_size / 2**20:.1f} MiB, {len(sequences)} sequence(s))")
    if args.web:
        try:
            server = viewer.serve_web(path, web_port=args.port, grpc_port=args.grpc_port)
        except (RuntimeError, TimeoutError, FileNotFoundError) as exc:
            raise InputError(f"cannot start the web viewer: {exc}") from None
        _serve_until_interrupted(server)
    return 0


def _serve_until_interrupted(server) -> None:
    """Wait on the web viewer until Ctrl-C or SIGTERM, then stop it (its process group, children included).

    The handlers are installed explicitly: a process started with SIGINT ignored (a background job of a
    non-interactive shell, some CI runners) would otherwise never see Ctrl-C, and SIGTERM would leave the viewer,
    which runs in its own session, behind.
    """
    import signal

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:  # the announcement inside the try: a signal right after it still stops the server
        print(f"web viewer: {server.url}  (bound to 127.0.0.1; Ctrl-C to stop)", flush=True)
        server.process.wait()
    except KeyboardInterrupt:
        pass
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        server.stop()

"""Streaming inference: frames in, tracks out — the one place where the model and the tracker meet.

Per frame (the paper's Algorithm 1):

1. ``backend.extract(frame_t)``: ResNet-18 + FPN features of the new frame, computed **once** and kept in the
   feature cache for the next frame (the Memory Sharing Mechanism). The first frame is paired with itself.
2. ``backend.head(features_{t-1}, features_t)``: raw class, ID-verification and paired-regression maps.
3. ``decode_paired`` (numpy): paired boxes ``(N, 2, 4)`` in original-image pixels, soft-NMS or NMS.
4. ``ChainingXTracker.update(boxes_t, scores, classes, prev_boxes_xyxy=boxes_{t-1})``: tracks of frame t.

A backend is anything with ``prepare``, ``extract``, ``head`` and ``locations`` (:class:`TorchBackend` here; the
ONNX Runtime backend lives in :mod:`mttjdt.deploy.onnx_backend`), so the deployed path runs the very same
decoding and tracking code as the torch path.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Protocol

import numpy as np

from mttjdt.config import to_dict
from mttjdt.infer.sources import FrameSource
from mttjdt.fileio import atomic_write, atomic_write_text

__all__ = [
    "Backend",
    "TorchBackend",
    "OnlineTracker",
    "FrameOutput",
    "track_source",
    "track_sources",
    "save_detection_cache",
    "load_detection_cache",
    "retrack_cache",
]


class Backend(Protocol):
    """What the streaming tracker needs from a network runtime."""

    name: str

    def prepare(self, image_rgb: np.ndarray) -> tuple[Any, Any]:
        """Image ``(H, W, 3)`` uint8 RGB -> (network input, meta to map boxes back)."""

    def extract(self, x: Any) -> Any:
        """One frame's backbone + FPN features (opaque to the caller, cached for the next frame)."""

    def head(self, feats_prev: Any, feats_cur: Any) -> dict[str, np.ndarray]:
        """Raw head outputs for one pair, batch dimension removed, as numpy arrays."""

    def locations(self, x: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(L, 2)`` xy of every output location and ``(L,)`` its stride, for input ``x``."""


class TorchBackend:
    """The torch model as a backend: eager, in the precision this machine runs best (``precision="auto"``: bf16
    autocast where bf16 is native, fp32 where it is emulated; :mod:`mttjdt.precision`) or the one asked
    for (``"fp32"``, ``"bf16"``). ``choice`` says which and why."""

    name = "torch"

    def __init__(self, model, model_cfg, device: str = "cpu", precision: str = "auto", threads: int | None = None,
                 tuned_postprocess: dict | None = None, fold_bn: bool = True, channels_last: bool | None = None):
        """``precision``: ``auto``, ``fp32`` or ``bf16`` (see :func:`mttjdt.precision.choose_torch`).
        ``tuned_postprocess``: PostprocessConfig fields stored with the weights (a checkpoint's
        ``extra["postprocess"]``), for ``postprocess_config_for(model_cfg, tuned=backend.tuned_postprocess)``.
        ``fold_bn``: run a copy of the model with the backbone's BatchNorms folded into its convolutions
        (:mod:`mttjdt.model.fusion`: the same function, ~12% less backbone time on the CPU); False runs ``model``
        itself (put in eval mode). ``channels_last``: run the network in the NHWC memory layout; None = on the CPU
        always (bf16 and fp32: oneDNN's NHWC kernels measured faster on both CPU kinds, most for narrow models,
        docs/speed.md), on CUDA for bf16 only."""
        import torch

        if threads:
            torch.set_num_threads(int(threads))
        self._torch = torch
        from mttjdt.precision import choose_torch

        self.choice = choose_torch(precision, model, model_cfg, device=device)
        bf16 = self.choice.bf16
        if fold_bn:
            from mttjdt.model.fusion import fold_batchnorm

            model = fold_batchnorm(model)[0]
        self.model = model.eval().to(device)
        if channels_last is None:
            channels_last = bf16 or not str(device).startswith("cuda")
        self.channels_last = bool(channels_last)
        if self.channels_last:
            # inference only: channels_last slows CPU training (not used there)
            self.model = self.model.to(memory_format=torch.channels_last)
        self.model_cfg = model_cfg
        self.tuned_postprocess = dict(tuned_postprocess or {})
        self.device = device
        self.bf16 = bf16
        self._loc_cache: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    def _ctx(self):
        torch = self._torch
        if self.bf16:
            return torch.autocast(device_type=self.device.split(":")[0], dtype=torch.bfloat16)
        import contextlib

        return contextlib.nullcontext()

    def prepare(self, image_rgb):
        from mttjdt.model import preprocess_frame

        x, meta = preprocess_frame(image_rgb, self.model_cfg, channels_last=self.channels_last)  # NHWC: no copy
        return x.to(self.device), meta

    def extract(self, x):
        with self._torch.inference_mode(), self._ctx():
            return self.model.extract(x)

    def head(self, feats_prev, feats_cur):
        with self._torch.inference_mode(), self._ctx():
            raw = self.model.head(feats_prev, feats_cur)
        return {k: v[0].float().cpu().numpy() for k, v in raw.items() if v is not None}

    def locations(self, x):
        hw = tuple(int(s) for s in x.shape[-2:])
        if hw not in self._loc_cache:
            self._loc_cache[hw] = self.model.locations(hw)
        return self._loc_cache[hw]


@dataclass
class FrameOutput:
    """What one streaming step produced."""

    frame: int
    detections: Any  # PairedDetections: boxes_xyxy (N, 2, 4), scores (N,), classes (N,), id_scores (N,)
    tracks: Any  # FrameTracks: ids (K,), boxes_xyxy (K, 4), scores (K,), classes (K,), events
    timings_ms: dict[str, float] = field(default_factory=dict)


class OnlineTracker:
    """Detect and track one stream frame by frame, with the feature cache of the previous frame.

    ``use_chain``: hand the detections' paired previous-frame boxes to the tracker (the node chain); False
    tracks on the current-frame boxes alone. ``extract_calls`` counts backbone runs (one per frame).
    """

    def __init__(self, backend: Backend, post_cfg, tracker_cfg, use_chain: bool = True, frame_rate: float = 30):
        from mttjdt.tracking import ChainingXTracker

        self.backend = backend
        self.post_cfg = post_cfg
        self.tracker_cfg = tracker_cfg
        self.use_chain = use_chain
        self.tracker = ChainingXTracker(tracker_cfg, frame_rate=frame_rate)
        self.frame_rate = float(frame_rate)
        #: ``(frame, image_rgb) -> (2, 3) affine or None``: the camera's motion into each frame from another source
        #: than the paired boxes (a motion file, the frames' optical flow); None = the tracker reads its own.
        self.camera_motion = None
        self.extract_calls = 0
        self._prev_feats = None
        self._prev_shape: tuple[int, ...] | None = None
        self._frame = 0

    def reset(self, frame_rate: float | None = None) -> None:
        """Forget the cached features and all tracks (start of a new stream); ``frame_rate``: the new stream's
        (the tracker's lost-track buffer is in frames), None keeps the current one."""
        if frame_rate is not None and float(frame_rate) != self.frame_rate:
            from mttjdt.tracking import ChainingXTracker

            self.frame_rate = float(frame_rate)
            self.tracker = ChainingXTracker(self.tracker_cfg, frame_rate=self.frame_rate)
        self.tracker.reset()
        self._prev_feats = None
        self._prev_shape = None
        self._frame = 0

    def detect(self, image_rgb: np.ndarray) -> tuple[Any, dict[str, float]]:
        """Run the network on the new frame paired with the cached previous one; update the cache."""
        from mttjdt.model.postprocess import decode_paired

        timings = {}
        t0 = time.perf_counter()
        x, meta = self.backend.prepare(image_rgb)
        tp = time.perf_counter()
        feats = self.backend.extract(x)
        self.extract_calls += 1
        t1 = time.perf_counter()
        if self._prev_feats is None or self._prev_shape != tuple(image_rgb.shape):
            prev = feats  # the first frame (or a size change) is paired with itself
        else:
            prev = self._prev_feats
        raw = self.backend.head(prev, feats)
        t2 = time.perf_counter()
        points, strides = self.backend.locations(x)
        dets = decode_paired(raw, points, strides, self.post_cfg, meta)
        t3 = time.perf_counter()
        self._prev_feats = feats
        self._prev_shape = tuple(image_rgb.shape)
        timings.update(preprocess=(tp - t0) * 1e3, backbone=(t1 - tp) * 1e3, head=(t2 - t1) * 1e3,
                       decode=(t3 - t2) * 1e3)
        return dets, timings

    def step(self, image_rgb: np.ndarray) -> FrameOutput:
        """Detect on the new frame and advance the tracker by one frame."""
        self._frame += 1
        dets, timings = self.detect(image_rgb)
        t0 = time.perf_counter()
        affine = self.camera_motion(self._frame, image_rgb) if self.camera_motion is not None else None
        tracks = _update_tracker(self.tracker, dets, self.use_chain, affine)
        timings["tracker"] = (time.perf_counter() - t0) * 1e3
        return FrameOutput(self._frame, dets, tracks, timings)


def _update_tracker(tracker, dets, use_chain: bool, camera_affine=None):
    boxes = dets.boxes_xyxy  # (N, 2, 4)
    prev = boxes[:, 0, :] if use_chain else None  # (N, 4) paired box in frame t-1
    return tracker.update(boxes[:, 1, :], dets.scores, dets.classes, prev_boxes_xyxy=prev,
                          camera_affine=camera_affine)


def prefetched(frames: Iterable) -> Iterator[tuple[Any, float]]:
    """``(item, wait_s)`` for each item of ``frames``, the next one read by a thread while the caller works on the
    current one (image decoding releases the GIL); ``wait_s`` is how long the caller waited for it: the part of
    reading that the overlap did not hide."""
    from concurrent.futures import ThreadPoolExecutor

    it = iter(frames)
    done = object()
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="mttjdt-read") as pool:
        fut = pool.submit(next, it, done)
        while True:
            t0 = time.perf_counter()
            item = fut.result()
            wait = time.perf_counter() - t0
            if item is done:
                return
            fut = pool.submit(next, it, done)
            yield item, wait


def track_source(
    source: FrameSource,
    online: OnlineTracker,
    progress: bool = True,
    prefetch: bool = True,
    frame_rate: float | None = None,
) -> Iterator[tuple[np.ndarray, FrameOutput]]:
    """Yield ``(image_rgb, FrameOutput)`` per frame of ``source``, resetting the tracker first (at ``frame_rate``
    when given). ``prefetch``: read the next frame in a thread while this one runs through the network
    (:func:`prefetched`); the frame's ``timings_ms["read"]`` is then the wait for it, else the whole read."""
    from tqdm.auto import tqdm

    online.reset(frame_rate)
    frames = tqdm(source, total=source.num_frames, desc=source.name, disable=not progress, leave=False)
    if prefetch:
        items = prefetched(frames)
    else:
        def timed():
            it = iter(frames)
            while True:
                t0 = time.perf_counter()
                try:
                    item = next(it)
                except StopIteration:
                    return
                yield item, time.perf_counter() - t0
        items = timed()
    for (_, image), wait in items:
        out = online.step(image)
        out.timings_ms["read"] = wait * 1e3
        yield image, out


@dataclass
class SequenceRun:
    """Everything tracking one sequence produced (kept in memory until written atomically)."""

    name: str
    frames: list[int] = field(default_factory=list)
    ids: list[np.ndarray] = field(default_factory=list)
    boxes_xyxy: list[np.ndarray] = field(default_factory=list)
    scores: list[np.ndarray] = field(default_factory=list)
    classes: list[np.ndarray] = field(default_factory=list)
    det_frames: list[int] = field(default_factory=list)
    dets: list[Any] = field(default_factory=list)
    events: list[Any] = field(default_factory=list)
    timings: list[dict[str, float]] = field(default_factory=list)

    def add(self, out: FrameOutput) -> None:
        tr = out.tracks
        k = len(tr.ids)
        self.frames.append(np.full(k, out.frame, dtype=np.int64))
        self.ids.append(np.asarray(tr.ids, dtype=np.int64))
        self.boxes_xyxy.append(np.asarray(tr.boxes_xyxy, dtype=np.float64).reshape(k, 4))  # (K, 4)
        self.scores.append(np.asarray(tr.scores, dtype=np.float64))
        self.classes.append(np.asarray(tr.classes, dtype=np.int64))
        self.det_frames.append(out.frame)
        self.dets.append(out.detections)
        self.events.extend(tr.events)
        self.timings.append(out.timings_ms)

    def write(self, out_dir: Path, save_dets: bool = True, class_by_track: bool = True) -> Path:
        """Write ``<name>.txt`` (VisDrone results), ``<name>.events.csv`` and (``save_dets``) the detection cache.
        ``class_by_track``: every row of a track gets the class its whole life voted for
        (:func:`~mttjdt.tracking.relabel.relabel_by_track`; a finding on the sweeps' held-out splits,
        docs/class_by_track/); False keeps each row's class as the online vote had it at that frame."""
        from mttjdt.data.visdrone import write_results
        from mttjdt.tracking import events_to_frame
        from mttjdt.tracking.relabel import relabel_by_track

        out_dir.mkdir(parents=True, exist_ok=True)
        cat = (lambda xs, shape: np.concatenate(xs) if xs else np.zeros(shape))
        path = out_dir / f"{self.name}.txt"
        ids, scores, classes = cat(self.ids, (0,)), cat(self.scores, (0,)), cat(self.classes, (0,))
        if class_by_track:
            classes = relabel_by_track(ids, classes, scores)
        write_results(path, cat(self.frames, (0,)), ids, cat(self.boxes_xyxy, (0, 4)), scores, classes)
        with atomic_write(out_dir / f"{self.name}.events.csv") as fh:
            events_to_frame(self.events).to_csv(fh, index=False)
        if save_dets:
            save_detection_cache(out_dir / f"{self.name}.dets.npz", self.det_frames, self.dets)
        return path


def save_detection_cache(path: Path, frames: list[int], dets: list[Any]) -> None:
    """Store per-frame paired detections so trackers can be re-run without the network.

    Arrays: ``frame`` (D,), ``boxes_xyxy`` (D, 2, 4), ``scores`` (D,), ``classes`` (D,), ``id_scores`` (D,) and
    ``frames`` (F,) — every frame that was processed, including those without detections.
    """
    counts = [len(d.scores) for d in dets]
    frame_col = np.repeat(np.asarray(frames, dtype=np.int64), counts)
    boxes = np.concatenate([d.boxes_xyxy for d in dets]) if dets else np.zeros((0, 2, 4))
    scores = np.concatenate([d.scores for d in dets]) if dets else np.zeros(0)
    classes = np.concatenate([d.classes for d in dets]) if dets else np.zeros(0, dtype=np.int64)
    id_scores = np.concatenate([getattr(d, "id_scores", np.ones(len(d.scores))) for d in dets]) if dets else np.zeros(0)
    with atomic_write(path, "wb") as fh:
        np.savez_compressed(
            fh, frame=frame_col, boxes_xyxy=boxes.reshape(-1, 2, 4), scores=scores, classes=classes,
            id_scores=id_scores, frames=np.asarray(frames, dtype=np.int64),
        )


@dataclass(frozen=True)
class CachedDetections:
    """Paired detections of one frame read back from a cache."""

    boxes_xyxy: np.ndarray  # (N, 2, 4)
    scores: np.ndarray  # (N,)
    classes: np.ndarray  # (N,)
    id_scores: np.ndarray  # (N,)


def load_detection_cache(path: str | Path) -> list[tuple[int, CachedDetections]]:
    """Read a cache written by :func:`save_detection_cache`: ``[(frame, CachedDetections), ...]`` in frame order."""
    from mttjdt.errors import InputError

    try:
        z = np.load(path)
        frame, boxes, scores = z["frame"], z["boxes_xyxy"], z["scores"]
        classes, id_scores, frames = z["classes"], z["id_scores"], z["frames"]
    except (OSError, KeyError, ValueError) as exc:
        raise InputError(f"not a detection cache written by mttjdt track: {exc}", path) from None
    # rows are stored in frame order: slice each frame's block instead of masking all rows once per frame
    order = np.argsort(frame, kind="stable")
    frame, boxes, scores = frame[order], boxes[order], scores[order]
    classes, id_scores = classes[order], id_scores[order]
    starts = np.searchsorted(frame, frames, side="left")
    ends = np.searchsorted(frame, frames, side="right")
    return [(int(t), CachedDetections(boxes[a:b], scores[a:b], classes[a:b], id_scores[a:b]))
            for t, a, b in zip(frames, starts, ends)]


def retrack_cache(cache: list[tuple[int, CachedDetections]], tracker_cfg, use_chain: bool = True,
                  frame_rate: int = 30) -> tuple[np.ndarray, list[Any]]:
    """Run a tracker over cached detections: returns result rows ``(M, 8)`` (frame, id, x1, y1, x2, y2, score,
    category) and the tracker's events. Cheap: no network involved (the tracker-level ablation)."""
    from mttjdt.tracking import ChainingXTracker

    tracker = ChainingXTracker(tracker_cfg, frame_rate=frame_rate)
    rows, events = [], []
    for t, dets in cache:
        tr = _update_tracker(tracker, dets, use_chain)
        k = len(tr.ids)
        r = np.empty((k, 8))  # (K, 8)
        r[:, 0] = t
        r[:, 1] = tr.ids
        r[:, 2:6] = np.asarray(tr.boxes_xyxy).reshape(k, 4)
        r[:, 6] = tr.scores
        r[:, 7] = tr.classes
        rows.append(r)
        events.extend(tr.events)
    return (np.concatenate(rows) if rows else np.zeros((0, 8))), events


def config_fingerprint(*cfgs: Any, extra: dict | None = None) -> str:
    """A short stable hash of configs (and e.g. the checkpoint's identity) to decide whether outputs are stale."""
    blob = json.dumps([to_dict(c) if hasattr(c, "__dataclass_fields__") else c for c in cfgs] + [extra or {}],
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def track_sources(
    sources: Iterable[FrameSource],
    online: OnlineTracker,
    out_dir: str | Path,
    fingerprint: str,
    save_dets: bool = True,
    overwrite: bool = False,
    progress: bool = True,
    on_frame: Callable[[FrameSource, np.ndarray, FrameOutput], None] | None = None,
    frame_rate: float | None = None,
    camera_motion: Callable[[FrameSource], tuple[Callable | None, str]] | None = None,
    class_by_track: bool = True,
) -> dict[str, Path]:
    """Track every source, writing ``<name>.txt`` (VisDrone results), ``<name>.events.csv`` and
    ``<name>.dets.npz`` into ``out_dir``, each atomically.

    Resumable: ``out_dir/manifest.json`` records each finished sequence with ``fingerprint``; a rerun with the
    same fingerprint skips finished sequences (``overwrite`` forces a rerun); it also keeps each sequence's median
    per-frame timings and the backend's engine choice (``engine``). ``on_frame`` is called for every frame (e.g.
    to log to a Rerun recording). ``frame_rate``: the tracker's frame rate for every source; None = each source's
    own (a video's), else the tracker's; recorded per sequence in the manifest (``frame_rate``, ``frame_rate_from``).
    ``camera_motion(source) -> (per-frame motion callable or None, label)``: where each source's camera motion comes
    from (:attr:`OnlineTracker.camera_motion`), the label recorded in the manifest (``camera_motion``).
    ``class_by_track``: the result files' classes voted over each track's whole life (:meth:`SequenceRun.write`).
    """
    from tqdm.auto import tqdm

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest_path = out_dir / "manifest.json"
    try:
        manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    except (OSError, ValueError):
        manifest = {}
    if not isinstance(manifest, dict) or manifest.get("fingerprint") != fingerprint \
            or not isinstance(manifest.get("done"), dict):
        manifest = {"fingerprint": fingerprint, "done": {}}
    written: dict[str, Path] = {}
    sources = list(sources)
    for src in tqdm(sources, desc="sequences", disable=not progress or len(sources) < 2):
        path = out_dir / f"{src.name}.txt"
        if not overwrite and src.name in manifest["done"] and path.is_file():
            written[src.name] = path
            continue
        # the tracker's frame rate: the one asked for, else the source's own (a video's), else the tracker's
        fps = frame_rate if frame_rate is not None else (src.frame_rate or online.frame_rate)
        motion_label = "paired boxes"
        online.camera_motion = None
        if camera_motion is not None:
            online.camera_motion, motion_label = camera_motion(src)
        run = SequenceRun(src.name)
        for image, out in track_source(src, online, progress=progress, frame_rate=fps):
            run.add(out)
            if on_frame is not None:
                on_frame(src, image, out)
        written[src.name] = run.write(out_dir, save_dets=save_dets, class_by_track=class_by_track)
        ms = {k: float(np.median([t[k] for t in run.timings])) for k in run.timings[0]} if run.timings else {}
        manifest["done"][src.name] = {"frames": len(run.det_frames), "median_ms": ms, "frame_rate": fps,
                                      "frame_rate_from": ("asked" if frame_rate is not None else
                                                          "the video" if src.frame_rate else "default"),
                                      "camera_motion": motion_label}
        choice = getattr(online.backend, "choice", None)
        if choice is not None:  # the engine and precision that ran, and why (mttjdt.precision)
            manifest["engine"] = choice.to_dict()
        atomic_write_text(manifest_path, json.dumps(manifest, indent=2))
    return written

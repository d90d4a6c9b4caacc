"""Speed of the streaming pipeline on one device at one frame size (the measurements of ``scripts/gpu_run.sh``).

Per frame the pipeline is the paper's Algorithm 1 with Memory Sharing: the frame (uint8 RGB) is copied to the
device from a pinned buffer and normalised there, the backbone + FPN run **once** on it, the head runs on the
cached features of the previous frame and this one, and the raw head outputs come back to the host (what the numpy
decoding needs). A :class:`StreamNet` is that network half; its variants (:data:`VARIANTS`) differ in precision
(fp32, fp32 without TF32, bf16 autocast), memory format (NCHW, channels_last) and launch mechanism (eager, one
CUDA graph per frame, ``torch.compile``). :func:`time_network` times a variant alone; :func:`time_end_to_end` adds
decoding + soft-NMS (:func:`mttjdt.model.postprocess.decode_paired`) and the ChainingX tracker, as
:class:`mttjdt.infer.stream.OnlineTracker` does per frame.

Timing: ``warmup`` untimed frames first (cuDNN algorithm choice, allocator, graph capture), then ``frames`` timed
ones; on a GPU each frame is bracketed by CUDA events (upload / compute / download, milliseconds on the device's
timeline) and by the host clock after synchronising; the reported ``ms`` is the median frame, ``fps`` = 1000 /
median; ``mean_fps`` = frames / their summed wall time. On the CPU (the smoke test) only the host clock is used.

Nothing here imports beyond torch and numpy at call time (no ONNX, no Rerun, no motmetrics).
"""

from __future__ import annotations

import json
import statistics
import sys
import time
import traceback
from dataclasses import asdict, dataclass
from typing import Any, Callable

import numpy as np

__all__ = ["SpeedConfig", "Variant", "VARIANTS", "PAPER_ANCHOR", "StreamNet", "GraphStreamNet",
           "CompiledStreamNet", "build_stream", "set_tf32", "pair_output", "variant_dict", "time_network",
           "time_end_to_end", "score_difference", "compile_worker_main"]

#: What the paper reports (Keawboontan & Thammawichai 2023, Sec. V): the whole tracker at 77 frames/s on one
#: NVIDIA Tesla T4 with TensorRT; the comparison numbers of this module are measured on another GPU and runtime.
PAPER_ANCHOR = {"fps": 77.0, "gpu": "NVIDIA Tesla T4", "runtime": "TensorRT",
                "note": "paper's figure for its pipeline; not measured here, different GPU and runtime"}


@dataclass(frozen=True)
class SpeedConfig:
    """What the speed phase measures and how long it may take."""

    #: Frame size (the paper's 1088 x 608). A size that is not a multiple of the model's ``size_divisor`` is
    #: padded on the device (bottom/right, as :func:`mttjdt.model.preprocess_frame` pads).
    height: int = 608
    width: int = 1088
    #: Untimed frames before each variant's timing (kernel choice, allocator, graph warm-up).
    warmup: int = 30
    #: Timed frames per network variant; more = steadier medians, longer phase (about 1-10 ms each on a GPU).
    frames: int = 200
    #: Timed frames of the end-to-end pipeline (decode + soft-NMS + tracker add 5-30 ms each on the CPU).
    e2e_frames: int = 200
    #: Also time the paper-sized network (full-width ResNet-18, 256-channel FPN, 4-conv towers; random weights:
    #: speed does not depend on the weights) beside the trained one.
    paper_model: bool = True
    #: Also time every packaged model other than the run's own (``mttjdt models``; e.g. the fast model): the
    #: network's fp32 and bf16 variants and the fastest one end to end, at this frame size (the network runs at
    #: the frame size itself, not the model's ``input_scale``, as the paper's 1088 x 608 does).
    packaged_models: bool = True
    #: ``torch.compile`` modes tried, each in its own process (bf16, channels_last), started before the held-out
    #: evaluation so that it compiles meanwhile, and timed after every other measurement; only when
    #: ``compile_min_s`` seconds are left before the speed deadline. "max-autotune" benchmarks kernels for
    #: minutes: leave it out of a 15-minute GPU session.
    compile_modes: tuple[str, ...] = ("reduce-overhead",)
    #: Seconds before the speed deadline a compile variant needs to be started (compiling takes tens of seconds).
    compile_min_s: float = 60.0
    #: Inductor compile threads of a compile process, as a fraction of the cores (the rest keeps the other
    #: measurements' launch-bound host thread undisturbed).
    compile_thread_share: float = 0.5

    def __post_init__(self):
        if min(self.height, self.width) < 32 or self.frames < 1 or self.e2e_frames < 1 or self.warmup < 0:
            raise ValueError("height and width >= 32, frames and e2e_frames >= 1, warmup >= 0")
        if self.compile_min_s < 0:
            raise ValueError("compile_min_s must be >= 0")


@dataclass(frozen=True)
class Variant:
    """One way to run the network half of the pipeline."""

    name: str
    #: bf16 autocast of the forward pass (weights stay float32).
    bf16: bool = False
    #: Model and input in channels_last memory format.
    channels_last: bool = False
    #: Replay the whole per-frame network (normalise, backbone + FPN, head, cache update) as one CUDA graph.
    cuda_graph: bool = False
    #: fp32 convolutions and matmuls without TF32 (PyTorch's default lets cuDNN convolutions use TF32).
    no_tf32: bool = False
    #: Needs CUDA (skipped, with the reason recorded, elsewhere).
    cuda_only: bool = False


#: The variants in the order they are measured (most informative first, so a short budget keeps them).
VARIANTS: tuple[Variant, ...] = (
    Variant("fp32"),
    Variant("bf16-channels_last", bf16=True, channels_last=True),
    Variant("bf16-channels_last-cudagraph", bf16=True, channels_last=True, cuda_graph=True, cuda_only=True),
    Variant("fp32-cudagraph", cuda_graph=True, cuda_only=True),
    Variant("bf16", bf16=True),
    Variant("fp32-channels_last", channels_last=True),
    Variant("fp32-no-tf32", no_tf32=True, cuda_only=True),
)


def _sync(device) -> None:
    import torch

    if device.type == "cuda":
        torch.cuda.synchronize(device)


class StreamNet:
    """The per-frame network of the streaming pipeline, eager: ``upload(frame)``, ``compute()``, ``download()``.

    ``model``: an :class:`~mttjdt.model.MTTJDT` (moved to ``device`` here, eval mode). ``hw``: (height, width) of
    the frames. The first frame after :meth:`reset` is paired with itself (as the streaming tracker does).
    """

    def __init__(self, model, device, hw: tuple[int, int], bf16: bool = False, channels_last: bool = False):
        import torch

        self.torch = torch
        self.device = torch.device(device)
        self.bf16 = bf16
        self.channels_last = channels_last
        fmt = torch.channels_last if channels_last else torch.contiguous_format
        self.model = model.eval().to(self.device, memory_format=fmt)
        self.cfg = model.cfg
        self.hw = (int(hw[0]), int(hw[1]))
        h, w = self.hw
        d = self.cfg.size_divisor
        self.pad = ((-w) % d, (-h) % d)  # right, bottom
        on_gpu = self.device.type == "cuda"
        self.host_in = torch.empty((h, w, 3), dtype=torch.uint8, pin_memory=on_gpu)
        self.dev_in = torch.empty((h, w, 3), dtype=torch.uint8, device=self.device)
        self.mean = torch.tensor(self.cfg.pixel_mean, dtype=torch.float32, device=self.device).view(1, 3, 1, 1)
        self.std = torch.tensor(self.cfg.pixel_std, dtype=torch.float32, device=self.device).view(1, 3, 1, 1)
        self._host_out: dict[str, Any] = {}
        self.prev = None

    def reset(self) -> None:
        """Forget the cached features (a new stream starts)."""
        self.prev = None

    def _autocast(self, cache_enabled: bool = True):
        import contextlib

        if not self.bf16:
            return contextlib.nullcontext()
        return self.torch.autocast(self.device.type, dtype=self.torch.bfloat16, cache_enabled=cache_enabled)

    def upload(self, frame: np.ndarray) -> None:
        """Copy an (H, W, 3) uint8 RGB frame into the pinned host buffer and on to the device (asynchronously)."""
        self.host_in.numpy()[...] = frame
        self.dev_in.copy_(self.host_in, non_blocking=True)

    def normalized(self):
        """The device frame as the network input (1, 3, H', W'): normalised, padded, in the variant's layout."""
        torch = self.torch
        x = self.dev_in.permute(2, 0, 1).unsqueeze(0).float()  # HWC storage: already channels_last-strided
        x = (x - self.mean) / self.std
        if any(self.pad):
            x = torch.nn.functional.pad(x, (0, self.pad[0], 0, self.pad[1]))
        return x.contiguous(memory_format=torch.channels_last if self.channels_last else torch.contiguous_format)

    def compute(self) -> dict[str, Any]:
        """Backbone + FPN on the uploaded frame, head on (cached previous, this); raw outputs as float32."""
        torch = self.torch
        with torch.inference_mode(), self._autocast():
            feats = self.model.extract(self.normalized())
            raw = self.model.head(self.prev if self.prev is not None else feats, feats)
        self.prev = feats
        return {k: v.float() for k, v in raw.items() if v is not None}

    def download(self, raw: dict[str, Any], record: Callable[[], None] | None = None) -> dict[str, np.ndarray]:
        """Copy the raw outputs to pinned host buffers; ``record`` (e.g. a CUDA event) is called after the copies
        are queued; then wait for the device. Returns numpy views ``(L, C)`` (valid until the next download)."""
        torch = self.torch
        on_gpu = self.device.type == "cuda"
        for k, v in raw.items():
            buf = self._host_out.get(k)
            if buf is None or tuple(buf.shape) != tuple(v.shape):
                buf = self._host_out[k] = torch.empty(tuple(v.shape), dtype=torch.float32, pin_memory=on_gpu)
            buf.copy_(v, non_blocking=on_gpu)
        if record is not None:
            record()
        _sync(self.device)
        return {k: self._host_out[k][0].numpy() for k in raw}

    def step(self, frame: np.ndarray) -> dict[str, np.ndarray]:
        """One frame through the whole network half: upload, compute, download."""
        self.upload(frame)
        return self.download(self.compute())


class GraphStreamNet(StreamNet):
    """:class:`StreamNet` whose per-frame device work (normalise, backbone + FPN, head, cache update) is one
    captured CUDA graph: a frame costs one launch instead of a few hundred. The cached features live in static
    buffers the graph copies the new features into after the head has read them; the first frame after
    :meth:`reset` replays twice so that it is paired with itself."""

    def __init__(self, model, device, hw: tuple[int, int], bf16: bool = False, channels_last: bool = False,
                 warmup_replays: int = 3):
        super().__init__(model, device, hw, bf16, channels_last)
        torch = self.torch
        if self.device.type != "cuda":
            raise RuntimeError("CUDA graphs need a CUDA device")
        self.dev_in.zero_()
        with torch.no_grad(), self._autocast(cache_enabled=False):
            feats = self.model.extract(self.normalized())
        self.static_prev = tuple(f.clone() for f in feats)
        side = torch.cuda.Stream(self.device)
        side.wait_stream(torch.cuda.current_stream(self.device))
        with torch.cuda.stream(side):
            for _ in range(warmup_replays):
                self._body()
        torch.cuda.current_stream(self.device).wait_stream(side)
        self.graph = torch.cuda.CUDAGraph()
        with torch.cuda.graph(self.graph):
            self.static_out = self._body()
        self._first = True

    def _body(self) -> dict[str, Any]:
        torch = self.torch
        with torch.no_grad(), self._autocast(cache_enabled=False):
            feats = self.model.extract(self.normalized())
            raw = self.model.head(self.static_prev, feats)
            out = {k: v.float() for k, v in raw.items() if v is not None}
            for p, f in zip(self.static_prev, feats):
                p.copy_(f)
        return out

    def reset(self) -> None:
        self._first = True

    def compute(self) -> dict[str, Any]:
        if self._first:
            self.graph.replay()  # fills the cache with this frame's features
            self._first = False
        self.graph.replay()
        return self.static_out


class CompiledStreamNet(StreamNet):
    """:class:`StreamNet` with the per-frame device work compiled by ``torch.compile(mode=mode)``. Under
    "reduce-overhead" (CUDA graphs inside) outputs are overwritten by the next call, so the cached features are
    cloned after every frame; the first frame of a stream gets its "previous" features from one eager backbone run
    (so that the compiled function always sees the same input kinds and compiles once)."""

    def __init__(self, model, device, hw: tuple[int, int], bf16: bool = False, channels_last: bool = False,
                 mode: str | None = "reduce-overhead"):
        super().__init__(model, device, hw, bf16, channels_last)
        self.mode = mode
        self._fn = self.torch.compile(self._body, mode=mode, dynamic=False)

    def _body(self, prev):
        with self._autocast(cache_enabled=False):
            feats = self.model.extract(self.normalized())
            raw = self.model.head(prev, feats)
        return feats, {k: v.float() for k, v in raw.items() if v is not None}

    def compute(self) -> dict[str, Any]:
        torch = self.torch
        if self.prev is None:
            with torch.no_grad(), self._autocast():
                self.prev = tuple(f.clone() for f in self.model.extract(self.normalized()))
        if self.mode == "reduce-overhead":
            torch.compiler.cudagraph_mark_step_begin()
        with torch.no_grad():
            feats, raw = self._fn(self.prev)
        self.prev = tuple(f.clone() for f in feats)
        return raw


def set_tf32(enabled: bool | None) -> dict[str, bool]:
    """``False``: fp32 convolutions and matmuls without TF32; ``None``: PyTorch's defaults (cuDNN convolutions may
    use TF32, matmuls not). Returns the switches now in force."""
    import torch

    torch.backends.cudnn.allow_tf32 = True if enabled is None else bool(enabled)
    torch.backends.cuda.matmul.allow_tf32 = False if enabled is None else bool(enabled)
    return {"cudnn_allow_tf32": torch.backends.cudnn.allow_tf32,
            "matmul_allow_tf32": torch.backends.cuda.matmul.allow_tf32}


def build_stream(model, device, hw: tuple[int, int], variant: Variant) -> StreamNet:
    """The :class:`StreamNet` (or graph version) of ``variant`` on its own copy of ``model`` (a variant changes its
    copy's memory format; a captured graph keeps pointing at its copy's weights); sets the TF32 switches."""
    import copy

    set_tf32(False if variant.no_tf32 else None)
    cls = GraphStreamNet if variant.cuda_graph else StreamNet
    return cls(copy.deepcopy(model), device, hw, bf16=variant.bf16, channels_last=variant.channels_last)


def _stats(values: list[float]) -> dict[str, float]:
    v = sorted(values)
    return {"median": round(statistics.median(v), 4), "p10": round(v[int(0.1 * (len(v) - 1))], 4),
            "p90": round(v[int(0.9 * (len(v) - 1))], 4), "min": round(v[0], 4)}


def time_network(net: StreamNet, frames: list[np.ndarray], warmup: int, timed: int) -> dict[str, Any]:
    """Time ``net.step`` over ``timed`` frames (after ``warmup``), cycling through ``frames``.

    Returns ``ms`` (median frame, host clock after synchronising), ``fps`` = 1000 / ms, ``mean_fps``, and on a
    GPU the median ``upload_ms`` / ``compute_ms`` / ``download_ms`` / ``device_ms`` from CUDA events and
    ``peak_mem_mib``.
    """
    import torch

    on_gpu = net.device.type == "cuda"
    net.reset()
    for i in range(warmup):
        net.step(frames[i % len(frames)])
    _sync(net.device)
    if on_gpu:
        torch.cuda.reset_peak_memory_stats(net.device)
        ev = [torch.cuda.Event(enable_timing=True) for _ in range(4)]
    wall, up, comp, down, total = [], [], [], [], []
    for i in range(timed):
        frame = frames[(warmup + i) % len(frames)]
        t0 = time.perf_counter()
        if on_gpu:
            ev[0].record()
            net.upload(frame)
            ev[1].record()
            raw = net.compute()
            ev[2].record()
            net.download(raw, record=ev[3].record)
            up.append(ev[0].elapsed_time(ev[1]))
            comp.append(ev[1].elapsed_time(ev[2]))
            down.append(ev[2].elapsed_time(ev[3]))
            total.append(ev[0].elapsed_time(ev[3]))
        else:
            net.step(frame)
        wall.append((time.perf_counter() - t0) * 1e3)
    ms = statistics.median(wall)
    out: dict[str, Any] = {"ms": round(ms, 4), "fps": round(1000.0 / ms, 2),
                           "mean_fps": round(1000.0 * len(wall) / sum(wall), 2), "wall_ms": _stats(wall),
                           "frames": timed, "warmup": warmup}
    if on_gpu:
        out.update(upload_ms=round(statistics.median(up), 4), compute_ms=round(statistics.median(comp), 4),
                   download_ms=round(statistics.median(down), 4), device_ms=_stats(total),
                   peak_mem_mib=round(torch.cuda.max_memory_allocated(net.device) / 2**20, 1))
    return out


def time_end_to_end(net: StreamNet, frames: list[np.ndarray], meta, post_cfg, tracker_cfg, warmup: int,
                    timed: int) -> dict[str, Any]:
    """Time the whole per-frame pipeline: network (``net.step``), ``decode_paired`` (decoding + soft-NMS), and
    ``ChainingXTracker.update`` on the paired boxes, as :class:`~mttjdt.infer.stream.OnlineTracker` runs them.

    ``meta``: the :class:`~mttjdt.model.postprocess.FrameMeta` of these frames. Returns per-stage medians
    (``net_ms``, ``decode_ms``, ``tracker_ms``), ``ms`` = median of their per-frame sum, ``fps``, ``mean_fps``,
    and median detections and tracks per frame.
    """
    from mttjdt.model.postprocess import decode_paired
    from mttjdt.tracking import ChainingXTracker

    points, strides = net.model.locations((net.hw[0] + net.pad[1], net.hw[1] + net.pad[0]))
    tracker = ChainingXTracker(tracker_cfg, frame_rate=30)
    net.reset()
    rows = []
    for i in range(warmup + timed):
        frame = frames[i % len(frames)]
        t0 = time.perf_counter()
        raw = net.step(frame)
        t1 = time.perf_counter()
        dets = decode_paired(raw, points, strides, post_cfg, meta)
        t2 = time.perf_counter()
        boxes = dets.boxes_xyxy  # (N, 2, 4): frame t-1 box, frame t box
        tracks = tracker.update(boxes[:, 1, :], dets.scores, dets.classes, prev_boxes_xyxy=boxes[:, 0, :])
        t3 = time.perf_counter()
        if i >= warmup:
            rows.append(((t1 - t0) * 1e3, (t2 - t1) * 1e3, (t3 - t2) * 1e3, len(dets.scores), len(tracks.ids)))
    tot = [a + b + c for a, b, c, _, _ in rows]
    ms = statistics.median(tot)
    return {
        "net_ms": round(statistics.median(r[0] for r in rows), 4),
        "decode_ms": round(statistics.median(r[1] for r in rows), 4),
        "tracker_ms": round(statistics.median(r[2] for r in rows), 4),
        "ms": round(ms, 4), "fps": round(1000.0 / ms, 2), "mean_fps": round(1000.0 * len(tot) / sum(tot), 2),
        "total_ms": _stats(tot),
        "detections": float(statistics.median(r[3] for r in rows)),
        "tracks": float(statistics.median(r[4] for r in rows)),
        "frames": timed, "warmup": warmup,
    }


def score_difference(net: StreamNet, reference: dict[str, np.ndarray], frames: list[np.ndarray]) -> float:
    """Largest absolute difference of the class scores (sigmoid of ``cls_logits``) between ``net`` and a
    reference output on the pair (frames[0], frames[1]) - how far a variant's numbers drift from fp32."""
    out = pair_output(net, frames)
    return float(np.max(np.abs(_sigmoid(out["cls_logits"]) - _sigmoid(reference["cls_logits"]))))


def pair_output(net: StreamNet, frames: list[np.ndarray]) -> dict[str, np.ndarray]:
    """The raw outputs (copied) for the pair (frames[0], frames[1]) from a fresh stream."""
    net.reset()
    net.step(frames[0])
    return {k: v.copy() for k, v in net.step(frames[1]).items()}


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(x, -60, 60)))


# --------------------------------------------------------------------------------------- compile worker process


def _compile_run(spec: dict[str, Any]) -> dict[str, Any]:
    import copy
    import os

    import torch

    from mttjdt.model import load_checkpoint

    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    model, _, _ = load_checkpoint(spec["weights"])
    frames = list(np.load(spec["frames_npy"]))
    hw = tuple(frames[0].shape[:2])
    torch.backends.cudnn.benchmark = True
    ref = pair_output(StreamNet(copy.deepcopy(model), device, hw), frames)  # eager fp32, for the score drift
    net = CompiledStreamNet(model, device, hw, bf16=spec["bf16"], channels_last=spec["channels_last"],
                            mode=spec["mode"])
    t0 = time.perf_counter()
    net.reset()
    for i in range(max(spec["warmup"], 3)):  # compiles, then records its CUDA graphs
        net.step(frames[i % len(frames)])
    _sync(device)
    compile_s = time.perf_counter() - t0
    waited = 0.0
    if spec.get("ready_file"):
        with open(spec["ready_file"], "w") as fh:
            json.dump({"compile_s": compile_s}, fh)
    if spec.get("go_file"):  # time only when the parent's other measurements are over (no GPU sharing)
        tw = time.perf_counter()
        while not os.path.exists(spec["go_file"]) and time.perf_counter() - tw < spec.get("max_wait_s", 0.0):
            time.sleep(0.1)
        waited = time.perf_counter() - tw
    res = time_network(net, frames, 0, spec["timed"])
    res.update(compile_s=round(compile_s, 2), waited_s=round(waited, 2), mode=spec["mode"],
               max_score_diff_vs_fp32=round(score_difference(net, ref, frames), 6))
    return res


def compile_worker_main(spec_path: str) -> int:
    """Entry of a compile-variant process: reads a JSON spec (``weights``, ``frames_npy`` (N, H, W, 3) uint8,
    ``mode``, ``bf16``, ``channels_last``, ``warmup``, ``timed``; optional ``ready_file`` written once compiled and
    warm, ``go_file`` waited for, at most ``max_wait_s``, before timing); prints the result (or the error) as the
    last line of stdout, JSON."""
    with open(spec_path) as fh:
        spec = json.load(fh)
    try:
        result = _compile_run(spec)
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which records it and carries on
        result = {"error": f"{type(exc).__name__}: {exc}"[:800], "traceback": traceback.format_exc()[-2000:]}
    sys.stdout.write("\n" + json.dumps(result) + "\n")
    sys.stdout.flush()
    return 0


def variant_dict(v: Variant) -> dict[str, Any]:
    """A variant's settings as a plain dict (for the JSON record)."""
    return asdict(v)

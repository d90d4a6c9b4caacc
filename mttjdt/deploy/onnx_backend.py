"""ONNX Runtime as a streaming backend: the exported graphs behind the same ``Backend`` protocol as torch.

``OnlineTracker(OnnxBackend(DIR), ...)`` runs the very decoding, soft-NMS and tracking code of the torch path; only
the network runs in ONNX Runtime. The backbone graph runs once per frame and its outputs are the cached features
(Memory Sharing), exactly as with :class:`~mttjdt.infer.stream.TorchBackend`.

Constructor (what ``mttjdt track --engine onnx --model DIR`` builds)::

    OnnxBackend(model_dir, providers=None, threads=None, precision="auto", check_hashes=True)

- ``model_dir``: a folder written by ``mttjdt export`` (``model.json`` + graphs).
- ``providers``: ONNX Runtime execution providers in order of preference, e.g. ``["CUDAExecutionProvider",
  "CPUExecutionProvider"]`` or short names ``["cuda", "cpu"]``; None = the best available of TensorRT, CUDA,
  CPU (CPU is always appended as the fallback). A requested provider this onnxruntime build lacks is an error.
  TensorRT keeps its built engines in ``DIR/trt_cache/`` (untested here: these machines have no GPU).
- ``threads``: intra-op threads of each session (None = onnxruntime's default, one per physical core).
- ``precision``: "fp32" (backbone.onnx, head.onnx), "int8" (the static int8 QDQ graphs of ``--int8``) or
  "auto" (int8 when the export has it and its weights cannot saturate this CPU's int8 kernels, else fp32;
  :func:`mttjdt.precision.choose_engine`). ``choice`` says which ran and why.
- ``check_hashes``: verify the graphs' SHA-256 against model.json before loading.

``model_cfg`` (the ModelConfig from model.json) is exposed for ``postprocess_config_for``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from mttjdt.deploy.export import ExportManifest, read_manifest
from mttjdt.errors import InputError

__all__ = ["OnnxBackend", "ExportedGraphBackend", "resolve_providers", "preprocess_frame_numpy", "PROVIDER_PREFERENCE", "PROVIDER_ALIASES"]

#: Execution providers tried in this order when none are requested (fastest first).
PROVIDER_PREFERENCE = ("TensorrtExecutionProvider", "CUDAExecutionProvider", "CPUExecutionProvider")
#: Short names accepted for ``providers``.
PROVIDER_ALIASES = {
    "tensorrt": "TensorrtExecutionProvider",
    "trt": "TensorrtExecutionProvider",
    "cuda": "CUDAExecutionProvider",
    "cpu": "CPUExecutionProvider",
}
PRECISIONS = ("auto", "fp32", "int8")
#: Sub-folder of the export folder where the TensorRT provider keeps its built engines.
TRT_CACHE_DIR = "trt_cache"


def resolve_providers(requested: Sequence[str] | str | None, available: Sequence[str] | None = None) -> list[str]:
    """The execution providers to hand to ONNX Runtime.

    ``requested`` None: every available provider of :data:`PROVIDER_PREFERENCE`, in that order. Otherwise the
    requested ones (short names allowed, a comma-separated string too) in the given order, CPU appended as the
    fallback. InputError names a provider the installed onnxruntime does not have, and the ones it has.
    """
    if available is None:
        import onnxruntime as ort

        available = ort.get_available_providers()
    available = list(available)
    if requested is None:
        chosen = [p for p in PROVIDER_PREFERENCE if p in available]
        return chosen or ["CPUExecutionProvider"]
    if isinstance(requested, str):
        requested = [r for r in requested.split(",") if r.strip()]
    chosen = []
    for r in requested:
        name = PROVIDER_ALIASES.get(r.strip().lower(), r.strip())
        if name not in available:
            raise InputError(f"execution provider {r!r} is not available in this onnxruntime build; "
                             f"available: {', '.join(available)}")
        if name not in chosen:
            chosen.append(name)
    if "CPUExecutionProvider" not in chosen:
        chosen.append("CPUExecutionProvider")
    return chosen


def preprocess_frame_numpy(image_rgb: np.ndarray, pixel_mean, pixel_std, size_divisor: int, scale: float = 1.0):
    """numpy twin of :func:`mttjdt.model.preprocess_frame` (the same function underneath:
    :func:`mttjdt.model.preprocess.normalize_resize_pad`).

    (H, W, 3) uint8 RGB -> ``x`` (1, 3, H', W') float32 C-contiguous = ``(pixel - mean) / std``, resized by
    ``scale`` (bilinear, half-pixel centres), zero-padded bottom/right to a multiple of ``size_divisor``, and the
    :class:`FrameMeta` that maps boxes back.
    """
    from mttjdt.model.preprocess import normalize_resize_pad

    a, meta = normalize_resize_pad(image_rgb, pixel_mean, pixel_std, size_divisor, scale)
    return np.ascontiguousarray(a.transpose(2, 0, 1)[None]), meta  # (H', W', 3) -> (1, 3, H', W')


class ExportedGraphBackend:
    """What every runtime of the exported graphs shares (ONNX Runtime here, OpenVINO in
    :mod:`mttjdt.deploy.openvino_backend`): the export's manifest and model config, the numpy preprocessing, the
    cached output locations, and the two calls of the ``Backend`` protocol, ``extract`` (backbone + FPN of one frame:
    the cached features) and ``head`` (a pair's raw maps). A subclass loads the graphs and implements
    :meth:`_run`."""

    manifest: ExportManifest
    model_cfg: object

    @staticmethod
    def _check_args(precision: str, allowed: tuple[str, ...], threads: int | None) -> None:
        """InputError for a precision this runtime does not run, or fewer than one thread."""
        if precision not in allowed:
            raise InputError(f"precision must be one of {allowed}, got {precision!r}")
        if threads is not None and int(threads) < 1:
            raise InputError(f"threads must be >= 1, got {threads}")

    def _init_export(self, model_dir, check_hashes: bool) -> None:
        self.manifest = read_manifest(model_dir, check_hashes=check_hashes)
        self.model_dir = Path(model_dir)
        self.model_cfg = self.manifest.model_config
        #: PostprocessConfig fields stored with the export (``postprocess_config_for(model_cfg, tuned=...)``).
        self.tuned_postprocess = self.manifest.postprocess
        self._image_input = self.manifest.data["backbone"]["inputs"][0]
        self._level_names = self.manifest.backbone_outputs
        self._head_inputs = self.manifest.head_inputs
        self._head_outputs = self.manifest.head_outputs
        self._loc_cache: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    def _run(self, part: str, outputs: list[str], feeds: dict[str, np.ndarray]) -> list[np.ndarray]:
        """Run graph ``part`` ("backbone" or "head") on ``feeds`` (input name -> array); the ``outputs`` in order."""
        raise NotImplementedError

    def prepare(self, image_rgb: np.ndarray):
        """(H, W, 3) uint8 RGB -> (normalised padded input (1, 3, H', W') float32, FrameMeta)."""
        cfg = self.model_cfg
        return preprocess_frame_numpy(image_rgb, cfg.pixel_mean, cfg.pixel_std, cfg.size_divisor, cfg.input_scale)

    def extract(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """Backbone + FPN of one frame: one array (1, C, H'/s, W'/s) per level (the cached features)."""
        return tuple(self._run("backbone", self._level_names, {self._image_input: x}))

    def head(self, feats_prev, feats_cur) -> dict[str, np.ndarray]:
        """Raw maps of one pair, batch dimension removed: cls_logits (L, C), id_logits (L, 1), reg (L, 8), ctr (L, 1)."""
        n = len(self._level_names)
        if len(feats_prev) != n or len(feats_cur) != n:
            raise ValueError(f"head: expected {n} feature levels per frame, got {len(feats_prev)} and {len(feats_cur)}")
        feeds = dict(zip(self._head_inputs, list(feats_prev) + list(feats_cur)))
        outs = self._run("head", self._head_outputs, feeds)
        return {k: v[0] for k, v in zip(self._head_outputs, outs)}

    def _input_hw(self, x) -> tuple[int, int]:
        """Height and width of a network input as :meth:`prepare` made it (NCHW here)."""
        return int(x.shape[-2]), int(x.shape[-1])

    def locations(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(L, 2) xy pixel position and (L,) stride of every output location for input ``x`` (cached per size)."""
        from mttjdt.model import compute_locations

        hw = self._input_hw(x)
        if hw not in self._loc_cache:
            self._loc_cache[hw] = compute_locations(self.model_cfg, hw)
        return self._loc_cache[hw]


class OnnxBackend(ExportedGraphBackend):
    """ONNX Runtime backend for :class:`~mttjdt.infer.stream.OnlineTracker` (see the module docstring)."""

    def __init__(
        self,
        model_dir: str | Path,
        providers: Sequence[str] | str | None = None,
        threads: int | None = None,
        precision: str = "auto",
        check_hashes: bool = True,
    ):
        import onnxruntime as ort

        from mttjdt.precision import choose_engine

        self._check_args(precision, PRECISIONS, threads)
        self._init_export(model_dir, check_hashes)
        self.choice = choose_engine("onnx", precision, int8_variant=self.manifest.variants.get("int8"))
        precision = self.choice.precision
        self.precision = precision
        self.name = "onnx" if precision == "fp32" else f"onnx-{precision}"
        self.providers = resolve_providers(providers)
        so = ort.SessionOptions()
        so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        so.log_severity_level = 3  # warnings about unused initializers etc. are noise here
        if threads is not None:
            so.intra_op_num_threads = int(threads)
            so.inter_op_num_threads = 1
        self.threads = threads
        self._sessions = {}
        for part in ("backbone", "head"):
            path = self.manifest.graph_path(precision, part)
            try:
                self._sessions[part] = ort.InferenceSession(str(path), so, providers=self._provider_list(part))
            except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own exception types
                raise InputError(f"ONNX Runtime cannot load the {part} graph: {str(exc)[:300]}", path) from None

    def _run(self, part: str, outputs: list[str], feeds: dict[str, np.ndarray]) -> list[np.ndarray]:
        return self._sessions[part].run(outputs, feeds)

    def _provider_list(self, part: str) -> list:
        """Providers with their options: TensorRT caches its engines (one per input size) beside the graphs,
        so only the first run at a new frame size pays the engine build."""
        out = []
        for p in self.providers:
            if p == "TensorrtExecutionProvider":
                cache = self.model_dir / TRT_CACHE_DIR / f"{self.precision}-{part}"
                out.append((p, {"trt_engine_cache_enable": "True", "trt_engine_cache_path": str(cache)}))
            else:
                out.append(p)
        return out

    @property
    def active_providers(self) -> list[str]:
        """The providers the sessions actually use (ONNX Runtime drops ones that fail to initialise)."""
        return list(self._sessions["backbone"].get_providers())

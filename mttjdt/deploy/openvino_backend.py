"""OpenVINO as a streaming backend: the exported ONNX graphs (fp32, or the int8 QDQ ones of ``mttjdt export --int8``)
compiled by OpenVINO for this CPU, behind the same ``Backend`` protocol as torch and ONNX Runtime.

OpenVINO reads ``backbone.onnx`` / ``head.onnx`` as they are; the int8 QDQ graphs become its own int8 kernels (its
low-precision transformations fold the quantize / dequantize pairs). Each graph is compiled once per input size
(the export's height and width are dynamic; a static shape lets the CPU plugin pick its fastest kernels), so the
first frame of a new size pays the compilation. The backbone takes the frame as ``(1, H, W, 3)``, the layout the
preprocessing produces: OpenVINO's own input conversion (``PrePostProcessor``) moves it to the graph's NCHW inside
the compiled model, which on the AVX2 machine cut the preprocessing from 12.8 to 2.7 ms and the backbone from 27.2
to 22.4 ms a frame (the fast model, int8, 960x540), with the same features to the bit.

Constructor (what ``mttjdt track --engine openvino --model DIR`` builds)::

    OpenVinoBackend(model_dir, threads=None, precision="auto", check_hashes=True)

- ``precision``: ``fp32`` (the fp32 graphs, OpenVINO's f32 inference precision), ``bf16`` (the fp32 graphs with
  OpenVINO's bf16 inference precision: native on AMX CPUs, refused elsewhere by :func:`mttjdt.precision.choose_engine`
  unless asked for), ``int8`` (the QDQ graphs) or ``auto`` (:func:`mttjdt.precision.choose_engine`).
- ``threads``: OpenVINO's inference threads (None = its default, one stream on all cores).

Needs the ``openvino`` package (installed with the model's dependencies); without it the constructor raises an
InputError that says how to install it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mttjdt.deploy.onnx_backend import ExportedGraphBackend
from mttjdt.errors import InputError

__all__ = ["OpenVinoBackend", "openvino_available", "OV_PRECISIONS"]

OV_PRECISIONS = ("auto", "fp32", "bf16", "int8")
#: OpenVINO's name of each precision's inference precision hint (int8 graphs run with the f32 hint: the QDQ
#: nodes decide what runs in int8).
_HINT = {"fp32": "f32", "bf16": "bf16", "int8": "f32"}


def openvino_available() -> bool:
    """Whether the ``openvino`` package can be imported here."""
    try:
        import openvino  # noqa: F401
    except ImportError:
        return False
    return True


class OpenVinoBackend(ExportedGraphBackend):
    """OpenVINO backend for :class:`~mttjdt.infer.stream.OnlineTracker` (see the module docstring)."""

    def __init__(self, model_dir: str | Path, threads: int | None = None, precision: str = "auto",
                 check_hashes: bool = True):
        try:
            import openvino as ov
        except ImportError:
            raise InputError("the openvino engine needs the openvino package: pip install openvino") from None
        from mttjdt.precision import choose_engine

        self._check_args(precision, OV_PRECISIONS, threads)
        self._init_export(model_dir, check_hashes)
        self.choice = choose_engine("openvino", precision, int8_variant=self.manifest.variants.get("int8"))
        self.precision = self.choice.precision
        if self.precision == "bf16":
            from mttjdt.precision import detect_capabilities

            caps = detect_capabilities()
            if not (caps.amx_bf16 or caps.avx512_bf16):  # OpenVINO's CPU plugin then fails inside compile_model
                raise InputError(f"OpenVINO bf16 needs a CPU with native bf16 (AMX or AVX-512 BF16); this one "
                                 f"counts as {caps.kind}: use --precision fp32 or int8")
        self.name = "openvino" if self.precision == "fp32" else f"openvino-{self.precision}"
        self.threads = threads
        self._core = ov.Core()
        self._config = {"PERFORMANCE_HINT": "LATENCY", "INFERENCE_PRECISION_HINT": _HINT[self.precision]}
        if threads is not None:
            self._config["INFERENCE_NUM_THREADS"] = int(threads)
        self._models = {}
        graphs = "int8" if self.precision == "int8" else "fp32"  # bf16 is an inference precision of the fp32 graphs
        for part in ("backbone", "head"):
            path = self.manifest.graph_path(graphs, part)
            try:
                self._models[part] = self._core.read_model(str(path))
            except Exception as exc:  # noqa: BLE001 - OpenVINO raises RuntimeError with its own text
                raise InputError(f"OpenVINO cannot read the {part} graph: {str(exc)[:300]}", path) from None
        from openvino.preprocess import PrePostProcessor

        ppp = PrePostProcessor(self._models["backbone"])  # the frame comes as NHWC; the graph wants NCHW
        ppp.input().tensor().set_layout(ov.Layout("NHWC"))
        ppp.input().model().set_layout(ov.Layout("NCHW"))
        self._models["backbone"] = ppp.build()
        self._compiled: dict[tuple[str, tuple], object] = {}

    def prepare(self, image_rgb: np.ndarray):
        """(H, W, 3) uint8 RGB -> (normalised padded input (1, H', W', 3) float32, FrameMeta): the same values as
        :func:`~mttjdt.deploy.onnx_backend.preprocess_frame_numpy`, without its transposition to NCHW."""
        from mttjdt.model.preprocess import normalize_resize_pad

        cfg = self.model_cfg
        a, meta = normalize_resize_pad(image_rgb, cfg.pixel_mean, cfg.pixel_std, cfg.size_divisor, cfg.input_scale)
        return a[None], meta  # (H', W', 3) -> (1, H', W', 3), no copy

    def _input_hw(self, x) -> tuple[int, int]:
        return int(x.shape[1]), int(x.shape[2])

    def _request(self, part: str, feeds: dict[str, np.ndarray]):
        """The infer request of ``part`` compiled for these input shapes (compiled on first use)."""
        shapes = tuple((k, tuple(v.shape)) for k, v in feeds.items())
        key = (part, shapes)
        if key not in self._compiled:
            model = self._models[part].clone()
            model.reshape({k: list(s) for k, s in shapes})
            compiled = self._core.compile_model(model, "CPU", self._config)
            self._compiled[key] = compiled.create_infer_request()
        return self._compiled[key]

    def _run(self, part: str, outputs: list[str], feeds: dict[str, np.ndarray]) -> list[np.ndarray]:
        req = self._request(part, feeds)
        req.infer({k: np.ascontiguousarray(v, dtype=np.float32) for k, v in feeds.items()})
        # copies: the request reuses its output buffers, and the backbone's outputs are cached for the next frame
        return [np.array(req.get_tensor(name).data, dtype=np.float32, copy=True) for name in outputs]

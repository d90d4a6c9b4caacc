"""Static int8 quantization of an export (QDQ graphs from ONNX Runtime's quantizer or OpenVINO's NNCF),
calibrated on real frame pairs.

Both graphs are quantized: the backbone is calibrated on the frames of the calibration pairs, the head on the
fp32 backbone's features of the same pairs (t-1, t), so the head sees the feature statistics it meets while
tracking. The result is ``backbone.int8.onnx`` + ``head.int8.onnx`` beside the fp32 graphs and an ``int8`` variant
in ``model.json`` (with the calibration settings and source). ``OnnxBackend(DIR, precision="int8")`` runs it.

Calibration frames come from a VisDrone split (``sequences/``), a folder of images or a video
(:func:`calibration_pairs`); the benchmark calibrates on its own frames.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Literal, Sequence

import numpy as np

from mttjdt.config import to_dict
from mttjdt.deploy.export import HEAD_OUTPUTS, VARIANT_FILES, ExportManifest, read_manifest, sha256_file, write_manifest
from mttjdt.errors import InputError

__all__ = ["QuantizeConfig", "calibration_pairs", "quantize_export", "output_conv_nodes", "u8s8_pair_sum_bound",
           "INT16_MAX"]

#: The largest value of the 16-bit lanes in which AVX2 (without VNNI) adds pairs of uint8 x int8 products.
INT16_MAX = 32767


@dataclass(frozen=True)
class QuantizeConfig:
    """Settings of the static int8 quantization (onnxruntime.quantization.quantize_static, QDQ format)."""

    #: Number of (t-1, t) frame pairs used to calibrate; more = steadier ranges, slower calibration.
    num_pairs: int = 16
    #: How activation ranges are estimated: "minmax" (fast, the default), "entropy" or "percentile"
    #: (histogram based; slower and memory hungry at full resolution, more robust to outliers).
    calibrate_method: Literal["minmax", "entropy", "percentile"] = "minmax"
    #: One weight scale per output channel (much better accuracy for convs; what the measured 89 ms used).
    per_channel: bool = True
    #: Activation integer type: "uint8" (U8S8, the fast path of x86 VNNI kernels) or "int8".
    activation_type: Literal["uint8", "int8"] = "uint8"
    #: Symmetric activation ranges (zero point 0). False suits post-ReLU activations.
    activation_symmetric: bool = False
    #: Quantize weights to 7 bits ([-64, 64]) instead of 8. On x86 CPUs without VNNI (e.g. AVX2-only AMD EPYC)
    #: ONNX Runtime's U8S8 kernels add pairs of uint8 x int8 products in saturating 16 bits: 8-bit weights can
    #: overflow them (2 * 255 * 127 > 32767; measured there: int8-vs-fp32 output correlation 0.958), 7-bit weights
    #: cannot (2 * 255 * 64 = 32640), so a 7-bit file computes the same integers on every kind. The bit costs
    #: accuracy: on the demo's held-out split the packaged model in 8-bit int8 scored MOTA 41.51 (fp32 41.50), in
    #: 7-bit 40.94. False (default): the accurate file for VNNI machines (``auto`` runs it there and fp32
    #: elsewhere); True: for AVX2-only deployment when 0.56 MOTA points buy the speed (run with --precision int8).
    reduce_range: bool = False
    #: Head outputs whose last conv stays fp32. The regression map goes through exp(), which turns quantization
    #: steps into pixel errors, so "reg" is kept by default; the class/ID/centre-ness logits tolerate int8. Each
    #: kept conv costs (about 10 ms per output at 1088x608 on 2 cores, mostly layout conversions); empty = all int8.
    fp32_outputs: tuple[str, ...] = ("reg",)
    #: Op types quantized in the backbone graph; empty = every type onnxruntime can quantize.
    backbone_op_types: tuple[str, ...] = ()
    #: Op types quantized in the head graph. Only convs by default: the head shares its conv weights over the
    #: FPN levels and normalises with GroupNorm, which onnxruntime's QDQ quantizer cannot take whole (it fails on
    #: shared quantization parameters); the convs are where the time goes.
    head_op_types: tuple[str, ...] = ("Conv",)
    #: Run onnxruntime's quantization pre-processing (shape inference, graph optimisation) first (recommended).
    preprocess: bool = True
    #: Which post-training quantizer writes the QDQ graphs: "onnxruntime" (``quantize_static`` with the settings
    #: above) or "nncf" (OpenVINO's NNCF, ``nncf.quantize`` on the ONNX graphs: its default mixed preset --
    #: symmetric per-channel int8 weights, asymmetric uint8 activations -- with its bias correction, the ranges
    #: from the same calibration pairs; ``fp32_outputs`` become its ignored scope). NNCF's graphs are meant for
    #: OpenVINO; ``calibrate_method``, ``reduce_range``, ``activation_*`` and the op-type lists are onnxruntime's
    #: and must stay at their defaults with it.
    quantizer: Literal["onnxruntime", "nncf"] = "onnxruntime"

    def __post_init__(self):
        unknown = sorted(set(self.fp32_outputs) - set(HEAD_OUTPUTS))
        if unknown:
            raise ValueError(f"fp32_outputs: unknown head output(s) {unknown}; known: {list(HEAD_OUTPUTS)}")
        if self.num_pairs < 1:
            raise ValueError(f"num_pairs must be >= 1, got {self.num_pairs}")
        if self.quantizer not in ("onnxruntime", "nncf"):
            raise ValueError(f"quantizer must be 'onnxruntime' or 'nncf', got {self.quantizer!r}")
        if self.quantizer == "nncf":
            ort_only = {"calibrate_method": "minmax", "reduce_range": False, "activation_type": "uint8",
                        "activation_symmetric": False, "per_channel": True}
            changed = sorted(k for k, v in ort_only.items() if getattr(self, k) != v)
            if changed:
                raise ValueError(f"quantizer nncf: {changed} are onnxruntime's settings (NNCF uses its own preset)")


def _even_indices(n_avail: int, k: int) -> list[int]:
    """k indices spread evenly over 0..n_avail-1 (all of them if k >= n_avail)."""
    if n_avail <= 0:
        return []
    if k >= n_avail:
        return list(range(n_avail))
    return sorted({int(round(v)) for v in np.linspace(0, n_avail - 1, k)})


def calibration_pairs(path: str | Path, num_pairs: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Up to ``num_pairs`` consecutive frame pairs ``(frame t-1, frame t)`` (uint8 RGB) spread over ``path``.

    ``path``: a VisDrone split (a folder with ``sequences/``), a folder of images (one sequence) or a video.
    Pairs are spread evenly over the sequences and over each sequence's frames.
    """
    from mttjdt.data.visdrone import list_images, open_split, read_image

    path = Path(path)
    streams: list[tuple[int, callable]] = []  # (num_frames, frame(i) 0-based)
    if (path / "sequences").is_dir():
        split = open_split(path, require_annotations=False, check_frame_sizes=False)
        for seq in split.sequences:
            streams.append((seq.num_frames, lambda i, s=seq: s.image(i + 1)))
    elif path.is_dir():
        images = list_images(path)
        streams.append((len(images), lambda i, ims=images: read_image(ims[i])))
    elif path.is_file():
        from mttjdt.infer.sources import open_source

        frames = [img for _, img in open_source(path)]  # a video: read once, sequentially
        streams.append((len(frames), lambda i, fr=frames: fr[i]))
    else:
        raise InputError("calibration data not found (a VisDrone split, an image folder or a video)", path)
    streams = [s for s in streams if s[0] >= 2]
    if not streams:
        raise InputError("calibration data needs at least one sequence of two or more frames", path)
    per_stream = [num_pairs // len(streams) + (1 if i < num_pairs % len(streams) else 0) for i in range(len(streams))]
    pairs = []
    for (n, frame), k in zip(streams, per_stream):
        for i in _even_indices(n - 1, k):
            pairs.append((frame(i), frame(i + 1)))
    return pairs


class _ListReader:
    """onnxruntime CalibrationDataReader over a list of feed dicts."""

    def __init__(self, feeds: list[dict[str, np.ndarray]]):
        self._feeds = feeds
        self._it = iter(feeds)

    def get_next(self):
        return next(self._it, None)

    def rewind(self):
        self._it = iter(self._feeds)


def output_conv_nodes(model_path: str | Path, outputs: Sequence[str] | None = None) -> list[str]:
    """Names of the Conv nodes nearest to the graph outputs ``outputs`` (None = all), walking back through
    non-Conv nodes."""
    import onnx

    g = onnx.load(str(model_path)).graph
    names = [o.name for o in g.output]
    if outputs is not None:
        unknown = sorted(set(outputs) - set(names))
        if unknown:
            raise ValueError(f"no graph output(s) {unknown}; outputs are {names}")
        names = [n for n in names if n in set(outputs)]
    producer = {out: node for node in g.node for out in node.output}
    found, seen = [], set()
    stack = list(names)
    while stack:
        t = stack.pop()
        node = producer.get(t)
        if node is None or id(node) in seen:
            continue
        seen.add(id(node))
        if node.op_type == "Conv":
            found.append(node.name)
            continue
        stack.extend(node.input)
    return sorted(found)


def u8s8_pair_sum_bound(model_path: str | Path) -> int:
    """The largest |sum of two uint8 x int8 products| the int8 convolutions of a QDQ graph can produce: 2 * 255 *
    max |weight| over the convolution weights stored as int8. Without VNNI ONNX Runtime adds such pairs in
    saturating 16-bit lanes, so a bound above :data:`INT16_MAX` means the graph can saturate there; at or below it
    the integer arithmetic is exact on every x86 kind. 0 when no convolution has int8 weights."""
    import onnx
    from onnx import numpy_helper

    g = onnx.load(str(model_path)).graph
    inits = {t.name: t for t in g.initializer}
    producer = {o: n for n in g.node for o in n.output}
    worst = 0
    for n in g.node:
        if n.op_type != "Conv" or len(n.input) < 2:
            continue
        dq = producer.get(n.input[1])
        if dq is None or dq.op_type != "DequantizeLinear" or dq.input[0] not in inits:
            continue
        w = numpy_helper.to_array(inits[dq.input[0]])
        if w.dtype == np.int8 and w.size:
            worst = max(worst, int(np.abs(w.astype(np.int32)).max()))
    return 2 * 255 * worst


def _quantize_one(src: Path, dst: Path, feeds: list[dict[str, np.ndarray]], qcfg: QuantizeConfig,
                  fp32_outputs: tuple[str, ...], op_types: tuple[str, ...]) -> list[str]:
    from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    methods = {"minmax": CalibrationMethod.MinMax, "entropy": CalibrationMethod.Entropy,
               "percentile": CalibrationMethod.Percentile}
    with tempfile.TemporaryDirectory(dir=dst.parent, prefix=".quant-") as tmp:
        model_in = src
        if qcfg.preprocess:
            model_in = Path(tmp) / "pre.onnx"
            quant_pre_process(str(src), str(model_in))
        excluded = output_conv_nodes(model_in, fp32_outputs) if fp32_outputs else []
        out_tmp = Path(tmp) / "quant.onnx"
        quantize_static(
            str(model_in),
            str(out_tmp),
            _ListReader(feeds),
            quant_format=QuantFormat.QDQ,
            op_types_to_quantize=list(op_types) or None,
            per_channel=qcfg.per_channel,
            reduce_range=qcfg.reduce_range,
            activation_type=QuantType.QUInt8 if qcfg.activation_type == "uint8" else QuantType.QInt8,
            weight_type=QuantType.QInt8,
            nodes_to_exclude=excluded,
            calibrate_method=methods[qcfg.calibrate_method],
            extra_options={"ActivationSymmetric": qcfg.activation_symmetric, "WeightSymmetric": True},
        )
        os.replace(out_tmp, dst)  # same folder tree: atomic
    return excluded


def _quantize_one_nncf(src: Path, dst: Path, feeds: list[dict[str, np.ndarray]], qcfg: QuantizeConfig,
                       fp32_outputs: tuple[str, ...], op_types: tuple[str, ...]) -> list[str]:
    """One graph through NNCF's post-training quantization (ONNX backend): QDQ ONNX out, written atomically.
    ``op_types`` is onnxruntime's restriction and not used: NNCF chooses what to quantize itself."""
    import logging

    import nncf
    import onnx

    logging.getLogger("nncf").setLevel(logging.ERROR)  # its progress bars and notes are not ours to print
    model = onnx.load(str(src))
    excluded = output_conv_nodes(src, fp32_outputs) if fp32_outputs else []
    ignored = nncf.IgnoredScope(names=excluded) if excluded else None
    quantized = nncf.quantize(model, nncf.Dataset(feeds), subset_size=len(feeds), ignored_scope=ignored)
    with tempfile.TemporaryDirectory(dir=dst.parent, prefix=".quant-") as tmp:
        out_tmp = Path(tmp) / "quant.onnx"
        onnx.save(quantized, str(out_tmp))
        os.replace(out_tmp, dst)
    return excluded


def _agreement(model_dir: Path, manifest: ExportManifest, image_feeds, head_feed) -> dict[str, dict[str, float]]:
    """Mean and max |int8 - fp32| of each raw output on one calibration pair (a sanity record for model.json)."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.log_severity_level = 3
    files = VARIANT_FILES["int8"]
    qb = ort.InferenceSession(str(model_dir / files["backbone"]), so, providers=["CPUExecutionProvider"])
    qh = ort.InferenceSession(str(model_dir / files["head"]), so, providers=["CPUExecutionProvider"])
    fh = ort.InferenceSession(str(manifest.graph_path("fp32", "head")), so, providers=["CPUExecutionProvider"])
    levels = manifest.backbone_outputs
    qfeats = [qb.run(levels, f) for f in image_feeds]
    q_out = qh.run(manifest.head_outputs, dict(zip(manifest.head_inputs, qfeats[0] + qfeats[1])))
    f_out = fh.run(manifest.head_outputs, head_feed)
    return {k: {"mean_abs_diff": float(np.mean(np.abs(a - b))), "max_abs_diff": float(np.max(np.abs(a - b)))}
            for k, a, b in zip(manifest.head_outputs, q_out, f_out)}


def quantize_export(
    model_dir: str | Path,
    pairs: Sequence[tuple[np.ndarray, np.ndarray]] | Iterable[tuple[np.ndarray, np.ndarray]],
    qcfg: QuantizeConfig | None = None,
    calibration_source: str = "",
) -> ExportManifest:
    """Quantize the fp32 graphs of ``model_dir`` to static int8 QDQ, calibrated on ``pairs`` of uint8 RGB frames.

    Writes ``backbone.int8.onnx`` and ``head.int8.onnx`` and adds the ``int8`` variant to model.json.
    """
    import onnxruntime as ort

    from mttjdt.deploy.onnx_backend import preprocess_frame_numpy

    qcfg = qcfg or QuantizeConfig()
    model_dir = Path(model_dir)
    manifest = read_manifest(model_dir)
    cfg = manifest.model_config
    pairs = list(pairs)[: qcfg.num_pairs]
    if not pairs:
        raise InputError("no calibration frames", calibration_source or None)
    so = ort.SessionOptions()
    so.log_severity_level = 3
    backbone = ort.InferenceSession(str(manifest.graph_path("fp32", "backbone")), so, providers=["CPUExecutionProvider"])
    image_name = manifest.data["backbone"]["inputs"][0]
    levels = manifest.backbone_outputs
    image_feeds, head_feeds = [], []
    for prev_img, cur_img in pairs:
        if prev_img.shape != cur_img.shape:
            raise InputError(f"calibration pair of two sizes {prev_img.shape} and {cur_img.shape}", calibration_source or None)
        xp = preprocess_frame_numpy(prev_img, cfg.pixel_mean, cfg.pixel_std, cfg.size_divisor, cfg.input_scale)[0]
        xc = preprocess_frame_numpy(cur_img, cfg.pixel_mean, cfg.pixel_std, cfg.size_divisor, cfg.input_scale)[0]
        image_feeds += [{image_name: xp}, {image_name: xc}]
        fp = backbone.run(levels, {image_name: xp})
        fc = backbone.run(levels, {image_name: xc})
        head_feeds.append(dict(zip(manifest.head_inputs, list(fp) + list(fc))))
    del backbone
    files = VARIANT_FILES["int8"]
    excluded = {}
    plan = (("backbone", image_feeds, (), qcfg.backbone_op_types),
            ("head", head_feeds, tuple(qcfg.fp32_outputs), qcfg.head_op_types))
    quantize_one = _quantize_one_nncf if qcfg.quantizer == "nncf" else _quantize_one
    for part, feeds, excl, op_types in plan:
        excluded[part] = quantize_one(manifest.graph_path("fp32", part), model_dir / files[part], feeds, qcfg, excl,
                                      op_types)
    agreement = _agreement(model_dir, manifest, image_feeds[-2:], head_feeds[-1])
    data = dict(manifest.data)
    variants = dict(data["variants"])
    variants["int8"] = {
        **{part: {"file": name, "sha256": sha256_file(model_dir / name)} for part, name in files.items()},
        "quantization": {
            **to_dict(qcfg),
            "format": "QDQ",
            "weight_type": "int8",
            "calibration_pairs": len(pairs),
            "calibration_source": str(calibration_source),
            "calibration_hw": list(pairs[0][1].shape[:2]),
            "fp32_nodes": excluded,
            "agreement_with_fp32": agreement,
            # <= 32767: cannot saturate the 16-bit pair sums of CPUs without VNNI (u8s8_pair_sum_bound)
            "u8s8_pair_sum_bound": {part: u8s8_pair_sum_bound(model_dir / name) for part, name in files.items()},
        },
    }
    data["variants"] = variants
    return write_manifest(model_dir, data)

"""int8's accuracy measured, not assumed: an export's int8 graphs and its fp32 graphs track the same split with the
same tracker, the official VisDrone protocol scores both, and the result is recorded in the export's
``model.json`` (``variants.int8.accuracy``), where :func:`mttjdt.precision.choose_engine` reads it: ``auto`` takes
OpenVINO's int8 only where this measured loss, plus :data:`mttjdt.precision.OV_INT8_LOSS_Z` times its jackknife
error over the split's sequences, is at most :data:`mttjdt.precision.OV_INT8_MAX_MOTA_LOSS` points. The record
keeps each sequence's GT boxes and FN + FP + IDSW for both precisions, so the loss can be pooled again.

Measure on a *tune* split the reported numbers are not computed on (``mttjdt synth`` with its own seed): the record
decides a default, so it must not be chosen on the split a card or a table reports.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from mttjdt.errors import InputError

__all__ = ["jackknife_mota_loss", "measure_int8_accuracy", "record_int8_accuracy"]


def _track_split(backend, split_dir: Path, out_dir: Path, progress: bool) -> dict:
    from mttjdt.data.visdrone import open_split
    from mttjdt.eval import evaluate
    from mttjdt.infer.sources import from_sequence
    from mttjdt.infer.stream import OnlineTracker, config_fingerprint, track_sources
    from mttjdt.model import postprocess_config_for
    from mttjdt.tracking import preset

    post = postprocess_config_for(backend.model_cfg, tuned=backend.tuned_postprocess)
    tracker = preset("mttjdt")
    online = OnlineTracker(backend, post, tracker)
    split = open_split(split_dir)
    track_sources([from_sequence(s) for s in split.sequences], online, out_dir,
                  config_fingerprint(backend.model_cfg, post, tracker, extra={"engine": backend.choice.label}),
                  progress=progress)
    result = evaluate(split_dir, out_dir, protocol="visdrone")
    m = result.overall
    frames = {s.name: s.num_frames for s in split.sequences}
    per_sequence = {name: {"frames": int(frames[name]), "num_objects": int(r["num_objects"]),
                           "errors": int(r["FN"] + r["FP"] + r["IDSW"])}
                    for name, r in result.per_sequence.items()}
    return {"MOTA": float(m["MOTA"]), "IDF1": float(m["IDF1"]), "HOTA": float(m["HOTA"]),
            "per_sequence": per_sequence}


def jackknife_mota_loss(per_sequence: dict) -> tuple[float, float]:
    """The pooled MOTA loss of int8 against fp32 and its jackknife standard error over sequences, both as fractions.

    ``per_sequence``: ``{name: {"num_objects": GT boxes, "errors_fp32": FN+FP+IDSW, "errors_int8": ...}}``. The
    pooled loss is ``(sum errors_int8 - sum errors_fp32) / sum num_objects`` (MOTA's own pooling); the error is the
    leave-one-sequence-out jackknife's, ``sqrt((n-1)/n * sum (loss_(-i) - mean)^2)``: how far the loss measured on
    another draw of as many sequences would move. NaN with fewer than two sequences."""
    import numpy as np

    names = sorted(per_sequence)
    if not names:
        raise InputError("expected at least one sequence to pool a MOTA loss over, got none")
    gt = np.array([per_sequence[n]["num_objects"] for n in names], dtype=float)  # (S,)
    d_err = np.array([per_sequence[n]["errors_int8"] - per_sequence[n]["errors_fp32"] for n in names], dtype=float)
    if gt.sum() <= 0:
        raise InputError("expected ground-truth boxes to pool a MOTA loss over, got 0", ", ".join(names))
    loss = float(d_err.sum() / gt.sum())
    n = len(names)
    if n < 2 or np.any(gt.sum() - gt <= 0):  # one sequence, or one that holds every GT box: nothing to leave out
        return loss, float("nan")
    leave_out = (d_err.sum() - d_err) / (gt.sum() - gt)  # (S,) pooled loss without sequence i
    se = float(np.sqrt((n - 1) / n * np.sum((leave_out - leave_out.mean()) ** 2)))
    return loss, se


def measure_int8_accuracy(export_dir, split_dir, engine: str = "openvino", threads: int | None = None,
                          progress: bool = True) -> dict:
    """Track ``split_dir`` with the export's fp32 and int8 graphs on ``engine`` (``openvino`` or ``onnx``): a dict
    with ``engine``, ``split``, ``mota_fp32``, ``mota_int8``, ``idf1_fp32``, ``idf1_int8`` (fractions), the split's
    ``sequences`` and ``frames``, ``mota_loss_se`` (the loss's jackknife error over sequences, a fraction; None for one
    sequence), ``per_sequence`` (GT boxes and FN+FP+IDSW of each precision) and when."""
    export_dir, split_dir = Path(export_dir), Path(split_dir)
    if not (split_dir / "annotations").is_dir():
        raise InputError("expected a VisDrone split with annotations/ to measure int8's accuracy on", split_dir)
    scores = {}
    for precision in ("fp32", "int8"):
        if engine == "openvino":
            from mttjdt.deploy.openvino_backend import OpenVinoBackend

            backend = OpenVinoBackend(export_dir, threads=threads, precision=precision)
        elif engine == "onnx":
            from mttjdt.deploy.onnx_backend import OnnxBackend

            backend = OnnxBackend(export_dir, providers="cpu", threads=threads, precision=precision)
        else:
            raise InputError(f"engine: expected 'openvino' or 'onnx', got {engine!r}")
        with tempfile.TemporaryDirectory(prefix="mttjdt-int8-acc-") as tmp:
            scores[precision] = _track_split(backend, split_dir, Path(tmp), progress)
    per_sequence = {name: {"frames": row["frames"], "num_objects": row["num_objects"], "errors_fp32": row["errors"],
                           "errors_int8": scores["int8"]["per_sequence"][name]["errors"]}
                    for name, row in scores["fp32"]["per_sequence"].items()}
    _, loss_se = jackknife_mota_loss(per_sequence)
    return {"engine": engine, "split": split_dir.name,
            "mota_fp32": scores["fp32"]["MOTA"], "mota_int8": scores["int8"]["MOTA"],
            "idf1_fp32": scores["fp32"]["IDF1"], "idf1_int8": scores["int8"]["IDF1"],
            "sequences": len(per_sequence), "frames": sum(r["frames"] for r in per_sequence.values()),
            "mota_loss_se": loss_se if loss_se == loss_se else None, "per_sequence": per_sequence,  # JSON: no NaN
            "measured_at": time.strftime("%Y-%m-%dT%H:%M:%S")}


def record_int8_accuracy(export_dir, split_dir, engine: str = "openvino", threads: int | None = None,
                         progress: bool = True) -> dict:
    """:func:`measure_int8_accuracy`, written into ``model.json`` as ``variants.int8.accuracy`` (atomically)."""
    from mttjdt.deploy.export import read_manifest, write_manifest

    manifest = read_manifest(export_dir)
    if "int8" not in manifest.variants:
        raise InputError("this export has no int8 graphs to measure (export with --int8)", export_dir)
    acc = measure_int8_accuracy(export_dir, split_dir, engine, threads, progress)
    data = dict(manifest.data)
    data["variants"] = {**data["variants"], "int8": {**data["variants"]["int8"], "accuracy": acc}}
    write_manifest(export_dir, data)
    return acc

"""The ``int8_rule`` report block: what ``auto`` makes of each int8 export's accuracy record, and whether the record
foretold the held-out split (``scripts/openvino_study.sh``'s folder: ``<model>-<graphs>.model.json`` copies, the
``mttjdt eval --json`` of each tracked run, ``track_timings.csv``).

Per export: the MOTA loss of int8 against fp32 on its tune split with its jackknife error over sequences, the bound
:func:`mttjdt.precision.choose_engine` compares with :data:`~mttjdt.precision.OV_INT8_MAX_MOTA_LOSS`, the verdict,
and the loss on the demo's held-out split pooled the same way. Then one line per model: what ``auto`` runs with the
fastest export it accepts, against fp32."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from mttjdt.deploy.accuracy import jackknife_mota_loss
from mttjdt.errors import InputError
from mttjdt.precision import OV_INT8_LOSS_Z, OV_INT8_MAX_MOTA_LOSS, int8_loss_bound
from mttjdt.studies.report_io import read_csv

__all__ = ["int8_rule_block", "int8_auto_block", "heldout_loss"]

_GRAPHS = {"w8": "ONNX Runtime's, 8-bit weights", "w7": "ONNX Runtime's, 7-bit weights", "nncf": "NNCF's"}


def heldout_loss(fp32_eval: Path, int8_eval: Path) -> tuple[float, float]:
    """The pooled MOTA loss of int8 against fp32 on a split and its jackknife error (fractions), from the two
    ``mttjdt eval --json`` files' per-sequence FN, FP, IDSW and GT boxes."""
    a, b = json.loads(Path(fp32_eval).read_text()), json.loads(Path(int8_eval).read_text())
    seqs = sorted(k for k in a if k not in ("OVERALL", "per_class"))
    if seqs != sorted(k for k in b if k not in ("OVERALL", "per_class")):
        raise InputError(f"int8_rule: the two runs scored different sequences ({fp32_eval.name}, {int8_eval.name})",
                         int8_eval)

    def errors(r):
        return int(r["FN"]) + int(r["FP"]) + int(r["IDSW"])

    return jackknife_mota_loss({s: {"num_objects": int(a[s]["num_objects"]), "errors_fp32": errors(a[s]),
                                    "errors_int8": errors(b[s])} for s in seqs})


def _fps(timings, model: str, precision: str, graphs: str | None) -> float:
    t = timings[(timings.model == model) & (timings.engine == "openvino") & (timings.precision == precision)]
    if graphs is not None:  # tables from before NNCF have no quantizer column: every int8 row is ONNX Runtime's
        q = t["quantizer"].fillna("") if "quantizer" in t else pd.Series("", index=t.index)
        t = t[q == "nncf"] if graphs == "nncf" else t[(q != "nncf") & (t.weight_bits == int(graphs[1:]))]
    cols = [c for c in ("preprocess_ms", "backbone_ms", "head_ms", "decode_ms", "tracker_ms") if c in t]
    if t.empty:
        return math.nan
    return 1000.0 / float(sum(t[c].mean() for c in cols))


def _fmt(loss: float, se: float) -> str:
    """A loss and its error, both in points."""
    return f"{loss:+.1f}" + ("" if math.isnan(se) else f" +- {se:.1f}")


def int8_rule_block(sources: dict[str, Path]) -> str:
    """``sources``: one folder of ``scripts/openvino_study.sh``. A table of every int8 export recorded there and
    a line per model (see the module's docstring)."""
    table, lines = _rule(sources)
    return "\n".join(table + lines) + "\n"


def int8_auto_block(sources: dict[str, Path]) -> str:
    """The lines of :func:`int8_rule_block` alone: per model, what ``auto`` runs with the fastest export it takes."""
    return "\n".join(_rule(sources)[1][3:]) + "\n"


def _rule(sources: dict[str, Path]) -> tuple[list[str], list[str]]:
    d = Path(next(iter(sources.values()))) if sources else None
    if d is None or not d.is_dir():
        raise InputError("int8_rule: give the study's folder (runs=FOLDER)", d)
    records = sorted(d.glob("*.model.json"))
    if not records:
        raise InputError("int8_rule: no <model>-<graphs>.model.json in the folder (scripts/openvino_study.sh)", d)
    timings = read_csv(d / "track_timings.csv")
    out = ["| model | int8 graphs | tune split | MOTA loss on it (+- error) | bound | `auto` runs | MOTA loss on "
           "demo val (+- error) | frames/s int8 (fp32) |", "|---|---|---|---:|---:|---|---:|---|"]
    best: dict[str, tuple[float, str]] = {}
    models = []
    for rec in records:
        model, graphs = rec.name[: -len(".model.json")].rsplit("-", 1)
        if graphs not in _GRAPHS:
            raise InputError(f"int8_rule: expected <model>-(w8|w7|nncf).model.json, got {rec.name}", rec)
        acc = json.loads(rec.read_text())["variants"]["int8"].get("accuracy")
        if not acc:
            raise InputError("int8_rule: this export's int8 accuracy was never recorded (--accuracy-data)", rec)
        loss, se, bound = int8_loss_bound(acc)  # points, as mttjdt.precision's auto reads the record
        ok = bound <= OV_INT8_MAX_MOTA_LOSS  # NaN (no error recorded) compares False: fp32
        split = f"{acc['split']} ({acc['sequences']} x {acc['frames'] // acc['sequences']})" if "sequences" in acc \
            else acc["split"]
        fp32_ev, int8_ev = d / f"{model}-openvino-fp32-w8.json", d / f"{model}-openvino-int8-{graphs}.json"
        held = _fmt(*(100 * x for x in heldout_loss(fp32_ev, int8_ev))) if fp32_ev.is_file() and int8_ev.is_file() \
            else ""
        fps, fps32 = _fps(timings, model, "int8", graphs), _fps(timings, model, "fp32", None)
        out.append(f"| {model} | {_GRAPHS[graphs]} | {split} | {_fmt(loss, se)} | "
                   f"{'' if math.isnan(bound) else f'{bound:.1f}'} | {'int8' if ok else 'fp32'} | {held} | "
                   f"{'not tracked' if math.isnan(fps) else f'{fps:.1f}'} ({fps32:.1f}) |")
        if model not in models:
            models.append(model)
        if ok and fps == fps and fps > best.get(model, (-1.0, ""))[0]:
            best[model] = (fps, graphs)
    lines = ["", f"`auto` takes an export's int8 graphs where the loss plus {OV_INT8_LOSS_Z:g} errors is at most "
             f"{OV_INT8_MAX_MOTA_LOSS:g} MOTA point. With the fastest export it accepts:", ""]
    for model in models:
        fp = json.loads((d / f"{model}-openvino-fp32-w8.json").read_text())["OVERALL"] \
            if (d / f"{model}-openvino-fp32-w8.json").is_file() else None
        fp_txt = f"{100 * fp['MOTA']:.1f} / {100 * fp['IDF1']:.1f}" if fp else "not tracked"
        fps32 = _fps(timings, model, "fp32", None)
        if model not in best:
            lines.append(f"- `{model}`: no export passes; OpenVINO fp32, {fps32:.1f} fps, MOTA / IDF1 {fp_txt}.")
            continue
        fps, graphs = best[model]
        ev = d / f"{model}-openvino-int8-{graphs}.json"
        o = json.loads(ev.read_text())["OVERALL"] if ev.is_file() else None
        o_txt = f"{100 * o['MOTA']:.1f} / {100 * o['IDF1']:.1f}" if o else "not tracked"
        lines.append(f"- `{model}`: {_GRAPHS[graphs]} int8 graphs, **{fps:.1f} fps** at MOTA / IDF1 {o_txt} on demo "
                     f"val, against OpenVINO fp32's {fps32:.1f} fps at {fp_txt}.")
    return out, lines

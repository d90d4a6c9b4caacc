"""The ``tiny_scale`` report block: the misses of tiny objects at each input scale of the same weights
(``scripts/tiny_scale.sh``: per scale and split, ``mttjdt analyze --errors``'s ``errors.json`` and
``errors_by_cause.csv``, and ``mttjdt track``'s ``manifest.json`` for the cost per frame).

Per split and scale: the misses of the ``never_detected/tiny`` cause (no candidate at all, sqrt(area) < 12 px), those
of the ``below_threshold`` cause (a candidate that scored below its class's threshold), all misses, false positives,
identity switches, MOTA / IDF1 and the network's milliseconds a frame; then each larger scale against the first
one named.
Inference only, the same weights: there is no seed spread to test against, and a scale is chosen on a tune split,
never on these."""

from __future__ import annotations

import json
from pathlib import Path

from mttjdt.errors import InputError
from mttjdt.studies.report_io import read_csv

__all__ = ["tiny_scale_block", "TINY_CAUSE", "BELOW_CAUSE"]

#: The miss cause of the error analysis this block follows.
TINY_CAUSE = "never_detected/tiny"
#: The miss cause a larger input scale moved most on seed 3000 (docs/tiny_objects/), shown beside it.
BELOW_CAUSE = "below_threshold"
_STAGES = ("preprocess", "backbone", "head", "decode", "tracker")


def _one(folder: Path) -> dict:
    errors = folder / "errors" / "errors.json"
    if not errors.is_file():
        raise InputError("tiny_scale: no errors/errors.json (mttjdt analyze --errors)", folder)
    base = json.loads(errors.read_text())["base"]
    causes = read_csv(folder / "errors" / "errors_by_cause.csv")
    misses = causes[causes.kind == "FN"]
    tiny = misses[misses.cause == TINY_CAUSE]["count"]
    below = misses[misses.cause == BELOW_CAUSE]["count"]
    manifest = folder / "track" / "manifest.json"
    if not manifest.is_file():
        raise InputError("tiny_scale: no track/manifest.json (mttjdt track)", folder)
    done = json.loads(manifest.read_text())["done"]
    per_seq = [sum(v["median_ms"].get(s, 0.0) for s in _STAGES) for v in done.values()]  # (sequences,)
    return {"tiny": int(tiny.sum()), "below": int(below.sum()), "fn": int(base["FN"]), "fp": int(base["FP"]),
            "idsw": int(base["IDSW"]), "mota": float(base["MOTA"]), "idf1": float(base["IDF1"]),
            "ms": sum(per_seq) / len(per_seq)}


def tiny_scale_block(sources: dict[str, Path]) -> str:
    """``sources``: label (``x1.2``) -> folder of one scale, holding one folder per split. The first label is the
    reference of the change rows."""
    if len(sources) < 2:
        raise InputError("tiny_scale: give at least two scales (label=folder ...), the first the reference")
    labels = list(sources)
    splits = sorted(p.name for p in Path(sources[labels[0]]).iterdir() if p.is_dir())
    if not splits:
        raise InputError("tiny_scale: no split folders", sources[labels[0]])
    out = [f"| split | input scale | misses `{TINY_CAUSE}` | misses `{BELOW_CAUSE}` | all misses | FP | IDSW | "
           "MOTA / IDF1 | ms a frame (preprocess to tracker) |", "|---|---|---:|---:|---:|---:|---:|---|---:|"]
    changes = []
    for split in splits:
        rows = {lab: _one(Path(sources[lab]) / split) for lab in labels}
        ref = rows[labels[0]]
        for lab in labels:
            r = rows[lab]
            out.append(f"| {split} | {lab} | {r['tiny']:,} | {r['below']:,} | {r['fn']:,} | {r['fp']:,} | "
                       f"{r['idsw']:,} | {100 * r['mota']:.1f} / "
                       f"{100 * r['idf1']:.1f} | {r['ms']:.1f} |")
            if lab != labels[0]:
                changes.append(f"- {split}, {lab} against {labels[0]}: tiny misses {r['tiny'] - ref['tiny']:+,} "
                               f"({100 * (r['tiny'] - ref['tiny']) / max(ref['tiny'], 1):+.0f}%), below the "
                               f"threshold {r['below'] - ref['below']:+,}, all misses "
                               f"{r['fn'] - ref['fn']:+,}, FP {r['fp'] - ref['fp']:+,}, IDSW "
                               f"{r['idsw'] - ref['idsw']:+,}, MOTA {100 * (r['mota'] - ref['mota']):+.1f}, IDF1 "
                               f"{100 * (r['idf1'] - ref['idf1']):+.1f}, cost x{r['ms'] / ref['ms']:.2f} a frame.")
    return "\n".join(out + [""] + changes) + "\n"

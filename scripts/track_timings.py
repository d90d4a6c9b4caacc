#!/usr/bin/env python
"""One table of `mttjdt track`'s per-frame stage medians from the manifests of several runs (issue 33).

    python scripts/track_timings.py OUT.csv RUNS_DIR/ov/*

Each run folder is named ``<model>-<engine>-<precision>[-w<bits>][-nncf]`` (what ``scripts/openvino_study.sh``
makes) and holds the ``manifest.json`` that ``mttjdt track`` writes: per sequence the frame count and the median of
each stage in ms. Writes one row per run and sequence: model, engine, precision, weight_bits (int8 runs only),
quantizer (int8 runs only: ``onnxruntime`` or ``nncf``), sequence, frames, and ``<stage>_ms`` for read, preprocess,
backbone, head, decode and tracker (empty where a run's manifest does not time that stage). The table is what
``mttjdt report``'s ``engine_track`` block reads.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import re
import sys
from pathlib import Path

NAME = re.compile(r"^(?P<model>.+)-(?P<engine>torch|onnx|openvino)-(?P<precision>fp32|bf16|int8)"
                  r"(?:-w(?P<bits>[78]))?(?:-(?P<quantizer>nncf))?$")
STAGES = ("read", "preprocess", "backbone", "head", "decode", "tracker")
COLUMNS = ["model", "engine", "precision", "weight_bits", "quantizer", "sequence", "frames",
           *(f"{s}_ms" for s in STAGES)]


def rows_of(run: Path) -> list[dict]:
    """The rows of one run folder (one per tracked sequence)."""
    from mttjdt.errors import InputError

    m = NAME.match(run.name)
    if m is None:
        raise InputError(f"{run}: expected a folder named <model>-<engine>-<precision>[-w<bits>][-nncf]")
    manifest = run / "manifest.json"
    if not manifest.is_file():
        raise InputError(f"{manifest}: not found (is {run} an `mttjdt track` output?)")
    done = json.loads(manifest.read_text()).get("done", {})
    int8 = m["precision"] == "int8"
    out = []
    for seq, rec in sorted(done.items()):
        ms = rec.get("median_ms", {})
        out.append({"model": m["model"], "engine": m["engine"], "precision": m["precision"],
                    "weight_bits": int(m["bits"] or 8) if int8 else "",  # NNCF's weights are 8-bit
                    "quantizer": (m["quantizer"] or "onnxruntime") if int8 else "",
                    "sequence": seq, "frames": rec.get("frames", ""),
                    **{f"{s}_ms": round(ms[s], 3) if s in ms else "" for s in STAGES}})
    return out


def main(argv: list[str] | None = None) -> int:
    from mttjdt.errors import InputError
    from mttjdt.fileio import atomic_write_text

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path, help="the CSV to write")
    ap.add_argument("runs", nargs="+", type=Path, help="`mttjdt track` output folders")
    a = ap.parse_args(argv)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    try:
        for run in a.runs:
            w.writerows(rows_of(run))
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    atomic_write_text(a.out, buf.getvalue())
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

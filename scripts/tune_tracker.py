#!/usr/bin/env python
"""The tracker's thresholds chosen by MOTA on a tune split, per packaged model, and checked on held-out splits
(issue 36: "every threshold chosen on a tune split ... by MOTA, for each packaged model").

    mttjdt track --weights NAME --data data/tune16 --precision fp32 --out runs/tt/NAME/tune16   # and each held-out
    python scripts/tune_tracker.py --out docs/tracker_tuning/NAME --tune runs/tt/NAME/tune16 data/tune16 \\
        --heldout demo_val runs/tt/NAME/demo_val data/demo_val --heldout seed3000 runs/tt/NAME/eval3000 data/eval3000

The network runs once per split (``mttjdt track`` keeps its detections, ``<seq>.dets.npz``: the model's per-class
thresholds and soft-NMS applied, paired boxes kept); every tracker setting is then a re-run of the tracker over
those caches, written the way ``mttjdt track`` writes (class by track) and scored under the official VisDrone
protocol, all 10 classes. The search, on the tune split only:

1. a grid over the three score thresholds -- ``high_score_thresh`` (first association), ``low_score_thresh``
   (kept for the second association), ``new_track_thresh`` (a birth) -- with ``low < high``;
2. at the best of those, each association limit alone over its values (``second_match_thresh``, then
   ``match_thresh``), keeping a value only where it raises tune MOTA.

The ``mttjdt`` preset is always a candidate, so the choice never scores below it on the tune split. Writes
OUT/grid.csv (every setting tried: tune MOTA, IDF1, HOTA, FP, FN, IDSW), OUT/chosen.json (the chosen settings,
the preset's, the tune scores of both, and each held-out split's overall scores with both) and OUT/heldout.csv
(one row per held-out split and sequence: the preset's and the choice's scores, so that the held-out gain is paired
by sequence; ``mttjdt report``'s ``tracker_tuning`` block reads both). NMS settings are not searched here: the
caches are after NMS (a new NMS needs the network again).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys
import tempfile
from pathlib import Path

import pandas as pd

HIGH = (0.2, 0.3, 0.4, 0.5)
LOW = (0.05, 0.1, 0.2)
NEW = (0.2, 0.3, 0.4, 0.5, 0.6)
LIMITS = {"second_match_thresh": (0.4, 0.5, 0.6, 0.7), "match_thresh": (0.7, 0.8, 0.9)}
KEYS = ("MOTA", "IDF1", "HOTA", "FP", "FN", "IDSW")


def _caches(det_dir: Path) -> dict[str, list]:
    from mttjdt.errors import InputError
    from mttjdt.infer.stream import load_detection_cache

    paths = sorted(Path(det_dir).glob("*.dets.npz"))
    if not paths:
        raise InputError("no detection caches (<seq>.dets.npz): run `mttjdt track` on the split first", det_dir)
    return {p.name[: -len(".dets.npz")]: load_detection_cache(p) for p in paths}


def score(caches: dict[str, list], data: Path, cfg) -> "EvalResult":  # noqa: F821
    """The tracker ``cfg`` over every cached sequence, written as `mttjdt track` writes, scored (VisDrone, all)."""
    from mttjdt.eval import evaluate
    from mttjdt.studies.ablate.stages import retrack_caches

    with tempfile.TemporaryDirectory() as tmp:
        retrack_caches(caches, Path(tmp), cfg, use_chain=True, class_by_track=True)
        return evaluate(data, tmp, protocol="visdrone")


def _row(settings: dict, result) -> dict:
    return {**settings, **{k: float(result.overall[k]) for k in KEYS}}


def search(caches, data, base, progress=print) -> tuple[dict, pd.DataFrame]:
    """(chosen settings, every setting tried) on the tune split; the preset ``base`` is the first candidate."""
    tried = []

    def run(settings: dict) -> float:
        r = _row(settings, score(caches, data, dataclasses.replace(base, **settings)))
        tried.append(r)
        progress(f"  {settings}: MOTA {100 * r['MOTA']:.2f} IDF1 {100 * r['IDF1']:.2f}")
        return r["MOTA"]

    names = ("high_score_thresh", "low_score_thresh", "new_track_thresh")
    start = {n: getattr(base, n) for n in (*names, *LIMITS)}
    best, best_mota = dict(start), run(dict(start))
    for h, lo, nw in itertools.product(HIGH, LOW, NEW):
        s = {**start, "high_score_thresh": h, "low_score_thresh": lo, "new_track_thresh": nw}
        if lo >= h or s == start:
            continue
        m = run(s)
        if m > best_mota:
            best, best_mota = s, m
    for name, values in LIMITS.items():
        for v in values:
            s = {**best, name: v}
            if s == best:
                continue
            m = run(s)
            if m > best_mota:
                best, best_mota = s, m
    return best, pd.DataFrame(tried)


def main(argv: list[str] | None = None) -> int:
    from mttjdt.errors import InputError
    from mttjdt.fileio import atomic_write, atomic_write_text
    from mttjdt.tracking import preset

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for grid.csv, chosen.json, heldout.csv")
    ap.add_argument("--tune", nargs=2, type=Path, required=True, metavar=("CACHES", "DATA"),
                    help="the tune split's `mttjdt track` output (with .dets.npz) and the split itself")
    ap.add_argument("--heldout", nargs=3, action="append", default=[], metavar=("LABEL", "CACHES", "DATA"),
                    help="a held-out split: label, `mttjdt track` output, split (repeatable)")
    ap.add_argument("--preset", default="mttjdt", choices=("mttjdt", "bytetrack"))
    a = ap.parse_args(argv)
    try:
        base = preset(a.preset)
        tune = _caches(a.tune[0])
        held = [(label, _caches(Path(c)), Path(d)) for label, c, d in a.heldout]
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"tune split {a.tune[1]}: {len(tune)} sequences")
    chosen, grid = search(tune, a.tune[1], base)
    a.out.mkdir(parents=True, exist_ok=True)
    with atomic_write(a.out / "grid.csv") as fh:
        grid.to_csv(fh, index=False, float_format="%.6g")
    start = grid.iloc[0].to_dict()
    top = grid.loc[grid["MOTA"].idxmax()].to_dict()
    record = {"preset": a.preset, "tune_split": str(a.tune[1]), "tune_sequences": len(tune),
              "chosen": {k: v for k, v in chosen.items() if getattr(base, k) != v},
              "preset_values": {k: getattr(base, k) for k in chosen},
              "tune_preset": {k: start[k] for k in KEYS}, "tune_chosen": {k: top[k] for k in KEYS},
              "settings_tried": len(grid)}
    rows = []
    cfg = dataclasses.replace(base, **chosen)
    record["heldout"] = {}
    for label, caches, data in held:
        r0, r1 = score(caches, data, base), score(caches, data, cfg)
        record["heldout"][label] = {"split": str(data), "sequences": len(r0.per_sequence),
                                    "preset": {k: float(r0.overall[k]) for k in KEYS},
                                    "chosen": {k: float(r1.overall[k]) for k in KEYS}}
        for seq in sorted(r0.per_sequence):
            rows.append({"split": label, "sequence": seq,
                         **{f"{k}_preset": float(r0.per_sequence[seq][k]) for k in KEYS},
                         **{f"{k}_chosen": float(r1.per_sequence[seq][k]) for k in KEYS}})
        print(f"{label}: MOTA {100 * r0.overall['MOTA']:.2f} -> {100 * r1.overall['MOTA']:.2f}, "
              f"IDF1 {100 * r0.overall['IDF1']:.2f} -> {100 * r1.overall['IDF1']:.2f}")
    atomic_write_text(a.out / "chosen.json", json.dumps(record, indent=2) + "\n")
    with atomic_write(a.out / "heldout.csv") as fh:
        pd.DataFrame(rows).to_csv(fh, index=False, float_format="%.6g")
    print(f"chosen on tune: {record['chosen'] or 'the preset'}; MOTA {100 * start['MOTA']:.2f} -> "
          f"{100 * top['MOTA']:.2f}; wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python
"""Class by track (issue 36): every result row labelled with the class its track's whole life voted for
(``mttjdt.tracking.relabel.relabel_by_track``) against the online vote (``class_vote``: the class of the scores so
far), on the same detections: the packaged model's detection caches of held-out splits, each tracked once with the
``mttjdt`` preset and written both ways, scored under the official VisDrone protocol (all classes).

    python scripts/class_by_track.py --caches 'runs/sweeps5/*/detections/*/seed*' --data-of sweep \\
        --out docs/class_by_track/runs.csv

``--data-of sweep``: a cache folder ``<sweep>/detections/<level>/seed<s>`` is scored against ``<sweep>/data/<level>/
seed<s>`` (the layout of ``mttjdt sweep``); a split met twice (every factor's base level is the same controlled split)
counts once. Writes one row per split (MOTA, IDF1, FP, FN, IDSW both ways) and
``effects.csv`` beside it: the paired difference per metric, its 95% interval, p and Holm's correction across the
metrics.
"""

from __future__ import annotations

import argparse
import glob
import json
import tempfile
from pathlib import Path


def main() -> int:
    import pandas as pd

    from mttjdt.data.visdrone import write_results
    from mttjdt.eval import evaluate
    from mttjdt.fileio import atomic_write
    from mttjdt.infer.stream import load_detection_cache, retrack_cache
    from mttjdt.studies.ablate.effects import holm, paired_t
    from mttjdt.tracking import preset
    from mttjdt.tracking.relabel import relabel_by_track

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--caches", required=True, help="glob of detection-cache folders (<seq>.dets.npz inside)")
    ap.add_argument("--data-of", choices=("sweep",), default="sweep")
    ap.add_argument("--out", required=True, type=Path)
    args = ap.parse_args()
    from mttjdt.studies.ablate.splits import split_fingerprint

    rows, seen = [], set()
    for det_dir in sorted(Path(p) for p in glob.glob(args.caches)):
        caches = sorted(det_dir.glob("*.dets.npz"))
        data = det_dir.parents[2] / "data" / det_dir.parent.name / det_dir.name
        if not caches or not (data / "annotations").is_dir():
            continue
        # the generator's own hash of the split's settings and seed (a strided split: its source's and the stride);
        # annotations alone would merge the light levels, which differ only in their pictures
        man, marker = data / "synth_manifest.json", data / ".strided_from"
        fp = (json.loads(man.read_text()).get("hash") if man.is_file() else
              marker.read_text() if marker.is_file() else split_fingerprint(data))
        if fp in seen:  # every factor's base level is the same split (the controlled base): count it once
            continue
        seen.add(fp)
        row = {"factor": det_dir.parents[2].name, "level": det_dir.parent.name, "seed": int(det_dir.name[4:])}
        tracked = [(c.name[: -len(".dets.npz")], retrack_cache(load_detection_cache(c), preset("mttjdt"))[0])
                   for c in caches]  # rows (M, 8): frame, id, x1, y1, x2, y2, score, category
        for mode in ("online", "by_track"):
            with tempfile.TemporaryDirectory(prefix="mttjdt-cbt-") as tmp:
                for name, r in tracked:
                    cls = r[:, 7] if mode == "online" else relabel_by_track(r[:, 1], r[:, 7], r[:, 6])
                    write_results(Path(tmp) / f"{name}.txt", r[:, 0], r[:, 1], r[:, 2:6], r[:, 6], cls)
                m = evaluate(data, tmp).overall
            row.update({f"{k}_{mode}": float(m[k]) for k in ("MOTA", "IDF1", "FP", "FN", "IDSW")})
        rows.append(row)
        print(row, flush=True)
    runs = pd.DataFrame(rows)
    effects = []
    for k in ("MOTA", "IDF1", "FP", "FN", "IDSW"):
        scale = 100.0 if k in ("MOTA", "IDF1") else 1.0
        d = scale * (runs[f"{k}_by_track"] - runs[f"{k}_online"])
        lo, hi, p = paired_t(d.to_numpy(float))
        effects.append({"metric": k, "n": len(d), "effect": float(d.mean()), "ci_low": lo, "ci_high": hi,
                        "p_value": p, "better_on": int((d > 0).sum() if k in ("MOTA", "IDF1") else (d < 0).sum()),
                        "worse_on": int((d < 0).sum() if k in ("MOTA", "IDF1") else (d > 0).sum())})
    eff = pd.DataFrame(effects)
    eff["p_holm"] = holm(eff["p_value"].to_numpy(float))
    eff["finding"] = eff["p_holm"] < 0.05
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(args.out) as fh:
        runs.to_csv(fh, index=False, float_format="%.6g")
    with atomic_write(args.out.with_name("effects.csv")) as fh:
        eff.to_csv(fh, index=False, float_format="%.6g")
    print(eff.to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

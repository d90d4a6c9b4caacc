"""One tracker change at a time on the camera-motion benchmark, and on a model's cached detections (issue 24).

    # the mttjdt preset with overrides, on scene seeds 2 and 3 (tuning seeds; the report uses 0 and 1)
    python scripts/tracker_variants.py camera --seeds 2,3 --set report_new_min_score=0.8 --set confirm_match_thresh=0.8
    # the same overrides on seeds 0 and 1, each run also against the oracle of docs/peers/camera_motion_rows.csv
    python scripts/tracker_variants.py camera --seeds 0,1 --set report_new_min_score=0.8
    # re-tracking a model's detection caches (mttjdt track --out RESULTS) on its split, VisDrone protocol
    python scripts/tracker_variants.py detections --data data/demo/val --results runs/peers/track_default \
        --set report_new_min_score=0.8

``camera``: every (sequence, seed) run of the 17 real camera motions, the preset with the overrides against the
preset as it is (``--base-set`` changes the baseline instead), IDF1 (py-motmetrics at IoU 0.5) and MOTA; on seeds
that the committed peers table has, also against the oracle (per run the best true-motion BoT-SORT). Prints one
line per run and a summary: mean IDF1 and MOTA, the mean difference, on how many runs the variant is ahead.
``detections``: the preset with the overrides over ``mttjdt track``'s ``<seq>.dets.npz`` (paired boxes included),
scored over the split like the model cards (MOTA, IDF1, HOTA, IDSW).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import sys
import tempfile
from multiprocessing import Pool
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GMC = ROOT / ".." / "shared" / "data" / "visdrone-camera-motion"
ROWS = ROOT / "docs" / "peers" / "camera_motion_rows.csv"


def _cfg(overrides: list[str]):
    from mttjdt.config import apply_overrides
    from mttjdt.tracking import preset

    return apply_overrides(preset("mttjdt"), overrides)


def _run(job):
    """IDF1 and MOTA of one (sequence, seed) with the preset + overrides (rows xywh, as the benchmark scores)."""
    name, seed, overrides, gmc = job
    from mttjdt.bench.camera import CameraBenchConfig, gt_rows, make_sequence, run_tracker
    from mttjdt.bench.peers import score_rows
    from mttjdt.data.camera_motion import read_gmc_file

    seq = make_sequence(name, read_gmc_file(Path(gmc) / f"GMC-{name}.txt"),
                        dataclasses.replace(CameraBenchConfig(), seed=seed))
    s = score_rows(gt_rows(seq), run_tracker(seq, _cfg(overrides), use_pairs=True))
    return name, seed, s["IDF1"], s["MOTA"]


def _oracle() -> dict[tuple[int, str], float]:
    """Per (seed, sequence) the best IDF1 of the true-motion BoT-SORTs in the committed peers table."""
    from mttjdt.bench.peers import ORACLE_FAMILIES

    best: dict[tuple[int, str], float] = {}
    if not ROWS.is_file():
        return best
    for r in csv.DictReader(ROWS.open()):
        if r["family"] in ORACLE_FAMILIES and r["IDF1"]:
            k = (int(r["seed"]), r["sequence"])
            best[k] = max(best.get(k, 0.0), float(r["IDF1"]))
    return best


def camera(a) -> None:
    names = sorted(p.name[4:-4] for p in Path(a.gmc).glob("GMC-*.txt"))
    if a.sequences:
        names = [n for n in names if any(s in n for s in a.sequences.split(","))]
    seeds = [int(s) for s in a.seeds.split(",")]
    jobs = [(n, s) for n in names for s in seeds]
    with Pool(a.workers) as pool:
        var = pool.map(_run, [(n, s, a.set, str(a.gmc)) for n, s in jobs])
        base = pool.map(_run, [(n, s, a.base_set, str(a.gmc)) for n, s in jobs])
    oracle = _oracle()
    d_base, d_oracle = [], []
    for (n, s, idf1, mota), (_, _, b_idf1, _) in zip(var, base):
        d_base.append(idf1 - b_idf1)
        o = oracle.get((s, n))
        line = f"{n} seed {s}: IDF1 {idf1:.4f} MOTA {mota:.4f}  vs base {idf1 - b_idf1:+.4f}"
        if o is not None:
            d_oracle.append(idf1 - o)
            line += f"  vs oracle {idf1 - o:+.4f}"
        print(line)
    print(f"set {a.set} (base {a.base_set}) over {len(var)} runs: IDF1 {np.mean([v[2] for v in var]):.4f} "
          f"(base {np.mean([b[2] for b in base]):.4f}), MOTA {np.mean([v[3] for v in var]):.4f} "
          f"(base {np.mean([b[3] for b in base]):.4f}); vs base {np.mean(d_base):+.4f}, ahead on "
          f"{sum(x > 0 for x in d_base)}, behind on {sum(x < 0 for x in d_base)}", end="")
    if d_oracle:
        print(f"; vs oracle {np.mean(d_oracle):+.4f}, ahead on {sum(x > 0 for x in d_oracle)} of {len(d_oracle)}, "
              f"worst {min(d_oracle):+.4f}")
    else:
        print()


def detections(a) -> None:
    from mttjdt.eval import evaluate
    from mttjdt.studies.ablate.stages import retrack_dir

    with tempfile.TemporaryDirectory() as tmp:
        retrack_dir(Path(a.results), Path(tmp), _cfg(a.set), use_chain=True)
        m = evaluate(a.data, tmp, protocol="visdrone").overall
    print(f"set {a.set}: MOTA {100 * m['MOTA']:.2f}  IDF1 {100 * m['IDF1']:.2f}  HOTA {100 * m['HOTA']:.2f}  "
          f"IDSW {int(m['IDSW'])}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    c = sub.add_parser("camera", help="the camera-motion benchmark")
    c.add_argument("--seeds", default="2,3")
    c.add_argument("--sequences", default="", help="comma-separated name parts (default: all 17)")
    c.add_argument("--gmc", type=Path, default=GMC)
    c.add_argument("--base-set", action="append", default=[], metavar="NAME=VALUE")
    c.add_argument("--workers", type=int, default=2)
    d = sub.add_parser("detections", help="a model's cached detections")
    d.add_argument("--data", type=Path, required=True)
    d.add_argument("--results", type=Path, required=True)
    for p in (c, d):
        p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a TrackerConfig override")
    a = ap.parse_args()
    camera(a) if a.what == "camera" else detections(a)


if __name__ == "__main__":
    sys.exit(main())

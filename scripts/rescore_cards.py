"""Re-score the packaged models' held-out tracking with the current ``mttjdt`` tracker preset (card ``scores``).

    mttjdt track --model NAME --data data/demo/val --out runs/rescore/NAME/demo_val_seed0
    mttjdt track --model NAME --data data/eval3000 --out runs/rescore/NAME/heldout_seed3000
    python scripts/rescore_cards.py --results runs/rescore --data demo_val_seed0=data/demo/val \
        --data heldout_seed3000=data/eval3000 [--dry-run]

A tracker change moves every card's MOTA / IDF1 without touching the network: this re-tracks the detection caches
``mttjdt track`` wrote (``RESULTS/<model>/<split>/<seq>.dets.npz``: the packaged thresholds applied, paired boxes
kept) with the current preset, scores them under the official VisDrone protocol (all 10 classes) and writes the
tracking metrics into the card (``scores[split]``: MOTA, IDF1, HOTA, Rcll, Prcn, FP, FN, IDSW, MT, ML), with a
``scores_tracker`` note of what was re-scored and how. The detector's own numbers (AP50, pair-link accuracy) and
``without_class_thresholds`` are left as packaged: the network did not change. ``--dry-run`` prints old and new.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

KEYS = ("MOTA", "IDF1", "HOTA", "Rcll", "Prcn", "FP", "FN", "IDSW", "MT", "ML")


def rescore(results_dir: Path, split_dir: Path) -> dict:
    from mttjdt.eval import evaluate
    from mttjdt.studies.ablate.stages import retrack_dir
    from mttjdt.tracking import preset

    with tempfile.TemporaryDirectory() as tmp:
        retrack_dir(results_dir, Path(tmp), preset("mttjdt"), use_chain=True)
        m = evaluate(split_dir, tmp, protocol="visdrone").overall
    return {k: float(m[k]) for k in KEYS}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", type=Path, required=True, help="RESULTS/<model>/<split>/ from mttjdt track")
    ap.add_argument("--data", action="append", required=True, metavar="SPLIT=DIR")
    ap.add_argument("--dry-run", action="store_true")
    a = ap.parse_args()
    from mttjdt.fileio import atomic_write_text
    from mttjdt.model.zoo import WEIGHTS_DIR, list_models

    splits = dict(s.split("=", 1) for s in a.data)
    for name in [c["name"] for c in list_models()]:
        path = Path(WEIGHTS_DIR) / f"{name}.json"
        card = json.loads(path.read_text())
        for split, data in splits.items():
            new = rescore(a.results / name / split, Path(data))
            old = card["scores"].get(split, {})
            print(f"{name} {split}: MOTA {100 * old.get('MOTA', float('nan')):.2f} -> {100 * new['MOTA']:.2f}, "
                  f"IDF1 {100 * old.get('IDF1', float('nan')):.2f} -> {100 * new['IDF1']:.2f}")
            card["scores"].setdefault(split, {}).update(new)
        card["scores_tracker"] = (
            "tracking metrics of " + ", ".join(splits) + " re-scored with the mttjdt tracker preset of the tenth "
            "session (report_new_min_score 0.8, refind_buffer_rate 0.05) over the detection caches of mttjdt track "
            "(scripts/rescore_cards.py); AP50, pair_link_acc and without_class_thresholds are as packaged")
        if not a.dry_run:
            atomic_write_text(path, json.dumps(card, indent=2) + "\n")


if __name__ == "__main__":
    main()

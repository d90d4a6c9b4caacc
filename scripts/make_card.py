"""Card fields of a packaged model from its training run and its held-out scores (scripts/study_eval.py).

    python scripts/make_card.py RUN_DIR OUT.json --scores NAME=SCORES.json [--scores ...] [--extra FIELDS.json]

Writes the fields `mttjdt models --package ... --card OUT.json` adds to the card: training (config, data, steps,
compute, start), scores per held-out split (with the per-class thresholds the package step chooses on the tune
split), and the commands that reproduce the model.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--scores", action="append", default=[], metavar="NAME=FILE")
    ap.add_argument("--extra", type=Path, default=None, help="JSON of further card fields (merged last)")
    args = ap.parse_args()

    from mttjdt.train.state import load_training_state
    from mttjdt.fileio import atomic_write_text

    state, _, _ = load_training_state(args.run_dir / "last.pt")
    history = state.get("history", [])
    card = {
        "training": {
            "config": state["train_config"],
            "steps": state["step"],
            "crops_seen": state["step"] * state["train_config"]["batch_size"],
            "elapsed_s": round(state["elapsed_s"], 1),
            "init_weights": state.get("init_weights"),
            "final_loss": history[-1] if history else None,
        },
        "scores": {},
    }
    for spec in args.scores:
        name, _, path = spec.partition("=")
        s = json.loads(Path(path).read_text())
        trk, det = s["tracking_with_thresholds"], s["detection"]
        card["scores"][name] = {
            **{k: trk[k] for k in ("MOTA", "IDF1", "HOTA", "Rcll", "Prcn", "FP", "FN", "IDSW", "MT", "ML")},
            "mAP50": det["ap50"], "AP50_per_class": det["ap50_per_class"], "AP50_agnostic": det["ap50_agnostic"],
            "pair_link_acc": det["pair_link_acc"],
            "without_class_thresholds": {k: s["tracking"][k] for k in ("MOTA", "IDF1", "HOTA", "Rcll", "Prcn")},
        }
    if args.extra:
        card.update(json.loads(args.extra.read_text()))
    atomic_write_text(args.out, json.dumps(card, indent=2, default=float) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

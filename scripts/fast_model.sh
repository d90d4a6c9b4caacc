#!/usr/bin/env bash
# The fast packaged model (issue 23), end to end: prune the default model to half width (backbone 32 -> 16, FPN
# and head 96 -> 48 channels; 4x fewer FLOPs) and fine-tune it on the default model's own training data, choose its
# input scale on tune16 (of $SCALES), score it on the two held-out splits (thresholds chosen on tune16), package it
# with its card. Each step is skipped when its
# output exists (rerun after an interruption; `mttjdt train --resume` continues a cut training run).
#
#   scripts/fast_model.sh [DATA_DIR] [RUN_DIR] [NAME] [BUDGET_S] [SEED]
#   defaults: data runs/fast_w16f48 mttjdt-synth-w16-fast-v1 3900 0
#
# DATA_DIR must hold pretrain480/, tune16/, demo/val/ and eval3000/ (the commands that make them are in the
# default model's card, `mttjdt models --json`; eval3000 = mttjdt synth DIR --sequences 3 --frames 120 --seed 3000
# --split-name val).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DATA="${1:-data}"
RUN="${2:-runs/fast_w16f48}"
NAME="${3-mttjdt-synth-w16-fast-v1}"  # an empty NAME skips packaging
BUDGET="${4:-3900}"
SEED="${5:-0}"
MTTJDT="${MTTJDT:-$ROOT/.venv/bin/mttjdt}"
PY="${PY:-$ROOT/.venv/bin/python}"
PARENT=mttjdt-synth-w32-v3
SCALES="${SCALES:-1.2 1.3 1.4}"

if [ ! -f "$RUN/model.pt" ]; then
    resume=(); [ -f "$RUN/last.pt" ] && resume=(--resume)
    "$MTTJDT" train --data "$DATA/pretrain480" --out "$RUN" --init-weights "$PARENT" --prune "${resume[@]}" \
        --set model.backbone_width=16 --set model.fpn_channels=48 --set lr=3e-4 --set ema_decay=0.999 \
        --set time_budget_s="$BUDGET" --set num_threads=2 --set seed="$SEED" --set warmup_steps=100 --no-progress
fi
# the input scale is chosen on tune16 (detection mAP50 there), never on the reported splits; each run also scores
# the demo's held-out split at that scale (reported in docs/speed.md, not used for the choice)
for s in $SCALES; do
    [ -f "$RUN/eval_demo_val_s$s/scores.json" ] || "$PY" "$ROOT/scripts/study_eval.py" --weights "$RUN/model.pt" \
        --val "$DATA/demo/val" --tune "$DATA/tune16" --out "$RUN/eval_demo_val_s$s" --threads 2 --input-scale "$s"
done
BEST=$("$PY" -c "import json, sys
runs = {s: json.load(open(f'$RUN/eval_demo_val_s{s}/scores.json'))['tune_detection']['ap50'] for s in sys.argv[1:]}
print(max(runs, key=runs.get))" $SCALES)
echo "input scale chosen on tune16: $BEST"
[ -f "$RUN/eval_eval3000_s$BEST/scores.json" ] || "$PY" "$ROOT/scripts/study_eval.py" --weights "$RUN/model.pt" \
    --val "$DATA/eval3000" --tune "$DATA/tune16" --out "$RUN/eval_eval3000_s$BEST" --threads 2 --input-scale "$BEST"
if [ -n "$NAME" ] && [ ! -f "$ROOT/mttjdt/model/weights/$NAME.pt" ]; then
    "$PY" "$ROOT/scripts/make_card.py" "$RUN" "$RUN/card.json" \
        --scores demo_val_seed0="$RUN/eval_demo_val_s$BEST/scores.json" \
        --scores heldout_seed3000="$RUN/eval_eval3000_s$BEST/scores.json" --extra "$ROOT/scripts/fast_model_card.json"
    "$MTTJDT" models --package "$RUN/model.pt" --name "$NAME" --input-scale "$BEST" --tune-data "$DATA/tune16" \
        --card "$RUN/card.json"
fi

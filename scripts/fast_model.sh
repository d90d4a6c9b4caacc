#!/usr/bin/env bash
# The fast packaged model (issue 23), end to end: prune the default model to half width (backbone 32 -> 16, FPN
# and head 96 -> 48 channels; 4x fewer FLOPs) and fine-tune it on the default model's own training data, score it
# on the two held-out splits (thresholds chosen on tune16), package it with its card. Each step is skipped when its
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
NAME="${3:-mttjdt-synth-w16-fast-v1}"
BUDGET="${4:-3900}"
SEED="${5:-0}"
MTTJDT="${MTTJDT:-$ROOT/.venv/bin/mttjdt}"
PY="${PY:-$ROOT/.venv/bin/python}"
PARENT=mttjdt-synth-w32-v3

if [ ! -f "$RUN/model.pt" ]; then
    resume=(); [ -f "$RUN/last.pt" ] && resume=(--resume)
    "$MTTJDT" train --data "$DATA/pretrain480" --out "$RUN" --init-weights "$PARENT" --prune "${resume[@]}" \
        --set model.backbone_width=16 --set model.fpn_channels=48 --set lr=3e-4 --set ema_decay=0.999 \
        --set time_budget_s="$BUDGET" --set num_threads=2 --set seed="$SEED" --set warmup_steps=100 --no-progress
fi
for split in demo/val eval3000; do
    tag=$(echo "$split" | tr / _)
    [ -f "$RUN/eval_$tag/scores.json" ] || "$PY" "$ROOT/scripts/study_eval.py" --weights "$RUN/model.pt" \
        --val "$DATA/$split" --tune "$DATA/tune16" --out "$RUN/eval_$tag" --threads 2
done
if [ -n "$NAME" ] && [ ! -f "$ROOT/mttjdt/model/weights/$NAME.pt" ]; then
    "$PY" "$ROOT/scripts/make_card.py" "$RUN" "$RUN/card.json" --scores demo_val_seed0="$RUN/eval_demo_val/scores.json" \
        --scores heldout_seed3000="$RUN/eval_eval3000/scores.json" --extra "$ROOT/scripts/fast_model_card.json"
    "$MTTJDT" models --package "$RUN/model.pt" --name "$NAME" --tune-data "$DATA/tune16" --card "$RUN/card.json"
fi

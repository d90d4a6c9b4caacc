#!/usr/bin/env bash
# The fast model's continuation (issue 36), end to end: mttjdt-synth-w16-fast-v1 trained further on its own 480
# training sequences with a fresh schedule (AdamW peak 3e-4, 50 warm-up steps, cosine over BUDGET_S of step time,
# EMA 0.999), one run per seed, the runs side by side at one thread each; each run scored at the parent's input
# scale (1.3, not chosen again) on the demo's held-out split and on seed 3000, with per-class thresholds from tune16;
# the seed with the better tune16 mAP50 (never a reported split) is packaged as NAME with its card. Each step is
# skipped when its output exists (rerun after an interruption; a cut training run continues with --resume).
#
#   scripts/fast_model_v2.sh [DATA_DIR] [RUN_DIR] [NAME] [BUDGET_S] [SEEDS]
#   defaults: data runs/fastc mttjdt-synth-w16-fast-v2 5700 "1 2"
#
# DATA_DIR must hold pretrain480/, tune16/, demo/val/ and eval3000/ (as for scripts/fast_model.sh).
# PARENT (environment; default mttjdt-synth-w16-fast-v1) is the packaged model continued, and CARD_EXTRA (default
# scripts/fast_model_v2_card.json) the card's hand-written fields: the third stage ran with
#   PARENT=mttjdt-synth-w16-fast-v2 CARD_EXTRA=scripts/fast_model_v3_card.json \
#   scripts/fast_model_v2.sh data runs/fast3 "" 4500 "1 2"
# SCALE (default 1.3) is the input scale the runs are scored and packaged at, ARCH (default the fast model's
# "--set model.backbone_width=16 --set model.fpn_channels=48") the architecture settings given to training: a stage
# of the default model is PARENT=mttjdt-synth-w32-v3 SCALE=1.2 ARCH="" (the runs of runs/def4 were started so).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DATA="${1:-data}"
RUN="${2:-runs/fastc}"
NAME="${3-mttjdt-synth-w16-fast-v2}"  # an empty NAME skips packaging
BUDGET="${4:-5700}"
SEEDS="${5:-1 2}"
MTTJDT="${MTTJDT:-$ROOT/.venv/bin/mttjdt}"
PY="${PY:-$ROOT/.venv/bin/python}"
PARENT="${PARENT:-mttjdt-synth-w16-fast-v1}"
CARD_EXTRA="${CARD_EXTRA:-$ROOT/scripts/fast_model_v2_card.json}"
SCALE="${SCALE:-1.3}"
ARCH="${ARCH---set model.backbone_width=16 --set model.fpn_channels=48}"

for s in $SEEDS; do
    if [ ! -f "$RUN/seed$s/model.pt" ]; then
        resume=(); [ -f "$RUN/seed$s/last.pt" ] && resume=(--resume)
        # shellcheck disable=SC2086  # ARCH is a list of settings, split on purpose
        "$MTTJDT" train --data "$DATA/pretrain480" --out "$RUN/seed$s" --init-weights "$PARENT" "${resume[@]}" \
            $ARCH --set lr=3e-4 --set ema_decay=0.999 \
            --set time_budget_s="$BUDGET" --set num_threads=1 --set seed="$s" --set warmup_steps=50 \
            --no-progress > "$RUN/seed$s.log" 2>&1 &
    fi
done
wait
score() {  # score WEIGHTS OUT: demo val then seed 3000, the second reusing the first's tune16 detections
    [ -f "$2/demo_val/scores.json" ] || "$PY" "$ROOT/scripts/study_eval.py" --weights "$1" --val "$DATA/demo/val" \
        --tune "$DATA/tune16" --out "$2/demo_val" --threads 1 --input-scale "$SCALE"
    mkdir -p "$2/eval3000"; [ -e "$2/eval3000/tune" ] || ln -s ../demo_val/tune "$2/eval3000/tune"
    [ -f "$2/eval3000/scores.json" ] || "$PY" "$ROOT/scripts/study_eval.py" --weights "$1" --val "$DATA/eval3000" \
        --tune "$DATA/tune16" --out "$2/eval3000" --threads 1 --input-scale "$SCALE"
}
for s in $SEEDS; do score "$RUN/seed$s/model.pt" "$RUN/seed$s/eval" & done
score "$PARENT" "$RUN/parent/eval" &
wait
BEST=$("$PY" -c "import json, sys
runs = {s: json.load(open(f'$RUN/seed{s}/eval/demo_val/scores.json'))['tune_detection']['ap50'] for s in sys.argv[1:]}
print(max(runs, key=runs.get))" $SEEDS)
echo "seed chosen on tune16 (mAP50): $BEST"
if [ -n "$NAME" ] && [ ! -f "$ROOT/mttjdt/model/weights/$NAME.pt" ]; then
    "$PY" "$ROOT/scripts/make_card.py" "$RUN/seed$BEST" "$RUN/card.json" \
        --scores demo_val_seed0="$RUN/seed$BEST/eval/demo_val/scores.json" \
        --scores heldout_seed3000="$RUN/seed$BEST/eval/eval3000/scores.json" \
        --extra "$CARD_EXTRA"
    # the same architecture at the same input scale runs at the parent's speed: its measured figures, so marked
    # (with the model they were measured with, where the parent carries them from its own parent)
    "$PY" -c "import json, sys
from mttjdt.model.zoo import resolve_weights
card = json.load(open(sys.argv[1]))
parent = json.load(open(str(resolve_weights(sys.argv[2])).replace('.pt', '.json')))
with_ = parent['speed'].get('measured_with', sys.argv[2] + ' (the same architecture and input scale)')
card['speed'] = {**parent['speed'], 'measured_with': with_}
open(sys.argv[1], 'w').write(json.dumps(card, indent=2) + '\\n')" "$RUN/card.json" "$PARENT"
    "$MTTJDT" models --package "$RUN/seed$BEST/model.pt" --name "$NAME" --input-scale "$SCALE" \
        --tune-data "$DATA/tune16" --card "$RUN/card.json"
fi

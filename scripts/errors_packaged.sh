#!/usr/bin/env bash
# Why each error happened, for the default packaged model on the demo's held-out split (seed 0) and on seed 3000
# (issue 22; the tables of docs/errors.md):  scripts/errors_packaged.sh [DATA_DIR] [OUT_DIR]
set -euo pipefail
DATA=${1:-data}
OUT=${2:-runs/errors}
BIN=${MTTJDT_BIN:-.venv/bin/mttjdt}
"$BIN" synth "$DATA/demo_val" --sequences 3 --frames 120 --seed 0 --split-name val --workers 2 --no-progress
"$BIN" synth "$DATA/eval3000" --sequences 3 --frames 120 --seed 3000 --split-name val --workers 2 --no-progress
for split in demo_val eval3000; do
    "$BIN" track --data "$DATA/$split" --out "$OUT/track_$split" --no-progress
    "$BIN" analyze --errors --data "$DATA/$split" --pred "$OUT/track_$split" --out "$OUT/errors_$split" \
        --weights mttjdt-synth-w32-v3 --no-progress
done

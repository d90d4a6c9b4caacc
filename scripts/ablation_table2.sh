#!/usr/bin/env bash
# The paper's Table 2 on the synthetic benchmark, as shipped in docs/ablation/ (issue 21).
#
#   scripts/ablation_table2.sh [DATA_DIR] [OUT_DIR] [BUDGET_STEPS] [REPEATS] [THREADS]
#
# Training data: the packaged model's own (480 sequences x 15 frames, seeds 1000 and 1001, split name `pretrain`).
# Evaluation: 6 held-out sequences x 120 frames from seeds 3000 and 3001 (split name `val`), which no training split
# of any packaged model used. Every configuration's backbone starts from the packaged model's; FPN and head start
# fresh. Repeats are added one at a time (each `mttjdt ablate` call reuses every finished stage), so an interrupted
# run resumes where it stopped and a partial run already has a complete table with fewer seeds. Both protocols are
# scored from the same models and detections; each protocol's tables are copied to OUT_DIR/<protocol>/.
# EXECUTOR_ARGS="--executor ray [--ray-address ADDRESS]": the trainings as Ray tasks (docs/studies.md); FIRST_SEED
# (default 0): the seed of the first repeat, so more seeds can be added in a separate output folder; ABLATE_ARGS:
# further `mttjdt ablate` options (e.g. "--precision fp32" to keep a seed on another CPU kind in one precision).
set -euo pipefail
DATA=${1:-data}
OUT=${2:-runs/ablation_table2}
BUDGET=${3:-1200}
REPEATS=${4:-3}
THREADS=${5:-2}
BIN=${MTTJDT_BIN:-.venv/bin/mttjdt}

if [ -z "${SKIP_SYNTH:-}" ]; then  # SKIP_SYNTH=1: the splits are there (the generator would only re-check them)
"$BIN" synth "$DATA/pretrain" --sequences 240 --frames 15 --seed 1000 --split-name pretrain --workers 2 --no-progress
"$BIN" synth "$DATA/pretrain1001" --sequences 240 --frames 15 --seed 1001 --split-name pretrain --workers 2 --no-progress
"$BIN" synth "$DATA/eval3000" --sequences 3 --frames 120 --seed 3000 --split-name val --workers 2 --no-progress
"$BIN" synth "$DATA/eval3001" --sequences 3 --frames 120 --seed 3001 --split-name val --workers 2 --no-progress
fi
link_split() {  # link_split OUT_SPLIT SRC_SPLIT... : one split folder of links to the sequences of several
    local dst=$1; shift
    mkdir -p "$dst"/{sequences,annotations,camera_motion}
    for s in "$@"; do for d in sequences annotations camera_motion; do
        for f in "$s/$d"/*; do ln -sfn "$(realpath "$f")" "$dst/$d/"; done
    done; done
}
link_split "$DATA/pretrain480" "$DATA/pretrain" "$DATA/pretrain1001"
link_split "$DATA/heldout3000_3001" "$DATA/eval3000" "$DATA/eval3001"

run_ablate() {  # run_ablate REPEATS PROTOCOL
    "$BIN" ablate --train "$DATA/pretrain480" --val "$DATA/heldout3000_3001" --out "$OUT" \
        --budget "$BUDGET" --repeats "$1" --seed "${FIRST_SEED:-0}" --threads "$THREADS" --protocol "$2" \
        --backbone-weights mttjdt-synth-w32-v3 --no-progress ${EXECUTOR_ARGS:-} ${ABLATE_ARGS:-}
    mkdir -p "$OUT/$2"
    cp "$OUT"/table.md "$OUT"/table.csv "$OUT"/runs.csv "$OUT"/tracker_table.md "$OUT"/tracker_table.csv \
        "$OUT"/ablation.json "$OUT/$2/"
    rm -rf "$OUT/$2/plots"; cp -r "$OUT/plots" "$OUT/$2/plots"
    # each run's metrics.json (per-sequence scores) as this protocol scored it: the next protocol rewrites them
    (cd "$OUT" && find runs -name metrics.json | while read -r f; do
        mkdir -p "$2/metrics/$(dirname "$f")"; cp "$f" "$2/metrics/$f"; done)
}
for r in $(seq 1 "$REPEATS"); do run_ablate "$r" visdrone; done
run_ablate "$REPEATS" mot   # re-scores only: models and detections are reused

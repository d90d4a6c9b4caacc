#!/usr/bin/env bash
# Issue 33: OpenVINO's int8 against fp32 for both packaged models, measured, and the engines timed.
#   scripts/openvino_study.sh [RUNS_DIR]    (RUNS_DIR default runs; needs RUNS/data/demo_val from
#                                            scripts/errors_packaged.sh)
# 1. exports with int8 graphs, 8-bit and 7-bit weights, calibrated on 32 pairs of a training-distribution split
#    (seed 7000) and their int8 accuracy recorded on a tune split (seed 7001; never the reported one);
# 2. the demo's held-out split (seed 0) tracked with every engine x precision x weight-bits that auto can pick;
# 3. `mttjdt bench model` at 960x540, 2 threads, every engine.
set -euo pipefail
RUNS=${1:-runs}
BIN=${MTTJDT_BIN:-.venv/bin/mttjdt}
OUT=docs/speed/openvino
mkdir -p "$OUT"
"$BIN" synth "$RUNS/data/calib7000" --sequences 8 --frames 15 --seed 7000 --split-name train --workers 2 --no-progress
"$BIN" synth "$RUNS/data/tune7001" --sequences 3 --frames 60 --seed 7001 --split-name tune --workers 2 --no-progress
for m in mttjdt-synth-w16-fast-v1 mttjdt-synth-w32-v3; do
  for b in 8 7; do
    "$BIN" export --weights $m --out "$RUNS/export/$m-w$b" --int8 --calib-data "$RUNS/data/calib7000" \
      --calib-pairs 32 --weight-bits $b --accuracy-data "$RUNS/data/tune7001" --threads 2
    cp "$RUNS/export/$m-w$b/model.json" "$OUT/$m-w$b.model.json"
  done
  for spec in "onnx fp32 8" "openvino fp32 8" "openvino int8 8" "openvino int8 7"; do
    set -- $spec
    "$BIN" track --data "$RUNS/data/demo_val" --engine $1 --precision $2 --model "$RUNS/export/$m-w$3" \
      --threads 2 --out "$RUNS/ov/$m-$1-$2-w$3" --no-progress
    "$BIN" eval --gt "$RUNS/data/demo_val" --pred "$RUNS/ov/$m-$1-$2-w$3" --json "$OUT/$m-$1-$2-w$3.json" > /dev/null
  done
  "$BIN" bench model --weights $m --sizes 960x540 --threads 2 --repeats 3 --no-recompute \
    --engines auto,onnx,onnx-int8,openvino,openvino-int8 --csv "$OUT/bench_$m.csv"
done

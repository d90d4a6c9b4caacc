#!/usr/bin/env bash
# Issue 33: OpenVINO's int8 against fp32 for both packaged models, measured, and the engines timed.
#   scripts/openvino_study.sh [RUNS_DIR] [OUT_DIR]   (RUNS_DIR default runs; OUT_DIR default docs/speed/openvino)
# 1. exports with int8 graphs -- ONNX Runtime's quantizer with 8-bit and 7-bit weights, and NNCF's -- calibrated on
#    32 pairs of a training-distribution split (seed 7000), their int8 accuracy recorded on a tune split (seed 7001;
#    never the reported one) of TUNE_SEQS x TUNE_FRAMES (default 12 x 60: a 3 x 60 split misjudged int8 by up to
#    1.5 MOTA points, docs/speed.md);
# 2. the demo's held-out split (seed 0) tracked with every engine x precision x weight-bits that auto can pick on
#    this machine: torch fp32, OpenVINO fp32 and int8 everywhere; torch and OpenVINO bf16 where bf16 is native (AMX,
#    AVX-512 BF16); ONNX Runtime int8 with 8-bit weights where VNNI sums them exactly; then OUT/track_timings.csv
#    (scripts/track_timings.py) for `mttjdt report`'s engine_track block;
# 3. `mttjdt bench model` at 960x540, 2 threads, every engine.
# A rerun keeps the exports and the scored runs it finds (delete them to measure again). MODELS (environment) names
# the packaged models to study (default: mttjdt-synth-w16-fast-v1 mttjdt-synth-w32-v3; the twentieth session added
# mttjdt-synth-w16-fast-v3 with MODELS=mttjdt-synth-w16-fast-v3); track_timings.csv is rebuilt from every run in
# RUNS/ov, so the models studied before stay in it.
set -euo pipefail
RUNS=${1:-runs}
OUT=${2:-docs/speed/openvino}
BIN=${MTTJDT_BIN:-.venv/bin/mttjdt}
PY=${MTTJDT_PY:-.venv/bin/python}
TUNE_SEQS=${TUNE_SEQS:-12}
TUNE_FRAMES=${TUNE_FRAMES:-60}
MODELS=${MODELS:-mttjdt-synth-w16-fast-v1 mttjdt-synth-w32-v3}
TUNE=tune7001_${TUNE_SEQS}x$TUNE_FRAMES
mkdir -p "$OUT"
read -r BF16 VNNI < <("$PY" -c "from mttjdt.precision import detect_capabilities as d; c = d()
print(int(c.amx_bf16 or c.avx512_bf16), int(c.vnni))")
"$BIN" synth "$RUNS/data/demo_val" --sequences 3 --frames 120 --seed 0 --split-name val --workers 2 --no-progress
"$BIN" synth "$RUNS/data/calib7000" --sequences 8 --frames 15 --seed 7000 --split-name train --workers 2 --no-progress
"$BIN" synth "$RUNS/data/$TUNE" --sequences $TUNE_SEQS --frames $TUNE_FRAMES --seed 7001 --split-name tune --workers 2 --no-progress
CALIB=(--int8 --calib-data "$RUNS/data/calib7000" --calib-pairs 32 --accuracy-data "$RUNS/data/$TUNE" --threads 2)
SPECS=("torch fp32 -" "onnx fp32 8" "openvino fp32 8" "openvino int8 8" "openvino int8 7" "openvino int8 nncf")
ENGINES=auto,onnx,onnx-int8,openvino,openvino-int8
if [ "$BF16" = 1 ]; then SPECS+=("torch bf16 -" "openvino bf16 8"); ENGINES+=,torch,torch-bf16,openvino-bf16; fi
if [ "$VNNI" = 1 ]; then SPECS+=("onnx int8 8"); fi
for m in $MODELS; do
  for q in w8 w7 nncf; do  # an export already made is kept (a rerun resumes)
    if [ ! -f "$RUNS/export/$m-$q/model.json" ]; then
      if [ $q = nncf ]; then opt=(--quantizer nncf); else opt=(--weight-bits ${q#w}); fi
      "$BIN" export --weights $m --out "$RUNS/export/$m-$q" "${CALIB[@]}" "${opt[@]}"
    fi
    cp "$RUNS/export/$m-$q/model.json" "$OUT/$m-$q.model.json"
  done
  for spec in "${SPECS[@]}"; do
    set -- $spec
    if [ "$1" = torch ]; then tag=$m-torch-$2; model=(--weights $m);
    elif [ "$3" = nncf ]; then tag=$m-$1-$2-nncf; model=(--model "$RUNS/export/$m-nncf");
    else tag=$m-$1-$2-w$3; model=(--model "$RUNS/export/$m-w$3"); fi
    [ -f "$OUT/$tag.json" ] && continue  # tracked and scored by an earlier run
    "$BIN" track --data "$RUNS/data/demo_val" --engine $1 --precision $2 "${model[@]}" \
      --threads 2 --out "$RUNS/ov/$tag" --no-progress --overwrite
    "$BIN" eval --gt "$RUNS/data/demo_val" --pred "$RUNS/ov/$tag" --json "$OUT/$tag.json" > /dev/null
  done
  "$BIN" bench model --weights $m --sizes 960x540 --threads 2 --repeats 3 --no-recompute \
    --engines "$ENGINES" --data "$RUNS/data/demo_val" --csv "$OUT/bench_$m.csv"
done
"$PY" scripts/track_timings.py "$OUT/track_timings.csv" "$RUNS"/ov/*

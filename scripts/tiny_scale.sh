#!/usr/bin/env bash
# Issue 36, tiny objects: the cheapest candidate -- a larger input scale at inference, no training -- against the
# packaged default model's own (x1.2), on the two held-out splits of docs/errors.md (demo val, seed 3000):
# the misses of the "tiny" cause (sqrt(area) < 12 px, no detection at all) before and after, MOTA / IDF1, and the
# cost per frame (`mttjdt track`'s stage medians).   scripts/tiny_scale.sh [DATA_DIR] [OUT_DIR] [SCALES...]
# Each scale is a copy of the packaged checkpoint with only ModelConfig.input_scale changed (an inference-only
# field), so that `track` and `analyze --errors --weights` (which runs the network again to tell "never detected"
# from "below the threshold") see the same input. The files the tiny_scale report block reads are copied to
# DOCS_DIR (default docs/tiny_objects): per scale and split, errors/errors.json, errors/errors_by_cause.csv and
# track/manifest.json. SPLITS (default "demo_val eval3000") names the splits; "tune16" is the split a scale is
# chosen on.
set -euo pipefail
DATA=${1:-data}
OUT=${2:-runs/tiny_scale}
shift $(( $# < 2 ? $# : 2 ))
SCALES=${*:-1.2 1.44}
BIN=${MTTJDT_BIN:-.venv/bin/mttjdt}
DOCS=${DOCS_DIR:-docs/tiny_objects}
SPLITS=${SPLITS:-demo_val eval3000}
# the splits this script knows: the two held-out ones of docs/errors.md, and tune16, the one a scale is chosen on
# (docs/model-study.md)
for split in $SPLITS; do
  case $split in
    demo_val) "$BIN" synth "$DATA/$split" --sequences 3 --frames 120 --seed 0 --split-name val --workers 2 --no-progress ;;
    eval3000) "$BIN" synth "$DATA/$split" --sequences 3 --frames 120 --seed 3000 --split-name val --workers 2 --no-progress ;;
    tune16) "$BIN" synth "$DATA/$split" --sequences 16 --frames 40 --seed 2000 --split-name tune --workers 2 --no-progress ;;
    *) echo "tiny_scale.sh: unknown split $split (demo_val, eval3000, tune16)" >&2; exit 2 ;;
  esac
done
PY=${MTTJDT_PY:-.venv/bin/python}
for s in $SCALES; do
  ckpt="$OUT/scale$s/model.pt"
  mkdir -p "$OUT/scale$s"
  [ -f "$ckpt" ] || "$PY" -c "import dataclasses, sys
from mttjdt.model import load_checkpoint, save_checkpoint
m, c, e = load_checkpoint('mttjdt-synth-w32-v3')
save_checkpoint(sys.argv[1], m, dataclasses.replace(c, input_scale=float(sys.argv[2])), e)" "$ckpt" "$s"
  for split in $SPLITS; do
    run="$OUT/scale$s/$split"
    "$BIN" track --data "$DATA/$split" --out "$run/track" --weights "$ckpt" --precision fp32 --threads 2 --no-progress
    [ -f "$run/errors/errors_by_cause.csv" ] || "$BIN" analyze --errors --data "$DATA/$split" --pred "$run/track" \
      --out "$run/errors" --weights "$ckpt" --threads 2 --no-progress
    mkdir -p "$DOCS/scale$s/$split/errors" "$DOCS/scale$s/$split/track"
    cp "$run/errors/errors.json" "$run/errors/errors_by_cause.csv" "$DOCS/scale$s/$split/errors/"
    cp "$run/track/manifest.json" "$DOCS/scale$s/$split/track/"
  done
done

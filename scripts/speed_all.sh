#!/usr/bin/env bash
# Speed of every packaged model, end to end (decode and tracker included), at 960x540 on 2 threads, on this CPU's
# own kind and, on an Intel with AMX / AVX-512, also with torch's kernels restricted to AVX2 (what an AVX2-only AMD
# runs; ONNX Runtime ignores the restriction, so only the torch engines are timed restricted). Frames come from
# DATA (the demo's held-out split: the detections the MOTA is measured on). One CSV per model and kind in OUT, then
# the report (OUT/../README tables, the speed/accuracy plot, the cards' speed field): scripts/speed_report.py.
#
#   scripts/speed_all.sh [DATA] [OUT]      (defaults: data/demo/val docs/speed/bench)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DATA="${1:-data/demo/val}"
OUT="${2:-$ROOT/docs/speed/bench}"
MTTJDT="${MTTJDT:-$ROOT/.venv/bin/mttjdt}"
PY="${PY:-$ROOT/.venv/bin/python}"
mkdir -p "$OUT"
kind=$("$PY" -c "from mttjdt.precision import detect_capabilities as d; print(d().kind.replace(' ', '').replace('-', '').lower())")
models=$("$PY" -c "from mttjdt.model.zoo import list_models; print(' '.join(c['name'] for c in list_models()))")
for m in $models; do
    echo "== $m on $kind"
    "$MTTJDT" bench model --weights "$m" --data "$DATA" --sizes 960x540 --threads 2 --no-recompute \
        --engines auto,torch,torch-cl,onnx,onnx-int8 --csv "$OUT/${m}__${kind}.csv"
    if [ "$kind" != "avx2" ]; then
        echo "== $m restricted to AVX2"
        ATEN_CPU_CAPABILITY=avx2 ONEDNN_MAX_CPU_ISA=AVX2 "$MTTJDT" bench model --weights "$m" --data "$DATA" \
            --sizes 960x540 --threads 2 --no-recompute --engines torch,torch-cl --csv "$OUT/${m}__avx2-restricted.csv"
    fi
done
"$PY" "$ROOT/scripts/speed_report.py" "$OUT"

#!/usr/bin/env bash
# Where the time goes, per layer, for every packaged model at 960x540 on 2 threads: this CPU's own engine and, on an
# AMX / AVX-512 Intel, torch restricted to AVX2 (fp32, NHWC: what an AVX2-only AMD runs). One CSV per model and kind.
#
#   scripts/speed_layers.sh [OUT]      (default docs/speed/layers)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="${1:-$ROOT/docs/speed/layers}"
MTTJDT="${MTTJDT:-$ROOT/.venv/bin/mttjdt}"
PY="${PY:-$ROOT/.venv/bin/python}"
mkdir -p "$OUT"
read -r kind bf16 < <("$PY" -c "from mttjdt.precision import choose_torch, detect_capabilities as d
print(d().kind.replace(' ', '').replace('-', '').lower(), int(choose_torch('auto').bf16))")
engine=torch-cl; [ "$bf16" = 1 ] && engine=torch-bf16
for m in $("$PY" -c "from mttjdt.model.zoo import list_models; print(' '.join(c['name'] for c in list_models()))"); do
    "$MTTJDT" bench layers --weights "$m" --size 960x540 --threads 2 --engines "$engine" --frames 12 \
        --csv "$OUT/${m}__${kind}.csv"
    if [ "$kind" != "avx2" ]; then
        ATEN_CPU_CAPABILITY=avx2 ONEDNN_MAX_CPU_ISA=AVX2 "$MTTJDT" bench layers --weights "$m" --size 960x540 \
            --threads 2 --engines torch-cl --frames 8 --csv "$OUT/${m}__avx2-restricted.csv"
    fi
done

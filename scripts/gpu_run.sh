#!/usr/bin/env bash
# The GPU run end to end within MINUTES of wall clock: synthesize data, train on CUDA (bf16, DataLoader workers,
# EMA), evaluate on a held-out split, measure frames/s at 1088x608; everything goes to OUT_DIR (gpu_run.json,
# model.pt, gpu_run_fp16.pt/.json, train_log.jsonl, gpu_run.log). Needs only python3 with torch, numpy, scipy,
# pandas, opencv and tqdm: the repository is put on PYTHONPATH, nothing is installed.
#
#   scripts/gpu_run.sh OUT_DIR MINUTES [--cpu-smoke] [--work-dir DIR] [--keep-work] [--set FIELD=VALUE ...]
#
# MTTJDT_PYTHON chooses another interpreter than python3 (the test uses the venv's).
set -euo pipefail
export MTTJDT_GPU_RUN_T0="${MTTJDT_GPU_RUN_T0:-$(date +%s.%N)}"
if [ "$#" -lt 2 ]; then
    echo "usage: $0 OUT_DIR MINUTES [--cpu-smoke] [--work-dir DIR] [--keep-work] [--set FIELD=VALUE ...]" >&2
    exit 2
fi
OUT_DIR="$1"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PYTHONPATH="$ROOT${PYTHONPATH:+:$PYTHONPATH}"
export PYTHONUNBUFFERED=1
PY="${MTTJDT_PYTHON:-python3}"
mkdir -p "$OUT_DIR"
"$PY" -m mttjdt.gpu.run "$@" 2>&1 | tee -a "$OUT_DIR/gpu_run.log"

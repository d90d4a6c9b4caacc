#!/usr/bin/env bash
# Every factor of `mttjdt sweep` at its default levels, as shipped in docs/sweeps/ (issue 21):
#   scripts/sweeps_all.sh [OUT_DIR] [SEEDS] [THREADS] [SEQUENCES]
# The default packaged model; SEQUENCES (default 2) x 90 frames at 960x540 per (level, seed); scene seeds 5000..
# (held out); every other factor held at its base level (mttjdt sweep's default since the confound table).
# Each factor's folder is resumable; rerunning reuses every finished (level, seed).
# EXECUTOR_ARGS="--executor ray [--ray-address ADDRESS]": every (level, seed) and scoring a Ray task (docs/studies.md).
set -euo pipefail
OUT=${1:-runs/sweeps}
SEEDS=${2:-2}
THREADS=${3:-0}
SEQUENCES=${4:-2}
BIN=${MTTJDT_BIN:-.venv/bin/mttjdt}
for f in size density light camera occlusion stride; do
    "$BIN" sweep "$f" --seeds "$SEEDS" --sequences "$SEQUENCES" --frames 90 --threads "$THREADS" --workers 2 --out "$OUT/$f" \
        --no-progress ${EXECUTOR_ARGS:-}
done
# one long table, the summary, the ranking of the factors and every plot, in OUT/all/ (what docs/sweeps/ holds)
"$(dirname "$BIN")/python" -c "import sys; from mttjdt.studies.sweep import collect_sweeps; \
print(collect_sweeps(sys.argv[2:], sys.argv[1]).to_string())" "$OUT/all" \
    "$OUT"/size "$OUT"/density "$OUT"/light "$OUT"/camera "$OUT"/occlusion "$OUT"/stride

#!/usr/bin/env bash
# A virtual environment of its own for the peer trackers that `mttjdt bench tracker --peers` runs (issue 24):
# boxmot 25.0.0 (BoT-SORT, OC-SORT, Deep OC-SORT, HybridSort, BoostTrack, ByteTrack) and roboflow trackers 2.6.1
# (SORT, ByteTrack, OC-SORT, BoT-SORT). Their requirements clash with the project's (boxmot pins pandas<3 and asks
# for torchvision, timm, opencv-python, gdown, huggingface-hub; trackers asks for opencv-python), so both are
# installed with --no-deps beside only what their tracker modules import (read from their sources: boxmot's
# trackers import numpy, scipy, lap (lapx), cv2, rich and torch -- no torchvision, timm or pandas; trackers imports
# numpy, scipy, cv2, supervision, pydeprecate, requests, rich). The package itself never needs this environment.
# Writes VENV/peers-versions.json (every installed distribution and version).
#
#   scripts/peers_venv.sh [VENV]        (default .peers-venv)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${1:-$ROOT/.peers-venv}"
PY="${PYTHON:-python3}"
BOXMOT_VERSION=25.0.0
TRACKERS_VERSION=2.6.1
"$PY" -m venv "$VENV"
PIP=("$VENV/bin/pip" install -q --disable-pip-version-check)
# torch: the version the project pins (on the project's CPU machines `pip install torch==2.13.0` takes a local
# CPU wheel; a bare `torch` would pull a multi-GB CUDA build); boxmot imports it at module level
TORCH_SPEC="${TORCH_SPEC:-torch==2.13.0}"
"${PIP[@]}" "$TORCH_SPEC"
"${PIP[@]}" "numpy>=2.2" scipy opencv-python-headless "lapx<1" rich pyyaml requests pydeprecate \
    matplotlib pillow defusedxml tqdm
"${PIP[@]}" --no-deps "supervision>=0.26.1"
"${PIP[@]}" --no-deps "boxmot==$BOXMOT_VERSION" "trackers==$TRACKERS_VERSION"
"$VENV/bin/python" - "$VENV/peers-versions.json" <<'PY'
import json, sys
from importlib import metadata
import boxmot, trackers  # noqa: F401 -- both import here or the environment is not usable
from boxmot.trackers.box.botsort.tracker import BotSort  # noqa: F401
from trackers import BoTSORTTracker  # noqa: F401
versions = {d.metadata["Name"]: d.version for d in metadata.distributions()}
json.dump(dict(sorted(versions.items(), key=lambda kv: kv[0].lower())), open(sys.argv[1], "w"), indent=1)
print(f"peers environment ready: boxmot {versions.get('boxmot')}, trackers {versions.get('trackers')}, "
      f"torch {versions.get('torch')}")
PY

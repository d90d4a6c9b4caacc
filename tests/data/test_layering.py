"""The data layer (except the torch Dataset in pairs.py) imports neither torch nor rerun."""

import subprocess
import sys


def test_data_layer_imports_no_torch():
    code = (
        "import sys, mttjdt.data, mttjdt.data.mot, mttjdt.data.synth, mttjdt.data.synth_scene, "
        "mttjdt.data.camera_motion, mttjdt.data.characteristics, mttjdt.data.visdrone; "
        "bad = [m for m in ('torch', 'rerun') if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr

"""The core install: tracking and evaluation with only the core dependencies of pyproject.toml (no torch, ONNX,
OpenVINO, rerun or matplotlib), in a fresh virtual environment; a command that needs an extra says which.

The environment is made without the network: a fresh ``venv`` whose site-packages holds only the core packages
(linked from this one's) and the repository on its path; so it proves what runs with them, whatever else this
machine has installed."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Import names (and their dist-info / .libs folders) of the core dependencies and what they depend on.
CORE = {"numpy": "numpy", "scipy": "scipy", "pandas": "pandas", "opencv-python-headless": "cv2", "pillow": "PIL",
        "tqdm": "tqdm", "motmetrics": "motmetrics"}
SUPPORT = ("dateutil", "six", "tzdata", "xmltodict", "pytz")  # pandas' and motmetrics' own dependencies


def test_the_core_dependencies_are_only_what_tracking_and_evaluation_need():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    names = {d.split(">")[0].split("=")[0].split("<")[0].split("[")[0].strip().lower() for d in deps}
    assert names == set(CORE)
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert {"model", "onnx", "openvino", "viewer", "lab", "all"} <= set(extras)
    assert any(d.startswith("torch") for d in extras["model"]) and any("rerun" in d for d in extras["viewer"])


def _core_env(tmp_path: Path) -> Path:
    env_dir = tmp_path / "core-venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(env_dir)], check=True)
    py = env_dir / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    here = Path(sysconfig.get_paths()["purelib"])
    wanted = set(CORE.values()) | set(SUPPORT)
    for entry in here.iterdir():
        stem = entry.name.split("-")[0].split(".")[0].lower()
        module = entry.name[:-3] if entry.name.endswith(".py") else entry.name
        if module in wanted or stem in wanted or stem.replace("_", "-") in CORE or stem in {
                "python_dateutil", "opencv_python_headless", "pillow"}:
            os.symlink(entry, site / entry.name)
    (site / "mttjdt-repo.pth").write_text(str(ROOT) + "\n")
    return py


@pytest.fixture(scope="module")
def core_python(tmp_path_factory):
    return _core_env(tmp_path_factory.mktemp("core"))


def _run(py, *args, cwd=None):
    return subprocess.run([str(py), "-m", "mttjdt", *args], capture_output=True, text=True, cwd=cwd,
                          env={k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")})


def test_the_core_environment_has_no_extra(core_python):
    code = ("import importlib.util as u; print([m for m in ('torch', 'onnxruntime', 'openvino', 'rerun', "
            "'matplotlib', 'numpy', 'cv2', 'motmetrics') if u.find_spec(m)])")
    out = subprocess.run([str(core_python), "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['numpy', 'cv2', 'motmetrics']"


def test_track_dets_and_eval_run_on_the_core_alone(core_python, tmp_path):
    from mttjdt.data.synth import SynthConfig, generate_split

    split = tmp_path / "split"
    generate_split(split, SynthConfig(num_sequences=1, num_frames=6, width=320, height=192), seed=0, progress=False)
    (ann,) = sorted((split / "annotations").glob("*.txt"))
    # detections: the ground truth's objects as a detector would give them (frame, -1, box, score, class)
    rows = [line.split(",") for line in ann.read_text().splitlines() if line]
    dets = tmp_path / "dets"
    dets.mkdir()
    (dets / ann.name).write_text("\n".join(f"{r[0]},-1,{r[2]},{r[3]},{r[4]},{r[5]},0.9,{r[7]}" for r in rows
                                           if 1 <= int(r[7]) <= 10) + "\n")
    res = tmp_path / "res"
    p = _run(core_python, "track-dets", "--dets", str(dets), "--out", str(res))
    assert p.returncode == 0, p.stderr
    p = _run(core_python, "eval", "--gt", str(split), "--pred", str(res))
    assert p.returncode == 0, p.stderr
    assert "MOTA" in p.stdout


def test_a_command_that_needs_an_extra_names_it_in_one_line(core_python, tmp_path):
    import cv2
    import numpy as np

    frames = tmp_path / "frames"
    frames.mkdir()
    cv2.imwrite(str(frames / "0000001.jpg"), np.zeros((96, 160, 3), np.uint8))
    p = _run(core_python, "track", "--source", str(frames), "--out", str(tmp_path / "o"))
    assert p.returncode == 2
    lines = [x for x in p.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "pip install 'mttjdt[model]'" in lines[0] and "Traceback" not in p.stderr

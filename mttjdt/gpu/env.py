"""The machine the GPU run (:mod:`mttjdt.gpu.run`) runs on: the environment report, the import check,
the image-size reader that stands in for Pillow, and the child processes (their environment, stopping them)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from pathlib import Path
from typing import Any

from mttjdt.gpu.settings import REQUIRED_MODULES

__all__ = ["environment_report", "check_imports", "header_image_size", "ensure_image_size_reader"]

def environment_report() -> dict[str, Any]:
    """Versions, the device and the machine's cores and shared memory."""
    import platform

    import numpy as np
    import torch

    env: dict[str, Any] = {
        "python": platform.python_version(), "platform": platform.platform(), "torch": torch.__version__,
        "numpy": np.__version__, "cuda_available": torch.cuda.is_available(), "torch_cuda": torch.version.cuda,
        "cpu_count": os.cpu_count(), "hostname": platform.node(),
    }
    try:
        import cv2

        env["opencv"] = cv2.__version__
    except ImportError as exc:  # pragma: no cover - opencv is a requirement
        env["opencv"] = f"missing: {exc}"
    if os.path.isdir("/dev/shm"):
        env["shm_free_bytes"] = shutil.disk_usage("/dev/shm").free
    if torch.cuda.is_available():
        props = torch.cuda.get_device_properties(0)
        env.update(
            gpu=torch.cuda.get_device_name(0), gpu_count=torch.cuda.device_count(),
            gpu_memory_gib=round(props.total_memory / 2**30, 1), compute_capability=f"{props.major}.{props.minor}",
            multiprocessors=props.multi_processor_count, cudnn=torch.backends.cudnn.version(),
            bf16_supported=torch.cuda.is_bf16_supported(),
        )
        try:
            q = "name,driver_version,memory.total,clocks.max.sm,power.limit"
            out = subprocess.run(["nvidia-smi", f"--query-gpu={q}", "--format=csv,noheader"], capture_output=True,
                                 text=True, timeout=15)
            env["nvidia_smi"] = out.stdout.strip() or out.stderr.strip()
        except (OSError, subprocess.SubprocessError) as exc:
            env["nvidia_smi"] = f"unavailable: {exc}"
    else:
        env["gpu"] = None
    return env


def check_imports() -> list[str]:
    """Import every module the run needs (:data:`REQUIRED_MODULES`); return them. Raises ImportError naming a
    module that fails; a test runs this with :data:`BLOCKED_MODULES` made unimportable."""
    import importlib

    for name in REQUIRED_MODULES:
        importlib.import_module(name)
    return list(REQUIRED_MODULES)


#: The repository root (this file is mttjdt/gpu/env.py): child processes get it on PYTHONPATH.
_ROOT = Path(__file__).resolve().parents[2]


def _child_env() -> dict[str, str]:
    """The environment of a child process: this one's, with the repository root first on PYTHONPATH."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(_ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def header_image_size(path: str | Path) -> tuple[int, int]:
    """``(width, height)`` of a JPEG or PNG from its header (OpenCV decodes anything else): what
    :func:`mttjdt.data.visdrone.image_size` gives, without Pillow. InputError for a missing or unreadable file."""
    import struct

    from mttjdt.errors import InputError

    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(24)
            if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR":
                w, h = struct.unpack(">II", head[16:24])
                return int(w), int(h)
            if head[:2] == b"\xff\xd8":
                fh.seek(2)
                while True:
                    byte = fh.read(1)
                    while byte and byte != b"\xff":
                        byte = fh.read(1)
                    while byte == b"\xff":
                        byte = fh.read(1)
                    if not byte:
                        break
                    marker = byte[0]
                    if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
                        continue  # markers without a length
                    (length,) = struct.unpack(">H", fh.read(2))
                    if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):  # start of frame
                        _, h, w = struct.unpack(">BHH", fh.read(5))
                        return int(w), int(h)
                    fh.seek(length - 2, 1)
    except FileNotFoundError:
        raise InputError("image not found", path) from None
    except (OSError, struct.error):
        pass
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError("unreadable image", path)
    return int(img.shape[1]), int(img.shape[0])


def ensure_image_size_reader() -> str:
    """Opening a split reads every frame's size with Pillow (``mttjdt.data.visdrone.image_size``), which the GPU
    machine may lack: without Pillow, the modules that use it get :func:`header_image_size` instead. Returns
    what was done (for the record)."""
    import importlib.util

    try:
        have_pil = importlib.util.find_spec("PIL") is not None
    except (ImportError, ValueError):
        have_pil = False
    if have_pil:
        try:
            import PIL.Image  # noqa: F401

            return "pillow"
        except ImportError:
            pass
    import mttjdt.data.visdrone as visdrone
    import mttjdt.eval.io as eval_io

    visdrone.image_size = header_image_size
    eval_io.image_size = header_image_size
    return "header reader (no Pillow): mttjdt.data.visdrone.image_size and mttjdt.eval.io.image_size replaced"


def _stop(proc: subprocess.Popen, grace_s: float) -> None:
    """Stop a child started in its own session, with its DataLoader workers: SIGTERM to its process group, then
    SIGKILL after ``grace_s``."""
    if proc.poll() is not None:
        return
    for sig, wait in ((signal.SIGTERM, grace_s), (signal.SIGKILL, grace_s)):
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            return
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue

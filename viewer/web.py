"""Open a recording: the native Rerun viewer, or the web viewer served on 127.0.0.1 only.

The web viewer is Rerun's own (``rerun --web-viewer``): the wasm app on ``web_port`` and a gRPC server with the
recording on ``grpc_port``. It is always bound to ``127.0.0.1`` (Rerun listens on every interface otherwise);
reach it from another machine through an SSH tunnel (``ssh -L 9090:127.0.0.1:9090 -L 9877:127.0.0.1:9877 host``).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from dataclasses import dataclass
from pathlib import Path

LOCALHOST = "127.0.0.1"
DEFAULT_WEB_PORT = 9090
DEFAULT_GRPC_PORT = 9877
#: How long :func:`serve_web` waits for the web viewer's HTTP port to answer before giving up.
STARTUP_TIMEOUT_S = 30.0
POLL_INTERVAL_S = 0.2


def rerun_executable() -> str:
    """The ``rerun`` command of this environment (next to the Python executable first, then ``PATH``)."""
    here = Path(sys.executable).parent / "rerun"
    if here.is_file():
        return str(here)
    found = shutil.which("rerun")
    if found is None:
        raise FileNotFoundError("the `rerun` command was not found (pip install 'rerun-sdk[notebook]>=0.41,<0.42')")
    return found


def viewer_url(web_port: int = DEFAULT_WEB_PORT, grpc_port: int = DEFAULT_GRPC_PORT, host: str = LOCALHOST) -> str:
    """The address to open in a browser: the web app, pointed at the recording's gRPC proxy."""
    data = urllib.parse.quote(f"rerun+http://{host}:{grpc_port}/proxy", safe="")
    return f"http://{host}:{web_port}/?url={data}"


def web_viewer_command(
    rrd_path: str | Path, web_port: int = DEFAULT_WEB_PORT, grpc_port: int = DEFAULT_GRPC_PORT
) -> list[str]:
    """``rerun --web-viewer --bind 127.0.0.1 --web-viewer-port W --port G FILE.rrd`` as an argument list."""
    return [
        rerun_executable(),
        "--web-viewer",
        "--bind",
        LOCALHOST,
        "--web-viewer-port",
        str(int(web_port)),
        "--port",
        str(int(grpc_port)),
        str(rrd_path),
    ]


@dataclass
class WebViewer:
    """A running web viewer process (stop it with :meth:`stop`, or use it as a context manager)."""

    process: subprocess.Popen
    url: str

    def stop(self) -> None:
        """Stop the viewer and its children (the ``rerun`` wrapper starts the real binary as a child: the
        process runs in its own process group, which is signalled as a whole)."""
        _stop_group(self.process)

    def __enter__(self) -> "WebViewer":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def _stop_group(process: subprocess.Popen, timeout_s: float = 10.0) -> None:
    def signal_group(sig) -> None:
        try:
            os.killpg(process.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    if process.poll() is None:
        signal_group(signal.SIGTERM)
        try:
            process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            signal_group(signal.SIGKILL)
            process.wait()
    else:
        signal_group(signal.SIGTERM)  # the group may outlive its leader


def _wait_http(url: str, process: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"the web viewer exited with code {process.returncode} (port already in use?)")
        try:
            with urllib.request.urlopen(url, timeout=POLL_INTERVAL_S * 5):
                return
        except OSError:
            time.sleep(POLL_INTERVAL_S)
    raise TimeoutError(f"the web viewer did not answer at {url} within {timeout_s:.0f} s")


def serve_web(
    rrd_path: str | Path,
    web_port: int = DEFAULT_WEB_PORT,
    grpc_port: int = DEFAULT_GRPC_PORT,
    quiet: bool = True,
) -> WebViewer:
    """Start Rerun's web viewer on 127.0.0.1 for ``rrd_path`` and wait until it answers; returns the process."""
    rrd_path = Path(rrd_path)
    if not rrd_path.is_file():
        raise FileNotFoundError(f"{rrd_path}: no such recording")
    out = subprocess.DEVNULL if quiet else None
    proc = subprocess.Popen(
        web_viewer_command(rrd_path, web_port, grpc_port), stdout=out, stderr=out, start_new_session=True
    )
    viewer = WebViewer(proc, viewer_url(web_port, grpc_port))
    try:
        _wait_http(f"http://{LOCALHOST}:{web_port}/", proc, STARTUP_TIMEOUT_S)
    except BaseException:
        viewer.stop()
        raise
    return viewer


def open_native(rrd_path: str | Path) -> subprocess.Popen:
    """Open ``rrd_path`` in the native Rerun viewer (needs a display); returns the viewer process."""
    return subprocess.Popen([rerun_executable(), str(rrd_path)])

"""A PNG of a recording as Rerun's web viewer renders it, taken with headless Chromium (for tests and docs).

Needs Chromium (Debian: ``apt-get install chromium``) and the ``websocket-client`` package (it drives Chromium
through the DevTools protocol: the viewer's wasm takes 10-25 s to load under software WebGL, so a fixed
``--virtual-time-budget`` screenshot comes out blank). Everything listens on 127.0.0.1 only.
"""

from __future__ import annotations

import base64
import json
import shutil
import socket
import subprocess
import tempfile
import time
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from viewer.web import LOCALHOST, _stop_group, serve_web

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
#: Flags headless Chromium needs on these machines (closed network, no GPU, running as root).
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)


@dataclass(frozen=True)
class ScreenshotConfig:
    width: int = 1600
    height: int = 900
    #: Seconds to wait after the page loaded, for the wasm viewer to start and the recording to stream in.
    settle_s: float = 30.0
    #: Seconds to wait for Chromium's DevTools endpoint.
    devtools_timeout_s: float = 30.0
    web_port: int = 0  # 0 = a free port
    grpc_port: int = 0
    devtools_port: int = 0


def find_chromium() -> str | None:
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind((LOCALHOST, 0))
        return int(s.getsockname()[1])


def _devtools_page(port: int, timeout_s: float) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"http://{LOCALHOST}:{port}/json/list", timeout=2) as resp:
                pages = [p for p in json.load(resp) if p.get("type") == "page"]
            if pages:
                return pages[0]["webSocketDebuggerUrl"]
        except OSError:
            pass
        time.sleep(0.3)
    raise TimeoutError(f"Chromium's DevTools endpoint did not answer on port {port}")


def screenshot_rrd(rrd_path: str | Path, png_path: str | Path, config: ScreenshotConfig = ScreenshotConfig()) -> Path:
    """Serve ``rrd_path`` with the web viewer, open it in headless Chromium, wait, save a PNG; returns its path."""
    import websocket  # websocket-client

    chromium = find_chromium()
    if chromium is None:
        raise FileNotFoundError("Chromium not found (apt-get install chromium)")
    png_path = Path(png_path)
    web_port = config.web_port or free_port()
    grpc_port = config.grpc_port or free_port()
    devtools_port = config.devtools_port or free_port()
    with serve_web(rrd_path, web_port=web_port, grpc_port=grpc_port) as web, tempfile.TemporaryDirectory() as profile:
        browser = subprocess.Popen(
            [
                chromium,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={profile}",
                f"--remote-debugging-port={devtools_port}",
                f"--window-size={config.width},{config.height}",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        try:
            ws = websocket.create_connection(_devtools_page(devtools_port, config.devtools_timeout_s), timeout=60)
            msg_id = 0

            def call(method: str, **params):
                nonlocal msg_id
                msg_id += 1
                ws.send(json.dumps({"id": msg_id, "method": method, "params": params}))
                while True:
                    reply = json.loads(ws.recv())
                    if reply.get("id") == msg_id:
                        if "error" in reply:
                            raise RuntimeError(f"DevTools {method}: {reply['error']}")
                        return reply.get("result", {})

            call("Emulation.setDeviceMetricsOverride", width=config.width, height=config.height,
                 deviceScaleFactor=1, mobile=False)
            call("Page.navigate", url=web.url)
            time.sleep(config.settle_s)
            shot = call("Page.captureScreenshot", format="png")
            ws.close()
        finally:
            _stop_group(browser)
    png_path.parent.mkdir(parents=True, exist_ok=True)
    png_path.write_bytes(base64.b64decode(shot["data"]))
    return png_path

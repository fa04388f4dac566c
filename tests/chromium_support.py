"""Headless Chromium for the web view's test (test-only): open a page, screenshot it.

Chromium's own ``--screenshot`` takes its picture when the page's load event fires, before
rerun's web viewer has fetched and compiled its WASM (it shows rerun's loading logo), and
``--virtual-time-budget`` does not wait for that either. So the browser runs with its DevTools
port open and this drives it over the DevTools protocol: navigate, then take screenshots until
the caller's condition holds. The protocol's websocket is ``websockets`` (installed with
mujoco, through mujoco-studio); without it, or without Chromium, :func:`missing` says so.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import shutil
import socket
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any

CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",  # WebGL on the CPU (SwiftShader): no GPU here
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def chromium_path() -> str | None:
    """The Chromium binary (``$CHROMIUM`` or on PATH), or None."""
    explicit = os.environ.get("CHROMIUM")
    if explicit:
        return explicit
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def missing() -> str | None:
    """Why the browser cannot be driven here, or None if it can."""
    if chromium_path() is None:
        return "no Chromium on PATH (Debian: apt-get install -y chromium; or set $CHROMIUM)"
    try:
        import websockets.sync.client  # noqa: F401
    except ImportError:
        return "no websockets module to speak the DevTools protocol (pip install websockets)"
    return None


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class Browser:
    """A headless Chromium with one page, driven over the DevTools protocol."""

    def __init__(self, width: int = 1280, height: int = 800, start_timeout_s: float = 30.0) -> None:
        from websockets.sync.client import connect

        binary = chromium_path()
        assert binary is not None
        self._profile = tempfile.mkdtemp(prefix="comanip-chromium-")
        port = _free_port()
        command = [
            binary,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={self._profile}",
            f"--window-size={width},{height}",
            f"--remote-debugging-port={port}",
            "about:blank",
        ]
        self._process = subprocess.Popen(
            command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        self.log: list[str] = []
        self._id = 0
        deadline = time.monotonic() + start_timeout_s
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=1) as r:
                    pages = [p for p in json.load(r) if p["type"] == "page"]
                if pages:
                    break
            except OSError:
                pass
            if time.monotonic() > deadline or self._process.poll() is not None:
                self.close()
                raise RuntimeError(
                    f"Chromium did not open its DevTools port within {start_timeout_s} s"
                )
            self._wait(0.1)
        self._connection = contextlib.ExitStack()
        self._ws = self._connection.enter_context(
            connect(pages[0]["webSocketDebuggerUrl"], max_size=None)
        )
        self._events: list[str] = []
        for domain in ("Page", "Runtime", "Log"):
            self.call(f"{domain}.enable")

    def _wait(self, seconds: float) -> None:
        """Let the browser process run for ``seconds`` (it exits early only if it dies)."""
        with contextlib.suppress(subprocess.TimeoutExpired):
            self._process.wait(seconds)

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        """Send one DevTools command and return its result; events met meanwhile are logged."""
        self._id += 1
        self._ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            message = json.loads(self._ws.recv(timeout=60))
            if message.get("id") == self._id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                result: dict[str, Any] = message["result"]
                return result
            self._note(message)

    def _note(self, message: dict[str, Any]) -> None:
        method, params = message.get("method"), message.get("params", {})
        if isinstance(method, str):
            self._events.append(method)
        if method == "Log.entryAdded":
            self.log.append(f"{params['entry']['level']}: {params['entry']['text']}"[:300])
        elif method == "Runtime.exceptionThrown":
            self.log.append(f"exception: {params['exceptionDetails'].get('text')}"[:300])

    def navigate(self, url: str, timeout_s: float = 60.0) -> None:
        """Open ``url`` and wait for its load event."""
        self._events.clear()
        self.call("Page.navigate", url=url)
        deadline = time.monotonic() + timeout_s
        while "Page.loadEventFired" not in self._events:
            left = deadline - time.monotonic()
            if left <= 0:
                raise RuntimeError(f"{url} did not load within {timeout_s} s")
            try:
                self._note(json.loads(self._ws.recv(timeout=left)))
            except TimeoutError:
                continue

    def evaluate(self, expression: str) -> Any:
        """The value of a JavaScript expression in the page."""
        return self.call("Runtime.evaluate", expression=expression)["result"].get("value")

    def screenshot(self, path: Path) -> Path:
        """A PNG of the page as it is now."""
        data = self.call("Page.captureScreenshot", format="png")["data"]
        path.write_bytes(base64.b64decode(data))
        return path

    def screenshot_when(
        self, path: Path, holds: Callable[[Path], bool], timeout_s: float, every_s: float = 2.0
    ) -> bool:
        """Screenshot every ``every_s`` until ``holds(path)`` or ``timeout_s``; whether it held
        (the last screenshot is left at ``path`` either way)."""
        deadline = time.monotonic() + timeout_s
        while True:
            self.screenshot(path)
            if holds(path):
                return True
            if time.monotonic() > deadline:
                return False
            self._wait(every_s)

    def close(self) -> None:
        connection = getattr(self, "_connection", None)
        if connection is not None:
            connection.close()
        self._process.terminate()
        try:
            self._process.wait(10)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait(10)
        shutil.rmtree(self._profile, ignore_errors=True)

    def __enter__(self) -> Browser:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

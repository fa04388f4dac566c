"""comanip view --web, opened in headless Chromium: the screenshot shows the arm.

Two recordings are served in turn by ``comanip view FILE.mcap --web``, each with the tool's
force arrow (red): one with the robot's states (the arm, orange, ``ARM_COLOR``), one without.
Each page is screenshot until the red arrow is drawn (the WASM viewer has loaded and rendered
the 3-D scene); then the arm's orange is counted in both. The screenshots are left in the test's
``tmp_path`` (and copied to ``$COMANIP_VIEW_SHOTS`` if set) to look at.
"""

from __future__ import annotations

import os
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from chromium_support import Browser, missing
from comanip.services.recorder.mcap_writer import McapRecorder
from record_support import KEYS
from runtime_support import free_tcp_port

from comanip.codec import encode
from comanip.keys import Sensor
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import CompensatedWrench, RobotState
from comanip.scenario import Q_START

LOAD_TIMEOUT_S = 180.0
"""Longest wait for the web viewer to fetch, compile and draw (WASM, software WebGL) [s]."""

COLOR_TOLERANCE = 40
"""Largest difference of each channel from a colour that still counts as it (shading)."""


def _recording(path: Path, with_states: bool) -> Path:
    with McapRecorder(path) as rec:
        for i in range(50):
            if with_states:
                state = RobotState(
                    stamp=0.008 * i,
                    seq=i,
                    q=list(Q_START),
                    qd=[0.0] * 6,
                    robot_mode=RobotMode.RUNNING,
                    safety_mode=SafetyMode.NORMAL,
                    period=0.008,
                )
                rec.put(KEYS.robot_state, encode(state))
            wrench = CompensatedWrench(
                stamp=0.008 * i,
                seq=i,
                sensor=Sensor.TOOL,
                wrench_sensor=[0.0, 0.0, 6.0, 0.0, 0.0, 0.0],
                wrench_world=[0.0, 0.0, 6.0, 0.0, 0.0, 0.0],
                wrench_world_rate=[0.0] * 6,
                in_contact=True,
                normal=(0.0, 0.0, 1.0),
                state_stamp=0.008 * i,
            )
            rec.put(KEYS.ft_wrench(Sensor.TOOL), encode(wrench))
    return path


def pixels_of(png: Path, color: tuple[int, int, int]) -> int:
    """How many pixels of the screenshot are ``color`` (within ``COLOR_TOLERANCE``)."""
    from matplotlib.image import imread

    rgb = np.asarray(imread(png))[..., :3] * 255.0
    near = np.all(np.abs(rgb - np.asarray(color)) <= COLOR_TOLERANCE, axis=-1)
    return int(near.sum())


class _WebView:
    """``comanip view FILE --web`` in its own process, until stopped; its page's address."""

    def __init__(self, recording: Path) -> None:
        web, grpc = free_tcp_port(), free_tcp_port()
        command = [sys.executable, "-m", "comanip.cli", "view", str(recording), "--web"]
        command += ["--web-port", str(web), "--grpc-port", str(grpc)]
        self.process = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        self.url = ""
        while True:
            try:
                line = self.lines.get(timeout=60)
            except queue.Empty:
                self.stop()
                raise AssertionError(f"comanip view --web did not start: {self.output}") from None
            if "web viewer on " in line:
                self.url = line.split("web viewer on ", 1)[1].strip()
            if "the recording is shown" in line:
                break

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.output.append(line)
            self.lines.put(line)

    def stop(self) -> int:
        self.process.send_signal(signal.SIGINT)
        try:
            return self.process.wait(20)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait(10)


def _screenshot(browser: Browser, recording: Path, png: Path) -> float | None:
    """Seconds from opening the page to the force arrow drawn; None if it never was."""
    from comanip.services.viewer.scene import ESTIMATED_COLOR

    view = _WebView(recording)
    try:
        assert view.url.startswith("http://localhost:"), view.output
        opened = time.monotonic()
        browser.navigate(view.url)
        drawn = browser.screenshot_when(
            png, lambda p: pixels_of(p, ESTIMATED_COLOR) >= 30, LOAD_TIMEOUT_S
        )
    finally:
        assert view.stop() == 0, view.output
    return time.monotonic() - opened if drawn else None


def test_the_web_view_shows_the_arm(tmp_path: Path) -> None:
    pytest.importorskip("rerun", reason="rerun-sdk is the optional view extra")
    reason = missing()
    if reason is not None:
        print(f"skipped: {reason}")
        pytest.skip(reason)
    from comanip.services.viewer.scene import ARM_COLOR

    arm = _recording(tmp_path / "arm.mcap", with_states=True)
    no_arm = _recording(tmp_path / "no_arm.mcap", with_states=False)
    shots = {"arm": tmp_path / "arm.png", "no_arm": tmp_path / "no_arm.png"}
    with Browser() as browser:
        graphics = browser.evaluate(
            "(() => { const c = document.createElement('canvas');"
            " return (c.getContext('webgl2') ? 'webgl2 ' : '')"
            " + (navigator.gpu ? 'webgpu' : ''); })()"
        )
        if not graphics:
            reason = f"headless Chromium has neither WebGL2 nor WebGPU here: {browser.log[-5:]}"
            print(f"skipped: {reason}")
            pytest.skip(reason)
        drawn = {
            "arm": _screenshot(browser, arm, shots["arm"]),
            "no_arm": _screenshot(browser, no_arm, shots["no_arm"]),
        }
        log = browser.log[-10:]
    if os.environ.get("COMANIP_VIEW_SHOTS"):
        target = Path(os.environ["COMANIP_VIEW_SHOTS"])
        target.mkdir(parents=True, exist_ok=True)
        for png in shots.values():
            shutil.copy(png, target / png.name)
    assert None not in drawn.values(), f"no force arrow drawn within {LOAD_TIMEOUT_S} s: {log}"
    orange = {name: pixels_of(png, ARM_COLOR) for name, png in shots.items()}
    print(f"pixels of the arm's orange: {orange} (graphics: {graphics}; shots in {tmp_path})")
    print(f"seconds from opening the page to the scene drawn: {drawn}")
    assert orange["arm"] >= orange["no_arm"] + 1000, orange

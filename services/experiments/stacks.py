"""What the experiments need to run a stack: a free endpoint for its router, the lockstep
stack itself, the wait for a run's end, and the error a run that did not finish raises.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from comanip.errors import ComanipError
from comanip.scenario import Scenario

from ..runtime import Launcher
from ..runtime.launch_types import LOCKSTEP_START_TIMEOUT, Deployment


class ExperimentError(ComanipError):
    """A run did not finish: a service died, the sim failed, or it timed out."""


def wait_for_run(
    finished: threading.Event,
    stack: Launcher,
    timeout_s: float,
    report: Callable[[], None] | None = None,
) -> None:
    """Wait until ``finished`` is set; raise if a service of ``stack`` dies or time runs out.
    ``report`` (progress) is called each time round."""
    deadline = time.monotonic() + timeout_s
    while not finished.wait(0.2):  # an event wait; 0.2 s to notice a dead service
        if report is not None:
            report()
        if stack.done.is_set():
            raise ExperimentError(f"a service stopped during the run: {stack.failure}")
        if time.monotonic() > deadline:
            raise ExperimentError(f"the run did not finish within {timeout_s} s")


def free_endpoint() -> str:
    """A TCP endpoint on loopback with a port nobody listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    return f"tcp/127.0.0.1:{port}"


def lockstep_stack(
    services: Iterable[str],
    workdir: Path,
    scenario: Scenario,
    scenario_path: Path,
    settings: Mapping[str, Mapping[str, Any]],
    endpoint: str,
    deployment: Deployment = "processes",
) -> Launcher:
    """``services`` as one lockstep stack at the scenario's robot rate, its router listening on
    ``endpoint``; started by its ``with`` block, given :data:`LOCKSTEP_START_TIMEOUT`."""
    return Launcher(
        list(services),
        workdir=workdir,
        mode="lockstep",
        robot_rate_hz=scenario.robot_rate_hz,
        scenario_path=scenario_path,
        settings=settings,
        listen=endpoint,
        start_timeout=LOCKSTEP_START_TIMEOUT,
        composed=deployment == "composed",
    )

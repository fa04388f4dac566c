"""The launcher's vocabulary: what to launch (:class:`ServiceSpec`), how a process ended
(:class:`ProcessExit`), the error a start or a death raises (:class:`LaunchError`), and which
services are the robot side (:data:`ROBOT_SIDE`): the ones that hold the arm and so are stopped
first and never stopped because a peer died.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Literal

from comanip.errors import ComanipError, ParameterError
from comanip.keys import Service

RouterKind = Literal["auto", "zenohd", "python", "none"]
"""Which router to start: ``zenohd`` if on PATH else Python (auto), one of them, or none (use
a router already listening on the endpoint)."""

Deployment = Literal["processes", "composed"]
"""Every service its own OS process (the design's deployment, the default), or sensor_io,
safety and the controller inside the sim's process (``comanip up --composed``)."""

LogTarget = Literal["files", "inherit"]
"""Where the children's stdout and stderr go: ``<workdir>/<name>.log``, or this terminal."""

ROUTER: Final = "router"
"""Name of the router process in exit reports."""

DEFAULT_START_TIMEOUT: Final = 30.0
"""How long :meth:`Launcher.start` waits for the router and every service, in [s]."""

LOCKSTEP_START_TIMEOUT: Final = 120.0
"""The same wait for a lockstep run (experiments, calibration), in [s]: nothing moves until the
run starts, so a slow start costs only time, and on a loaded 2-core machine a service's first
start (numba compiling the controller's tick into a fresh cache) was seen to take over 30 s and
fail robustness worlds that would have run."""

DEFAULT_STOP_TIMEOUT: Final = 5.0
"""How long a process may take to exit after SIGTERM before it gets SIGKILL, in [s]."""


class LaunchError(ComanipError):
    """The stack could not start, or a process of it died.

    Attributes:
        exits: How each process that ended ended, by name.
    """

    def __init__(self, message: str, exits: Mapping[str, ProcessExit]) -> None:
        super().__init__(message)
        self.exits = dict(exits)


@dataclass(frozen=True)
class ServiceSpec:
    """One service to launch.

    Attributes:
        name: The service (a :class:`~comanip.keys.Service`): names its settings file, its
            log, its liveliness token and, by default, its module.
        settings: The service's own settings (a mapping of its settings class's fields);
            they win over the launcher's common fields.
        command: The command to run, without ``--config FILE`` (appended); None runs
            ``python -m comanip.services.<name>`` with this interpreter.
        env: Extra environment variables of this process.
    """

    name: str
    settings: Mapping[str, Any] = field(default_factory=dict)
    command: tuple[str, ...] | None = None
    env: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        try:
            Service(self.name)
        except ValueError:
            valid = ", ".join(s.value for s in Service)
            raise ParameterError(f"service {self.name!r} is not one of {valid}") from None

    def argv(self, config_path: Path) -> list[str]:
        """The full command line of the process."""
        command = self.command or (sys.executable, "-m", f"comanip.services.{self.name}")
        return [*command, "--config", str(config_path)]


@dataclass(frozen=True)
class ProcessExit:
    """How one process of the stack ended.

    Attributes:
        name: ``"router"`` or the service's name.
        pid: Its process id.
        returncode: Its exit code; negative: killed by that signal (``-9`` SIGKILL).
        expected: True if it ended because the launcher stopped it.
        log: Its log file, or None if it wrote to the terminal.
    """

    name: str
    pid: int
    returncode: int
    expected: bool
    log: Path | None

    @property
    def clean(self) -> bool:
        """True if it was asked to stop and exited normally (0, or by SIGTERM for zenohd)."""
        return self.expected and self.returncode in (0, -signal.SIGTERM)

    def describe(self) -> str:
        """One line for a report, e.g. ``controller (pid 42) exited with code 1``."""
        if self.returncode < 0:
            how = f"was killed by {signal.Signals(-self.returncode).name}"
        else:
            how = f"exited with code {self.returncode}"
        why = "" if self.expected else " unexpectedly"
        where = f"; log: {self.log}" if self.log is not None else ""
        return f"{self.name} (pid {self.pid}) {how}{why}{where}"


ROBOT_SIDE: Final = frozenset({"sim", "ur_bridge"})
"""The services that hold the arm: stopped first (the arm comes to rest before anything else
goes) and never because a peer died."""

__all__ = [
    "DEFAULT_START_TIMEOUT",
    "DEFAULT_STOP_TIMEOUT",
    "LOCKSTEP_START_TIMEOUT",
    "ROBOT_SIDE",
    "ROUTER",
    "Deployment",
    "LaunchError",
    "LogTarget",
    "ProcessExit",
    "RouterKind",
    "ServiceSpec",
]

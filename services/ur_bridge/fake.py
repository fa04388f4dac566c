"""FakeRobot: a test double of the ur_rtde boundary (:class:`~.rtde.RobotInterface`).

It records every call with its ``time.monotonic()`` timestamp, integrates q from the last
``speedJ`` (at once, no acceleration), and can be told in-process to protective-stop, to
recover, to drop the connection or get it back by itself, or to raise from a call. With
``log_path`` it appends each call to a JSON-lines file as it happens (``{"t": …, "call":
"speedJ", "args": […]}``), so a test of a real OS process can read what the bridge did, up to
its last call. It is selected with ``backend = "fake"``.

What it does not model: the controller's own acceleration ramps, the watchdog tripping, joint
limits, a blocking ``speedStop``.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path
from typing import IO, Any, Final

import numpy as np

from comanip.message_fields import RobotMode, SafetyMode

HOME_Q: Final = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)
"""Joint positions the fake starts at [rad] (the library's home pose)."""

MOTION_CALLS: Final = frozenset({"speedJ", "speedStop"})
"""Calls that command motion."""


@dataclass(frozen=True)
class Call:
    """One call of the boundary, or one event the test caused (name starting ``fake.``).

    Attributes:
        t: ``time.monotonic()`` when it was made [s].
        name: The ur_rtde method, e.g. ``"speedJ"``.
        args: Its arguments (vectors as lists).
        result: What it returned (None for methods returning nothing).
    """

    t: float
    name: str
    args: tuple[Any, ...]
    result: Any = None


class FakeRobot:
    """A UR arm in memory that speaks :class:`~.rtde.RobotInterface`.

    Args:
        rate_hz: The control rate ``waitPeriod`` paces [Hz].
        log_path: A JSON-lines file to append every call to, or None.
        q0: Initial joint positions [rad].
        keep_calls: Keep the calls in memory for :meth:`calls` (a long run with only the file
            log should not: two calls a period add up).
    """

    def __init__(
        self,
        rate_hz: float = 500.0,
        log_path: Path | None = None,
        q0: Sequence[float] = HOME_Q,
        keep_calls: bool = True,
    ) -> None:
        self.period = 1.0 / rate_hz
        self._lock = threading.Condition()
        self._calls: list[Call] = []
        self._keep_calls = keep_calls
        self._log: IO[str] | None = (
            open(log_path, "a", encoding="utf-8") if log_path is not None else None  # noqa: SIM115
        )
        self._q = np.array(q0, dtype=np.float64)
        self._qd = np.zeros(6)
        self._t_last = time.monotonic()
        self._connected = True
        self._reconnect_failures = 0
        self._robot_mode = RobotMode.RUNNING
        self._safety_mode = SafetyMode.NORMAL
        self.watchdog_hz: float | None = None
        self._raise: dict[str, Exception] = {}

    # -- what the test sees ------------------------------------------------------------------

    def calls(self, name: str | None = None) -> list[Call]:
        """A copy of the calls so far (only those called ``name`` if given)."""
        with self._lock:
            return [c for c in self._calls if name is None or c.name == name]

    def wait_for(self, predicate: Callable[[list[Call]], bool], timeout: float) -> bool:
        """Wait until ``predicate(calls)`` holds (checked on every call), at most ``timeout``
        [s]. Returns whether it held."""
        with self._lock:
            return self._lock.wait_for(lambda: predicate(self._calls), timeout)

    @property
    def q(self) -> tuple[float, ...]:
        """Current joint positions [rad]."""
        with self._lock:
            self._advance()
            return tuple(float(v) for v in self._q)

    # -- what the test does to it ------------------------------------------------------------

    def trigger_protective_stop(self) -> None:
        """Protective stop: the arm halts, modes say so, motion commands fail."""
        with self._lock:
            self._advance()
            self._qd[:] = 0.0
            self._safety_mode = SafetyMode.PROTECTIVE_STOP
            self._record("fake.protective_stop", ())

    def clear_protective_stop(self) -> None:
        """The operator unlocked the protective stop: NORMAL again."""
        with self._lock:
            self._safety_mode = SafetyMode.NORMAL
            self._record("fake.protective_stop_cleared", ())

    def drop_connection(self, reconnect_failures: int = 0) -> None:
        """The link breaks: the arm halts (the controller's watchdog), ``isConnected`` is
        False and the next ``reconnect_failures`` reconnect attempts fail."""
        with self._lock:
            self._advance()
            self._qd[:] = 0.0
            self._connected = False
            self._reconnect_failures = reconnect_failures
            self.watchdog_hz = None
            self._record("fake.connection_dropped", (reconnect_failures,))

    def restore_connection(self) -> None:
        """The link comes back by itself (ur_rtde's receive thread reconnects on its own); the
        control program was uploaded again, so it has no watchdog."""
        with self._lock:
            self._connected = True
            self.watchdog_hz = None
            self._record("fake.connection_restored", ())

    def raise_on_next(self, method: str, error: Exception) -> None:
        """The next call of ``method`` (e.g. ``"getActualQ"``) raises ``error``."""
        with self._lock:
            self._raise[method] = error

    # -- RobotInterface ----------------------------------------------------------------------

    def initPeriod(self) -> timedelta:
        return timedelta(seconds=time.monotonic())

    def waitPeriod(self, t_cycle_start: timedelta) -> None:
        remaining = t_cycle_start.total_seconds() + self.period - time.monotonic()
        if remaining > 0.0:
            time.sleep(remaining)

    def speedJ(self, qd: Sequence[float], acceleration: float, time: float) -> bool:
        with self._lock:
            self._advance()
            ok = self._can_execute()
            if ok:
                self._qd = np.array(qd, dtype=np.float64)
            self._record("speedJ", ([float(v) for v in qd], acceleration, time), ok)
            return ok

    def speedStop(self, a: float) -> bool:
        with self._lock:
            self._advance()
            ok = self._connected
            if ok:
                self._qd[:] = 0.0
            self._record("speedStop", (a,), ok)
            return ok

    def setWatchdog(self, min_frequency: float) -> bool:
        with self._lock:
            # ur_rtde refuses non-realtime commands during a protective stop.
            ok = self._connected and self._safety_mode != SafetyMode.PROTECTIVE_STOP
            if ok:
                self.watchdog_hz = min_frequency
            self._record("setWatchdog", (min_frequency,), ok)
            return ok

    def kickWatchdog(self) -> bool:
        with self._lock:
            self._record("kickWatchdog", (), self._connected)
            return self._connected

    def stopScript(self) -> None:
        with self._lock:
            self._advance()
            self._qd[:] = 0.0
            self.watchdog_hz = None
            self._record("stopScript", ())

    def getActualQ(self) -> list[float]:
        with self._lock:
            self._maybe_raise("getActualQ")
            self._advance()
            return [float(v) for v in self._q]

    def getActualQd(self) -> list[float]:
        with self._lock:
            return [float(v) for v in self._qd]

    def getActualTCPPose(self) -> list[float]:
        return [0.4, -0.1, 0.3, 0.0, math.pi, 0.0]

    def getActualTCPForce(self) -> list[float]:
        return [0.0] * 6

    def getRobotMode(self) -> int:
        with self._lock:
            return int(self._robot_mode)

    def getSafetyMode(self) -> int:
        with self._lock:
            return int(self._safety_mode)

    def isProtectiveStopped(self) -> bool:
        with self._lock:
            return self._safety_mode == SafetyMode.PROTECTIVE_STOP

    def isEmergencyStopped(self) -> bool:
        return False

    def isConnected(self) -> bool:
        with self._lock:
            return self._connected

    def reconnect(self) -> bool:
        with self._lock:
            if self._reconnect_failures > 0:
                self._reconnect_failures -= 1
                ok = False
            else:
                self._connected = ok = True
            self._record("reconnect", (), ok)
            return ok

    def disconnect(self) -> None:
        with self._lock:
            self._connected = False
            self._record("disconnect", ())
            if self._log is not None:
                self._log.close()
                self._log = None

    # -- internals ---------------------------------------------------------------------------

    def _can_execute(self) -> bool:
        return (
            self._connected
            and self._robot_mode == RobotMode.RUNNING
            and self._safety_mode in (SafetyMode.NORMAL, SafetyMode.REDUCED)
        )

    def _maybe_raise(self, method: str) -> None:
        error = self._raise.pop(method, None)
        if error is not None:
            self._record("fake.raised", (method, repr(error)))
            raise error

    def _advance(self) -> None:
        now = time.monotonic()
        self._q += self._qd * (now - self._t_last)
        self._t_last = now

    def _record(self, name: str, args: tuple[Any, ...], result: Any = None) -> None:
        call = Call(time.monotonic(), name, args, result)
        if self._keep_calls:
            self._calls.append(call)
        if self._log is not None:
            line = {"t": call.t, "call": name, "args": list(args), "result": result}
            self._log.write(json.dumps(line) + "\n")
            self._log.flush()
        self._lock.notify_all()


def read_call_log(path: Path) -> list[Call]:
    """The calls a :class:`FakeRobot` wrote to ``path`` (JSON lines)."""
    calls = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip():
            entry = json.loads(line)
            calls.append(Call(entry["t"], entry["call"], tuple(entry["args"]), entry["result"]))
    return calls

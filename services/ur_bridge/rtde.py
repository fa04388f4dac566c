"""The boundary between ur_bridge and the arm: exactly the ur_rtde calls the bridge makes.

:class:`RobotInterface` lists them, with ur_rtde's own names and units, so that the real arm
(:class:`UrRtdeInterface`, ``rtde_control`` + ``rtde_receive``) and the test double
(:class:`~.fake.FakeRobot`) are interchangeable. What the bridge relies on, read from ur_rtde
1.6.5 (``rtde_control_interface.cpp``):

* ``speedJ`` and ``kickWatchdog`` are "realtime" commands: sent without waiting for the control
  script; ``speedStop``, ``setWatchdog`` and ``stopScript`` wait until the script has executed
  them (``speedStop`` runs ``stopj``, so it returns once the arm has decelerated).
* Every command writes ``input_int_register_0``, the register ``setWatchdog(f)`` asks the
  script to watch (``rtde_set_watchdog(..., f, "stop")``): any command kicks the watchdog.
* A command sent while the RTDE connection is down makes ur_rtde reconnect and send it anyway;
  the bridge therefore checks :meth:`RobotInterface.isConnected` before every motion command.
* ``reconnect()`` uploads the control script again, and a new program has no watchdog: the
  bridge arms it again after every reconnection.
* ``initPeriod()``/``waitPeriod(t)`` pace a loop at the control interface's frequency.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Sequence
from datetime import timedelta
from typing import Any, Protocol

from comanip.errors import ComanipError

REAL_EXTRA_HINT = "pip install 'comanip[real]'"
"""How to install ur_rtde for the real arm."""


class RobotUnavailableError(ComanipError):
    """The robot cannot be reached, or ur_rtde is not installed."""


class RobotInterface(Protocol):
    """The ur_rtde calls ur_bridge uses (``RTDEControlInterface`` and ``RTDEReceiveInterface``).

    Vectors are 6 floats, shoulder_pan to wrist_3 for joints. Any call may raise
    ``RuntimeError`` (ur_rtde's C++ exceptions) when the connection breaks.
    """

    # -- pacing (RTDEControlInterface) -------------------------------------------------------

    def initPeriod(self) -> timedelta:
        """Start of a control period (ur_rtde: a steady-clock time point)."""
        ...

    def waitPeriod(self, t_cycle_start: timedelta) -> None:
        """Sleep until one robot period after ``t_cycle_start``."""
        ...

    # -- commands (RTDEControlInterface) -----------------------------------------------------

    def speedJ(self, qd: Sequence[float], acceleration: float, time: float) -> bool:
        """Joint speed ``qd`` [rad/s], leading axis accelerating at ``acceleration`` [rad/s²];
        ``time`` [s] before returning (0: at once). ur_rtde repeats it until the next command."""
        ...

    def speedStop(self, a: float) -> bool:
        """Leave speed mode, decelerating the leading joint at ``a`` [rad/s²]."""
        ...

    def setWatchdog(self, min_frequency: float) -> bool:
        """Stop the control program when no command arrives for 1/``min_frequency`` [s]."""
        ...

    def kickWatchdog(self) -> bool:
        """Count as a command for the watchdog, moving nothing."""
        ...

    def stopScript(self) -> None:
        """End the control program on the controller (its watchdog goes with it)."""
        ...

    # -- readings (RTDEReceiveInterface) -----------------------------------------------------

    def getActualQ(self) -> list[float]:
        """Joint positions [rad]."""
        ...

    def getActualQd(self) -> list[float]:
        """Joint velocities [rad/s]."""
        ...

    def getActualTCPPose(self) -> list[float]:
        """TCP pose [x, y, z, rx, ry, rz] in the base frame, [m] and axis-angle [rad]."""
        ...

    def getActualTCPForce(self) -> list[float]:
        """The controller's TCP wrench estimate [f; τ], base axes, [N, N·m]."""
        ...

    def getRobotMode(self) -> int:
        """Robot mode code (:class:`comanip.message_fields.RobotMode`)."""
        ...

    def getSafetyMode(self) -> int:
        """Safety mode code (:class:`comanip.message_fields.SafetyMode`)."""
        ...

    def isProtectiveStopped(self) -> bool:
        """True while the arm is in a protective stop."""
        ...

    def isEmergencyStopped(self) -> bool:
        """True while an emergency stop is active."""
        ...

    # -- connection (both interfaces) --------------------------------------------------------

    def isConnected(self) -> bool:
        """True if both RTDE connections are up."""
        ...

    def reconnect(self) -> bool:
        """Connect both interfaces again (uploads the control script again)."""
        ...

    def disconnect(self) -> None:
        """Close both connections."""
        ...


def _import_ur_rtde() -> tuple[Any, Any]:
    try:
        control = importlib.import_module("rtde_control")
        receive = importlib.import_module("rtde_receive")
    except ImportError as exc:
        raise RobotUnavailableError(
            f"ur_bridge backend 'rtde' needs ur_rtde, which is not installed ({exc}); "
            f"install it with: {REAL_EXTRA_HINT}"
        ) from exc
    return control, receive


class UrRtdeInterface:
    """:class:`RobotInterface` on the real arm: one ``RTDEControlInterface`` (which uploads
    ur_rtde's control script) and one ``RTDEReceiveInterface``, at the robot's rate.

    ur_rtde is imported here, not at module level, so the package works without it.

    Args:
        host: The robot's IP address or host name.
        rate_hz: The robot's control rate [Hz]: 125 (CB3) or 500 (e-Series).

    Raises:
        RobotUnavailableError: If ur_rtde is missing, or the robot cannot be connected.
    """

    def __init__(self, host: str, rate_hz: float) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise RobotUnavailableError(f"rate_hz must be finite and > 0, got {rate_hz!r}")
        control, receive = _import_ur_rtde()
        try:
            self._control: Any = control.RTDEControlInterface(host, rate_hz)
        except RuntimeError as exc:
            raise RobotUnavailableError(f"cannot connect to the UR at {host}: {exc}") from exc
        try:
            self._receive: Any = receive.RTDEReceiveInterface(host, rate_hz)
        except RuntimeError as exc:
            self._control.disconnect()
            raise RobotUnavailableError(f"cannot connect to the UR at {host}: {exc}") from exc

    def initPeriod(self) -> timedelta:
        start: timedelta = self._control.initPeriod()
        return start

    def waitPeriod(self, t_cycle_start: timedelta) -> None:
        self._control.waitPeriod(t_cycle_start)

    def speedJ(self, qd: Sequence[float], acceleration: float, time: float) -> bool:
        return bool(self._control.speedJ(list(qd), acceleration, time))

    def speedStop(self, a: float) -> bool:
        return bool(self._control.speedStop(a))

    def setWatchdog(self, min_frequency: float) -> bool:
        return bool(self._control.setWatchdog(min_frequency))

    def kickWatchdog(self) -> bool:
        return bool(self._control.kickWatchdog())

    def stopScript(self) -> None:
        self._control.stopScript()

    def getActualQ(self) -> list[float]:
        return list(self._receive.getActualQ())

    def getActualQd(self) -> list[float]:
        return list(self._receive.getActualQd())

    def getActualTCPPose(self) -> list[float]:
        return list(self._receive.getActualTCPPose())

    def getActualTCPForce(self) -> list[float]:
        return list(self._receive.getActualTCPForce())

    def getRobotMode(self) -> int:
        return int(self._receive.getRobotMode())

    def getSafetyMode(self) -> int:
        return int(self._receive.getSafetyMode())

    def isProtectiveStopped(self) -> bool:
        return bool(self._receive.isProtectiveStopped())

    def isEmergencyStopped(self) -> bool:
        return bool(self._receive.isEmergencyStopped())

    def isConnected(self) -> bool:
        return bool(self._control.isConnected()) and bool(self._receive.isConnected())

    def reconnect(self) -> bool:
        ok = True
        if not self._receive.isConnected():
            ok = bool(self._receive.reconnect()) and ok
        if not self._control.isConnected():
            ok = bool(self._control.reconnect()) and ok
        return ok and self.isConnected()

    def disconnect(self) -> None:
        self._control.disconnect()
        self._receive.disconnect()

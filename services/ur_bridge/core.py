"""The bridge's logic, decided once a robot period: ``speedJ`` (clamped), ``speedStop``, or
nothing. No Zenoh, no ur_rtde.

Rules, in order:

1. The robot must be able to move: connected, not protective- or emergency-stopped, RUNNING
   with a NORMAL or REDUCED safety mode. Otherwise stop (if moving) and hold.
2. The newest command must be fresh: received at most ``command_timeout_periods`` robot periods
   ago, on the receiver's monotonic clock, and answering a state published at most that long
   ago (``state_stamp``, the bridge's own stamp: a command held up between the PCs is stale
   whenever it arrives). Otherwise stop (if moving) and hold. The loop checks
   once a period and, when a command would pass that age before the next period, once more at
   that instant: the stop goes out within ``command_timeout_periods`` of the last command.
2a. No latched fault may be reported (:attr:`~comanip.services.runtime.FaultMonitor.blocked`:
   the bridge's own ``command_lost`` or ``peer_lost_<service>``, or a live peer's fault).
   Otherwise stop (if moving) and hold, as for rule 1.
3. After any stop (rules 1, 2 and 2a, a lost connection, and the start of the bridge) motion resumes
   only for a command answering a state published after recovery:
   ``command.state_stamp >= recovery_stamp``, the stamp of the first state published once the
   robot could move again. A command computed before the stop never moves the arm.
4. What is sent is the command limited to ``max_joint_speed`` and ``acceleration`` with its
   direction kept (:func:`comanip.limits.limit_joint_velocity`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Final

import numpy as np

from comanip.errors import ParameterError
from comanip.limits import limit_joint_velocity
from comanip.message_fields import MOVABLE_SAFETY_MODES, RobotMode, SafetyMode
from comanip.messages import JointVelocityCommand, RobotState

Vec6 = tuple[float, float, float, float, float, float]

ZERO6: Final[Vec6] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def vec6(values: object, name: str) -> Vec6:
    """``values`` as a tuple of 6 finite floats.

    Raises:
        ParameterError: If it is not 6 finite numbers (ur_rtde returns [] when it has none).
    """
    arr = np.asarray(values, dtype=np.float64)
    if arr.shape != (6,) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name}: expected 6 finite floats, got {values!r}")
    a = [float(v) for v in arr]
    return (a[0], a[1], a[2], a[3], a[4], a[5])


STOP_LEAD_S = 1e-3
"""How much sooner than ``command_timeout`` the bridge stops the arm, in [s] (see
:attr:`BridgeConfig.stop_after`)."""


@dataclass(frozen=True)
class RobotReading:
    """What the bridge read from the robot in one period (``RTDEReceiveInterface``).

    Attributes:
        q: Joint positions [rad].
        qd: Joint velocities [rad/s].
        tcp_pose: TCP pose [m, rad] in the base frame, or None.
        tcp_force: TCP wrench [N, N·m] in base axes, or None.
        robot_mode: ``getRobotMode``.
        safety_mode: ``getSafetyMode``.
        protective_stopped: ``isProtectiveStopped``.
        emergency_stopped: ``isEmergencyStopped``.
    """

    q: Vec6
    qd: Vec6
    tcp_pose: Vec6 | None
    tcp_force: Vec6 | None
    robot_mode: RobotMode
    safety_mode: SafetyMode
    protective_stopped: bool = False
    emergency_stopped: bool = False

    @property
    def published_safety_mode(self) -> SafetyMode:
        """The safety mode to publish: never a movable one while a stop flag is raised (the
        flags and the mode are separate RTDE fields and may lag each other by a cycle)."""
        if self.safety_mode in MOVABLE_SAFETY_MODES:
            if self.emergency_stopped:
                return SafetyMode.ROBOT_EMERGENCY_STOP
            if self.protective_stopped:
                return SafetyMode.PROTECTIVE_STOP
        return self.safety_mode

    def to_state(self, stamp: float, seq: int, period: float) -> RobotState:
        """The :class:`RobotState` to publish, stamped ``stamp`` [s] (receiver's clock)."""
        return RobotState(
            stamp=stamp,
            seq=seq,
            q=self.q,
            qd=self.qd,
            robot_mode=self.robot_mode,
            safety_mode=self.published_safety_mode,
            period=period,
            tcp_pose=self.tcp_pose,
            tcp_force=self.tcp_force,
        )


class Action(StrEnum):
    """What the bridge sends this period."""

    SPEEDJ = "speedJ"
    """``speedJ(qd, acceleration, 0)``."""

    STOP = "speedStop"
    """``speedStop(stop_deceleration)``: the arm was moving and must not any more."""

    HOLD = "hold"
    """No motion command (the arm is stopped): only kick the watchdog."""


class Reason(StrEnum):
    """Why the bridge does not move the arm."""

    NOT_CONNECTED = "not_connected"
    EMERGENCY_STOP = "emergency_stop"
    PROTECTIVE_STOP = "protective_stop"
    NOT_RUNNING = "robot_not_running"
    WATCHDOG_NOT_ARMED = "watchdog_not_armed"
    FAULT_LATCHED = "fault_latched"
    NO_COMMAND = "no_command"
    COMMAND_STALE = "command_stale"
    AWAITING_FRESH_COMMAND = "awaiting_fresh_command"


@dataclass(frozen=True)
class Decision:
    """The outcome of one period.

    Attributes:
        action: What to send.
        qd: The joint velocity to send with ``speedJ`` [rad/s]; zero otherwise.
        reason: Why the arm does not move (None while it does).
        events: Changes worth a log line (safety or robot mode changed, recovery).
    """

    action: Action
    qd: Vec6 = ZERO6
    reason: Reason | None = None
    events: tuple[str, ...] = field(default=())


@dataclass(frozen=True)
class BridgeConfig:
    """Limits of the bridge.

    Attributes:
        period: Robot control period [s] (0.008 CB3, 0.002 e-Series).
        command_timeout_periods: A command older than this many periods stops the arm [-].
        max_joint_speed: Largest joint speed sent [rad/s].
        acceleration: Largest joint acceleration sent [rad/s²].
    """

    period: float
    command_timeout_periods: float = 3.0
    max_joint_speed: float = 1.0
    acceleration: float = 2.0

    def __post_init__(self) -> None:
        for name in ("period", "command_timeout_periods", "max_joint_speed", "acceleration"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"BridgeConfig.{name} must be finite and > 0, got {value!r}")

    @property
    def stop_after(self) -> float:
        """The command age [s] at which the arm is stopped: ``STOP_LEAD_S`` short of
        :attr:`command_timeout`, so that ``speedStop`` goes out within the timeout of the
        command's publication (its transport and the loop's wake-up take about that)."""
        return max(self.command_timeout - STOP_LEAD_S, 0.5 * self.command_timeout)

    @property
    def command_timeout(self) -> float:
        """Largest command age that still moves the arm [s]; the loop stops the arm at the
        instant a command passes it (not at the next period's check)."""
        return self.command_timeout_periods * self.period


class BridgeLogic:
    """Decides each period what to send to the arm (see the module docstring for the rules).

    Args:
        config: Period and limits.
    """

    def __init__(self, config: BridgeConfig) -> None:
        self.config = config
        self.moving = False
        """True while the last motion command sent was a ``speedJ``."""
        self.recovery_stamp: float | None = None
        """Stamp of the first state published once the robot could move after the last stop;
        None while a stop condition holds (and before the first period)."""
        self.qd_sent = np.zeros(6)
        self._robot_mode: RobotMode | None = None
        self._safety_mode: SafetyMode | None = None
        self._blocked_by: Reason | None = None

    def update(
        self,
        reading: RobotReading | None,
        stamp: float,
        command: JointVelocityCommand | None,
        t_receive: float,
        now: float,
        *,
        watchdog_armed: bool = True,
        fault: str | None = None,
    ) -> Decision:
        """Decide this period's command.

        Args:
            reading: The robot's state this period; None when not connected.
            stamp: Stamp of the state published this period [s] (ignored if not connected).
            command: The newest command received, or None.
            t_receive: Its receive time, monotonic clock [s].
            now: This period's time, same clock [s].
            watchdog_armed: The RTDE watchdog is armed on the running control program; the
                arm never moves without it.
            fault: Why a latched fault forbids motion (``FaultMonitor.blocked``), or None.
        """
        events = self._watch(reading)
        blocker = why_not_movable(reading)
        if blocker is None and not watchdog_armed:
            blocker = Reason.WATCHDOG_NOT_ARMED
        if blocker is None and fault is not None:
            blocker = Reason.FAULT_LATCHED
        if blocker is not None:
            if blocker != self._blocked_by:
                why = f" ({fault})" if blocker == Reason.FAULT_LATCHED else ""
                events.append(f"arm held: {blocker.value}{why}")
            self._blocked_by = blocker
            self.recovery_stamp = None
            return self._stop(blocker, events)
        if self.recovery_stamp is None:
            self.recovery_stamp = stamp
            if self._blocked_by is not None:
                events.append(
                    f"robot can move again ({self._blocked_by.value} cleared): motion only for "
                    f"commands answering states stamped >= {stamp:.6f}"
                )
            self._blocked_by = None
        if command is None:
            return self._stop(Reason.NO_COMMAND, events)
        # The loop also checks at the instant a command would pass the timeout within a
        # period (BridgeLoop._stop_at_deadline), so the stop is not up to a period late.
        if now - t_receive > self.config.stop_after:
            if self.moving:
                events.append(
                    f"command stale ({(now - t_receive) / self.config.period:.1f} periods old): "
                    "stopping"
                )
                self.recovery_stamp = None  # the next state published starts the recovery
            return self._stop(Reason.COMMAND_STALE, events)
        if command.state_stamp < self.recovery_stamp:
            return self._stop(Reason.AWAITING_FRESH_COMMAND, events)
        if stamp - command.state_stamp > self.config.stop_after:
            # Fresh on arrival, but it answers a state older than the timeout (the bridge's own
            # stamps): held up on the way (latency between the PCs, a burst after a stall).
            if self.moving:
                periods = (stamp - command.state_stamp) / self.config.period
                events.append(f"command answers a state {periods:.1f} periods old: stopping")
                self.recovery_stamp = None
            return self._stop(Reason.COMMAND_STALE, events)
        qd = limit_joint_velocity(
            command.qd,
            self.qd_sent,
            self.config.period,
            self.config.max_joint_speed,
            self.config.acceleration,
        )
        self.qd_sent = qd
        self.moving = True
        return Decision(Action.SPEEDJ, qd=vec6(qd, "qd"), events=tuple(events))

    def _stop(self, reason: Reason, events: list[str]) -> Decision:
        if self.moving:
            self.moving = False
            self.qd_sent = np.zeros(6)
            return Decision(Action.STOP, reason=reason, events=tuple(events))
        return Decision(Action.HOLD, reason=reason, events=tuple(events))

    def _watch(self, reading: RobotReading | None) -> list[str]:
        """Log lines for changes of robot or safety mode."""
        events: list[str] = []
        if reading is None:
            return events
        safety = reading.published_safety_mode
        if self._robot_mode is not None and reading.robot_mode != self._robot_mode:
            events.append(f"robot mode {self._robot_mode.name} -> {reading.robot_mode.name}")
        if self._safety_mode is not None and safety != self._safety_mode:
            events.append(f"safety mode {self._safety_mode.name} -> {safety.name}")
        self._robot_mode, self._safety_mode = reading.robot_mode, safety
        return events


class CommandLossWatch:
    """When the bridge latches ``command_lost``: commands had been arriving, the bridge has been
    publishing states without a gap, and the newest command is older than ``fault_after``,
    counted from the later of its receipt and the start of that run of states. While the robot
    link is down the bridge publishes no states, so no command is due: that is not a loss.

    Args:
        fault_after: Largest effective command age that does not latch [s].
    """

    def __init__(self, fault_after: float) -> None:
        if not (math.isfinite(fault_after) and fault_after > 0.0):
            raise ParameterError(f"fault_after must be finite and > 0, got {fault_after!r}")
        self.fault_after = fault_after
        self._publishing_since: float | None = None
        self.age: float | None = None
        """The newest command's effective age at the last :meth:`update` [s], or None before
        the first command."""

    def update(self, publishing: bool, commanded: bool, t_receive: float, now: float) -> bool:
        """One period; returns True when the commands are lost.

        Args:
            publishing: The bridge publishes a state this period.
            commanded: A command was ever received.
            t_receive: The newest command's receive time [s] (monotonic clock).
            now: This period's time [s], same clock.
        """
        if not publishing:
            self._publishing_since = None
        elif self._publishing_since is None:
            self._publishing_since = now
        if not commanded:
            self.age = None
            return False
        since = self._publishing_since if self._publishing_since is not None else now
        self.age = now - max(t_receive, since)
        return self.age > self.fault_after


def why_not_movable(reading: RobotReading | None) -> Reason | None:
    """Why the robot cannot execute motion now (None: it can)."""
    if reading is None:
        return Reason.NOT_CONNECTED
    if reading.emergency_stopped:
        return Reason.EMERGENCY_STOP
    if reading.protective_stopped or reading.safety_mode == SafetyMode.PROTECTIVE_STOP:
        return Reason.PROTECTIVE_STOP
    if reading.robot_mode != RobotMode.RUNNING or reading.safety_mode not in MOVABLE_SAFETY_MODES:
        return Reason.NOT_RUNNING
    return None

"""The bridge's period loop: read the arm, decide (:class:`~.core.BridgeLogic`), send, publish.

Each connected period sends exactly one command, and every command kicks the RTDE watchdog
(they all write the register it watches): ``speedJ`` while moving, ``speedStop`` once when motion
must end, ``kickWatchdog`` otherwise. A ``kickWatchdog`` after a ``speedJ`` in the same period
would overwrite the command register before the control script had read the ``speedJ``.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Protocol

from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import JointVelocityCommand, RobotState

from ..runtime import FaultMonitor, TypedPublisher
from .core import (
    Action,
    BridgeLogic,
    CommandLossWatch,
    Decision,
    RobotReading,
    Vec6,
    vec6,
    why_not_movable,
)
from .rtde import RobotInterface

log = logging.getLogger("comanip.ur_bridge")


@dataclass(frozen=True)
class LoopConfig:
    """Settings of the loop that are not the logic's.

    Attributes:
        watchdog_hz: ``setWatchdog`` minimum frequency [Hz].
        acceleration: ``speedJ`` acceleration [rad/s²].
        stop_deceleration: ``speedStop`` deceleration [rad/s²].
        reconnect_interval_s: Time between reconnection (and watchdog arming) attempts [s].
    """

    watchdog_hz: float
    acceleration: float
    stop_deceleration: float
    reconnect_interval_s: float


_DEADLINE_MARGIN_S = 1e-4
"""Wake this long after a command's age limit, so that it has surely passed, in [s]."""


class LatestCommand:
    """The newest joint-velocity command and its receive time (monotonic clock, [s])."""

    def __init__(self) -> None:
        self.command: JointVelocityCommand | None = None
        self.t_receive = float("-inf")

    def on_command(self, msg: JointVelocityCommand, t_receive: float) -> None:
        kept = self.command
        if kept is not None and (msg.state_stamp, msg.seq) <= (kept.state_stamp, kept.seq):
            return  # reordered or duplicated on the way: never older than the one kept
        self.command, self.t_receive = msg, t_receive

    def forget(self) -> None:
        """As before the first command (called under the node lock)."""
        self.command, self.t_receive = None, float("-inf")


class PeriodHooks(Protocol):
    """What the composed deployment does in each period of the bridge (its services run in the
    bridge's process): the state through them, so the period's command answers its own state,
    and, the command sent, the observers' messages."""

    def on_state(self, state: RobotState, now: float) -> None:
        """The period's state [``now``: monotonic, s]; a command it gives goes into the
        bridge's :class:`LatestCommand` before the period decides."""
        ...

    def after_period(self, t_start: float, period: float) -> None:
        """The period's command has been sent (its start at ``t_start``, monotonic [s])."""
        ...


class BridgeLoop:
    """Runs the bridge at the robot's rate until ``stop``.

    Args:
        robot: The arm (ur_rtde or the fake).
        logic: The per-period decision.
        config: Watchdog, speeds, reconnection.
        lock: Held while reading :class:`LatestCommand` (the node's callback lock).
        commands: Filled by the command subscription.
        state_pub: Publisher of :class:`RobotState` (``keys.robot_state``).
        sent_pub: Publisher of what was sent (``keys.joint_velocity_sent``).
        faults: The service's fault monitor: the arm is held while it reports ``blocked``, and
            ``command_lost`` is latched on it. None: no latched faults (tests of the loop alone).
        command_loss: When commands count as lost (needs ``faults``).
        hooks: The composed deployment's (:class:`PeriodHooks`); None: commands come over
            Zenoh alone.
    """

    def __init__(
        self,
        robot: RobotInterface,
        logic: BridgeLogic,
        config: LoopConfig,
        lock: threading.RLock,
        commands: LatestCommand,
        state_pub: TypedPublisher,
        sent_pub: TypedPublisher,
        faults: FaultMonitor | None = None,
        command_loss: CommandLossWatch | None = None,
        hooks: PeriodHooks | None = None,
    ) -> None:
        self.robot = robot
        self._hooks = hooks
        self.logic = logic
        self.config = config
        self._lock = lock
        self._commands = commands
        self._state_pub = state_pub
        self._sent_pub = sent_pub
        self._faults = faults
        self._command_loss = command_loss
        self._connected = True
        self._next_reconnect = 0.0
        self._watchdog_armed = False
        self._next_arm = 0.0
        self._last_state: RobotState | None = None
        self._last_reading: RobotReading | None = None
        self._refused_at = float("-inf")

    def run(self, stop: threading.Event) -> None:
        """The loop: one period per robot period (``initPeriod``/``waitPeriod``)."""
        while not stop.is_set():
            t_start = self.robot.initPeriod()
            self.period()
            self._stop_at_deadline(stop)
            self.robot.waitPeriod(t_start)

    def _stop_at_deadline(self, stop: threading.Event) -> None:
        """Stop the arm at the instant the newest command passes its age limit, when that falls
        before the next period: the once-a-period check alone would stop up to a period late.
        Sends nothing unless it stops (no state is published from here)."""
        reading = self._last_reading
        if not self.logic.moving or reading is None:
            return
        with self._lock:
            t_receive = self._commands.t_receive
        wait = t_receive + self.logic.config.stop_after - time.monotonic()
        if wait >= self.logic.config.period:
            return  # the next period's check comes first
        if wait > 0.0 and stop.wait(wait + _DEADLINE_MARGIN_S):
            return
        with self._lock:
            command, t_now = self._commands.command, self._commands.t_receive
        if t_now != t_receive:
            return  # a newer command arrived in time
        now = time.monotonic()
        decision = self._decide(reading, command, t_receive, now)
        for event in decision.events:
            log.warning("%s", event)
        self._send(decision, None, command, now)

    def period(self) -> Decision:
        """One period: reconnect or arm if due, read, decide, send, publish."""
        t_start = time.monotonic()
        if not self._connected and time.monotonic() >= self._next_reconnect:
            self._reconnect()
        reading = self._read()
        self._last_reading = reading
        now = time.monotonic()
        self._keep_watchdog(reading, now)
        state = None
        if reading is not None:
            state = reading.to_state(now, self._state_pub.seq, self.logic.config.period)
            if self._hooks is not None:
                self._hooks.on_state(state, now)
        # Read before the commands: a reset from here on (it forgets them) voids this period's
        # command_lost latch, which would otherwise stand again right after the reset.
        resets = self._faults.resets if self._faults is not None else 0
        with self._lock:
            command, t_receive = self._commands.command, self._commands.t_receive
        self._watch_commands(state is not None, command, t_receive, now, resets)
        decision = self._decide(reading, command, t_receive, now)
        for event in decision.events:
            level = logging.INFO if "can move again" in event else logging.WARNING
            log.log(level, "%s", event)
        self._send(decision, state, command, now)
        if state is not None:
            self._state_pub.put(state)
            self._last_state = state
            if self._faults is not None:
                self._faults.count_output()
        if self._hooks is not None:
            self._hooks.after_period(t_start, self.logic.config.period)
        return decision

    def _decide(
        self,
        reading: RobotReading | None,
        command: JointVelocityCommand | None,
        t_receive: float,
        now: float,
    ) -> Decision:
        """The logic's decision now (the state published now, if any, is stamped ``now``)."""
        fault = self._faults.blocked if self._faults is not None else None
        return self.logic.update(
            reading,
            now,
            command,
            t_receive,
            now,
            watchdog_armed=self._watchdog_armed,
            fault=fault,
        )

    # -- latched faults ----------------------------------------------------------------------

    def _watch_commands(
        self,
        publishing: bool,
        command: JointVelocityCommand | None,
        t_receive: float,
        now: float,
        resets: int,
    ) -> None:
        """Latch ``command_lost`` when the commands stop while the bridge publishes states
        (unless a reset came after ``resets`` was read)."""
        watch, faults = self._command_loss, self._faults
        if watch is None or faults is None:
            return
        if watch.update(publishing, command is not None, t_receive, now):
            detail = f"no joint-velocity command for {watch.age:.3f} s"
            faults.latch("command_lost", detail, since_reset=resets)
        faults.set_input_ages({"command": watch.age} if watch.age is not None else {})

    # -- reading and the connection ----------------------------------------------------------

    def _read(self) -> RobotReading | None:
        try:
            if not self.robot.isConnected():
                self._lost("isConnected() is False")
                return None
            if not self._connected:  # ur_rtde's receive thread may reconnect on its own
                log.warning("connected to the robot again; motion waits for fresh commands")
                self._connected = True
            r = self.robot
            return RobotReading(
                q=vec6(r.getActualQ(), "getActualQ"),
                qd=vec6(r.getActualQd(), "getActualQd"),
                tcp_pose=vec6(r.getActualTCPPose(), "getActualTCPPose"),
                tcp_force=vec6(r.getActualTCPForce(), "getActualTCPForce"),
                robot_mode=RobotMode(r.getRobotMode()),
                safety_mode=SafetyMode(r.getSafetyMode()),
                protective_stopped=r.isProtectiveStopped(),
                emergency_stopped=r.isEmergencyStopped(),
            )
        except RuntimeError as exc:
            self._lost(f"{type(exc).__name__}: {exc}")
        except ValueError as exc:  # an empty vector or an unknown mode code: no state
            log.warning("unreadable robot state, arm held: %s", exc)
        return None

    def _lost(self, why: str) -> None:
        if self._connected:
            log.error("connection to the robot lost (%s): stopping, reconnecting", why)
            self._connected = False
            self._watchdog_armed = False
            self._next_reconnect = time.monotonic() + self.config.reconnect_interval_s

    def _reconnect(self) -> None:
        """One reconnection attempt; :meth:`_read` notices when the link is back."""
        try:
            if not self.robot.isConnected() and not self.robot.reconnect():
                log.warning("reconnect failed")
        except RuntimeError as exc:
            log.warning("reconnect failed: %s", exc)
        self._next_reconnect = time.monotonic() + self.config.reconnect_interval_s
        self._next_arm = 0.0

    def _keep_watchdog(self, reading: RobotReading | None, now: float) -> None:
        """Arm the watchdog once the robot can move; again after any stop of the robot (a
        protective stop or a reconnection may have restarted the control program)."""
        if reading is None or why_not_movable(reading) is not None:
            self._watchdog_armed = False
            return
        if self._watchdog_armed or now < self._next_arm:
            return
        try:
            self._watchdog_armed = self.robot.setWatchdog(self.config.watchdog_hz)
        except RuntimeError as exc:
            log.warning("setWatchdog failed: %s", exc)
        if self._watchdog_armed:
            log.info("RTDE watchdog armed at %.1f Hz", self.config.watchdog_hz)
        else:
            self._next_arm = now + self.config.reconnect_interval_s

    # -- sending -----------------------------------------------------------------------------

    def _send(
        self,
        decision: Decision,
        state: RobotState | None,
        command: JointVelocityCommand | None,
        now: float,
    ) -> None:
        try:
            if decision.action == Action.SPEEDJ and command is not None:
                # ur_rtde would reconnect inside speedJ and send it: check first.
                if not self.robot.isConnected():
                    self._lost("isConnected() is False before speedJ")
                    return
                ok = self.robot.speedJ(list(decision.qd), self.config.acceleration, 0.0)
                if not ok and now - self._refused_at > 1.0:
                    self._refused_at = now
                    log.warning("speedJ refused by the robot")
                self._publish_sent(decision.qd, command.state_stamp, command.state_seq, now)
            elif decision.action == Action.STOP:
                log.warning("speedStop (%s)", decision.reason)
                self.robot.speedStop(self.config.stop_deceleration)
                answered = state or self._last_state
                if answered is not None:
                    self._publish_sent(decision.qd, answered.stamp, answered.seq, now)
            elif self._connected:
                self.robot.kickWatchdog()
        except RuntimeError as exc:
            self._lost(f"{type(exc).__name__}: {exc}")

    def _publish_sent(self, qd: Vec6, state_stamp: float, state_seq: int, now: float) -> None:
        self._sent_pub.put(
            JointVelocityCommand(
                stamp=now,
                seq=self._sent_pub.seq,
                qd=qd,
                state_stamp=state_stamp,
                state_seq=state_seq,
            )
        )


def stop_arm(robot: RobotInterface, stop_deceleration: float) -> bool:
    """``speedStop`` at exit; returns whether it was sent without an exception (logged)."""
    try:
        robot.speedStop(stop_deceleration)
    except Exception:
        log.exception("speedStop at exit failed")
        return False
    return True


def shut_down(robot: RobotInterface, stop_deceleration: float, stopped: bool = False) -> None:
    """Stop the arm (unless ``stopped``), end the control program and disconnect. Each step is
    tried whatever the previous one did: this runs on every exit, also after errors."""
    if not stopped:
        stop_arm(robot, stop_deceleration)
    try:
        if robot.isConnected():
            robot.stopScript()
    except Exception:
        log.exception("stopScript at exit failed")
    try:
        robot.disconnect()
    except Exception:
        log.exception("disconnect at exit failed")

"""The pose-sequence driver of experiment 1 and ``comanip calibrate``: it answers each robot state
with the joint velocity that follows a :class:`~comanip.pose_plan.PoseTrajectory`, and keeps the
raw readings of both sensors taken at rest on the dwells, and those taken while the arm moves.

:class:`PoseDriver` is the logic (no I/O): the plan starts from the configuration of the first
state it sees (so it serves the lockstep sim, a realtime sim and ur_bridge alike), after
:func:`~comanip.pose_plan.check_plan` has passed; a refused plan is never commanded. The plan's
clock is the states' own (stamp minus the first stamp). A reading is kept, with the rotation of its
sensor in the newest state, when that state is in the settled part of a dwell and measured at rest;
so a sensor whose stamps come from another clock (a Net F/T box) is classified correctly too. A
reading taken while the newest state moves (faster than the rest speed) is kept apart, without a
rotation: the rotation a moving reading needs is that of its own instant, which
:func:`rotations_at` interpolates afterwards from the states' joint positions (the sim's sensor
stamps are on the states' clock; a sensor on another clock needs them mapped first).
Commands are limited to the plan's joint speed and acceleration whatever the feedback asks.

With ``by_stamp`` (the lockstep sim, whose sensor stamps are on the states' clock) a reading is
instead paired afterwards, in :meth:`PoseDriver.settle`, with the newest state at or before its
own stamp: which state was newest when it arrived depends on which of two Zenoh callbacks ran
first, so pairing by arrival made two runs of one scenario calibrate differently.

:class:`~.pose_link.DriverLink` wires a driver to a Zenoh session.
"""

from __future__ import annotations

import bisect
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from comanip.keys import Sensor
from comanip.limits import limit_joint_velocity
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import JointVelocityCommand, RawWrench, RobotState
from comanip.model import RobotModel
from comanip.pose_plan import MotionLimits, PoseProblem, PoseTrajectory, WorkspaceLimits, check_plan

from .stacks import ExperimentError

#: Builds the waypoints (N, 6) [rad] from the configuration the arm starts in.
PlanFactory = Callable[[np.ndarray], np.ndarray]


class PlanRefusedError(ExperimentError):
    """The plan was refused before any motion, or the run was aborted.

    Attributes:
        problems: Why each pose or move was refused (empty if the run was aborted).
        aborted: Why the run stopped early, or None.
    """

    def __init__(self, problems: list[PoseProblem], aborted: str | None) -> None:
        lines = [f"  {p}" for p in problems]
        head = (
            f"refused before any motion, {len(problems)} problem(s):"
            if problems
            else f"aborted {aborted}"
        )
        super().__init__("\n".join([head, *lines]))
        self.problems, self.aborted = problems, aborted


@dataclass
class SensorReadings:
    """One sensor's readings kept on the dwells."""

    rotations: list[np.ndarray] = field(default_factory=list)  # R_world_sensor, (3, 3) each
    raw: list[np.ndarray] = field(default_factory=list)  # (6,) raw, sensor frame [N, N·m]
    stamps: list[float] = field(default_factory=list)  # the readings' own stamps [s]
    pose_index: list[int] = field(default_factory=list)  # the waypoint dwelt on


@dataclass
class PoseReadings:
    """Both sensors' dwell readings; ``rotations``, ``raw``… are sensor II's (experiment 1).

    ``moving`` holds the readings taken while the arm moves (``pose_index``: the waypoint the
    move goes to; ``rotations`` empty until :func:`rotations_at` fills them), ``state_stamps`` and
    ``state_q`` every state answered, in order.
    """

    sensors: dict[Sensor, SensorReadings] = field(
        default_factory=lambda: {s: SensorReadings() for s in Sensor}
    )
    filtered: list[np.ndarray] = field(default_factory=list)  # sensor_io's output on dwells
    moving: dict[Sensor, SensorReadings] = field(
        default_factory=lambda: {s: SensorReadings() for s in Sensor}
    )
    state_stamps: list[float] = field(default_factory=list)  # [s]
    state_q: list[np.ndarray] = field(default_factory=list)  # (6,) [rad]

    @property
    def tool(self) -> SensorReadings:
        return self.sensors[Sensor.TOOL]

    def locate_moving(self, robot: RobotModel, sensor: Sensor = Sensor.TOOL) -> SensorReadings:
        """``moving[sensor]`` with the rotation of each reading's instant (:func:`rotations_at`);
        a reading outside the states' span is dropped. Replaces and returns it."""
        moving = self.moving[sensor]
        rotations, kept = rotations_at(
            robot, moving.stamps, self.state_stamps, self.state_q, sensor
        )
        located = SensorReadings(
            rotations=rotations,
            raw=[moving.raw[k] for k in kept],
            stamps=[moving.stamps[k] for k in kept],
            pose_index=[moving.pose_index[k] for k in kept],
        )
        self.moving[sensor] = located
        return located

    @property
    def handle(self) -> SensorReadings:
        return self.sensors[Sensor.HANDLE]

    @property
    def rotations(self) -> list[np.ndarray]:
        return self.tool.rotations

    @property
    def raw(self) -> list[np.ndarray]:
        return self.tool.raw

    @property
    def stamps(self) -> list[float]:
        return self.tool.stamps

    @property
    def pose_index(self) -> list[int]:
        return self.tool.pose_index


class PoseDriver:
    """Follows a pose plan from the first robot state on; thread-safe.

    Args:
        robot: Kinematics of the arm and end structure (used under the driver's lock only).
        plan: The waypoints, from the start configuration.
        motion: Speeds, dwell, feedback.
        workspace: Checked before the first command; None: no check (experiment 1's own poses).
        labels: A name per waypoint for the refusal messages (default ``pose k``).

    Attributes:
        finished: Set when the plan is done, refused or aborted.
        problems: Why the plan was refused (then nothing was commanded).
        aborted: Why the run stopped early (robot not movable, tracking lost), or None.
        trajectory: The plan, once the first state has arrived.
        readings: What was kept.
        commands_sent: How many commands :meth:`on_state` returned.
    """

    def __init__(
        self,
        robot: RobotModel,
        plan: PlanFactory,
        motion: MotionLimits,
        workspace: WorkspaceLimits | None = None,
        labels: list[str] | None = None,
        by_stamp: bool = False,
    ) -> None:
        self.robot, self.plan, self.motion, self.workspace = robot, plan, motion, workspace
        self.labels = labels
        self.by_stamp = by_stamp
        self.finished = threading.Event()
        self.problems: list[PoseProblem] = []
        self.aborted: str | None = None
        self.trajectory: PoseTrajectory | None = None
        self.readings = PoseReadings()
        self.commands_sent = 0
        self._lock = threading.Lock()
        self._t0 = 0.0
        self._last: JointVelocityCommand | None = None
        self._rotations: dict[Sensor, np.ndarray] | None = None
        self._dwell: int | None = None
        self._move: int | None = None  # the waypoint moved to while the newest state moves
        self._t = 0.0  # the newest state's time into the plan [s]
        # by_stamp: every answered state's (stamp, rotations, dwell, move), and every reading.
        self._state_log: list[tuple[float, dict[Sensor, np.ndarray], int | None, int | None]] = []
        self._raw_log: list[RawWrench] = []

    def progress(self) -> tuple[float, float] | None:
        """How far the plan is: its time done and its duration [s]; None before it starts."""
        trajectory = self.trajectory
        if trajectory is None:
            return None
        return min(self._t, trajectory.duration), trajectory.duration

    def dwell_at(self, stamp: float) -> int | None:
        """The waypoint dwelt on (settled) at the state stamp ``stamp`` [s], or None."""
        if self.trajectory is None:
            return None
        return self.trajectory.reference(stamp - self._t0).dwell

    def on_state(self, state: RobotState) -> JointVelocityCommand | None:
        """The command answering ``state``; None once finished (nothing more to send)."""
        with self._lock:
            if self.finished.is_set():
                return None
            if self._last is not None and state.stamp == self._last.state_stamp:
                return self._last  # a lockstep resend of the state answered already
            q = np.asarray(state.q)
            if self.trajectory is None:
                self.trajectory = self._start(q, np.asarray(state.qd), state.stamp)
                if self.trajectory is None:
                    return None
            t = state.stamp - self._t0
            self._t = t
            ref = self.trajectory.reference(t)
            error = float(np.max(np.abs(ref.q - q)))
            if not state.can_move:
                modes = f"robot mode {RobotMode(state.robot_mode).name}, safety mode "
                modes += SafetyMode(state.safety_mode).name
                return self._abort(state, f"the robot does not accept motion ({modes})")
            if error > self.motion.max_tracking_error:
                return self._abort(state, f"the arm is {error:.3f} rad off the plan")
            kin = self.robot.forward(q)
            self._rotations = {
                Sensor.HANDLE: kin.T_world_S1[:3, :3].copy(),
                Sensor.TOOL: kin.T_world_S2[:3, :3].copy(),
            }
            at_rest = float(np.max(np.abs(state.qd))) <= self.motion.rest_speed
            self._dwell = ref.dwell if at_rest else None
            self._move = None if at_rest else self.trajectory.segment(t)
            if self.by_stamp:
                self._state_log.append((state.stamp, self._rotations, self._dwell, self._move))
            self.readings.state_stamps.append(state.stamp)
            self.readings.state_q.append(q.copy())
            desired = ref.qd + self.motion.tracking_gain * (ref.q - q)
            if t >= self.trajectory.duration:
                desired = np.zeros(6)
                self.finished.set()
            previous = np.zeros(6) if self._last is None else np.asarray(self._last.qd)
            qd = limit_joint_velocity(
                desired,
                previous,
                state.period,
                self.motion.max_joint_speed,
                self.motion.max_joint_accel,
            )
            return self._command(state.stamp, state.seq, qd)

    def on_raw(self, raw: RawWrench) -> None:
        """Keep ``raw`` if the newest state is at rest on a dwell, or apart if it moves (with
        ``by_stamp``: log it for :meth:`settle`)."""
        with self._lock:
            if self._rotations is None:
                return
            if self.by_stamp:
                self._raw_log.append(raw)
                return
            self._keep(raw, self._rotations, self._dwell, self._move)

    def settle(self) -> PoseReadings:
        """With ``by_stamp``: pair every logged reading with the newest answered state at or
        before its stamp, in the order of the stamps, into :attr:`readings` (rebuilt; call it once
        the run is over, before :meth:`PoseReadings.locate_moving`). Readings before the first
        state or from the last state's stamp on are dropped (whether those arrived before the
        run ended is a race). Without ``by_stamp`` the readings are already kept: a no-op.
        Returns :attr:`readings`."""
        with self._lock:
            if not self.by_stamp:
                return self.readings
            self.readings.sensors = {s: SensorReadings() for s in Sensor}
            self.readings.moving = {s: SensorReadings() for s in Sensor}
            if not self._state_log:
                return self.readings
            stamps = [entry[0] for entry in self._state_log]
            last = stamps[-1]
            for raw in sorted(self._raw_log, key=lambda r: (r.stamp, r.sensor, r.seq)):
                i = bisect.bisect_right(stamps, raw.stamp) - 1
                if i < 0 or raw.stamp >= last:
                    continue
                _, rotations, dwell, move = self._state_log[i]
                self._keep(raw, rotations, dwell, move)
            return self.readings

    def _keep(
        self,
        raw: RawWrench,
        rotations: dict[Sensor, np.ndarray],
        dwell: int | None,
        move: int | None,
    ) -> None:
        sensor = Sensor(raw.sensor)
        if dwell is not None:
            kept = self.readings.sensors[sensor]
            kept.rotations.append(rotations[sensor])
            kept.raw.append(np.asarray(raw.wrench))
            kept.stamps.append(raw.stamp)
            kept.pose_index.append(dwell)
        elif move is not None:
            moving = self.readings.moving[sensor]
            moving.raw.append(np.asarray(raw.wrench))
            moving.stamps.append(raw.stamp)
            moving.pose_index.append(move)

    def halt(self, why: str) -> None:
        """Stop answering states (the run is aborted with ``why``), from any thread."""
        with self._lock:
            if not self.finished.is_set():
                self.aborted = why
                self.finished.set()

    def stop_command(self) -> JointVelocityCommand | None:
        """A zero command answering the newest state answered, or None if none was."""
        with self._lock:
            if self._last is None:
                return None
            last = self._last
            return self._command(last.state_stamp, last.state_seq, np.zeros(6))

    def _start(self, q: np.ndarray, qd: np.ndarray, stamp: float) -> PoseTrajectory | None:
        waypoints = np.asarray(self.plan(q), dtype=float)
        if self.workspace is not None:
            self.problems = check_plan(self.robot, q, waypoints, self.workspace, self.labels)
            speed = float(np.max(np.abs(qd)))
            if speed > self.motion.rest_speed:
                reason = f"the arm is moving ({speed:.3f} rad/s): something else commands it"
                self.problems.insert(0, PoseProblem("start", reason))
        if self.problems:
            self.finished.set()
            return None
        self._t0 = stamp
        return PoseTrajectory(q, waypoints, self.motion)

    def _abort(self, state: RobotState, why: str) -> JointVelocityCommand:
        self.aborted = f"at t = {state.stamp - self._t0:.2f} s: {why}"
        self.finished.set()
        self._dwell = self._move = None
        return self._command(state.stamp, state.seq, np.zeros(6))

    def _command(self, stamp: float, seq: int, qd: np.ndarray) -> JointVelocityCommand:
        command = JointVelocityCommand(
            stamp=stamp,
            seq=self.commands_sent,
            qd=tuple(float(v) for v in qd),
            state_stamp=stamp,
            state_seq=seq,
        )
        self.commands_sent += 1
        self._last = command
        return command


def rotations_at(
    robot: RobotModel,
    stamps: Sequence[float],
    state_stamps: Sequence[float],
    state_q: Sequence[np.ndarray],
    sensor: Sensor,
) -> tuple[list[np.ndarray], list[int]]:
    """R_world_sensor at each of ``stamps`` from the joint positions of the states.

    q is interpolated linearly between the two states around each stamp (the states are a robot
    period apart; the error is below a·T²/8, 1.6e-5 rad at 2 rad/s² and 125 Hz).

    Args:
        robot: Kinematics of the arm and end structure.
        stamps: The readings' stamps [s], on the states' clock.
        state_stamps: The states' stamps [s], increasing.
        state_q: Their joint positions [rad], (6,) each.
        sensor: Whose frame.

    Returns:
        The rotations (3, 3), and the indices into ``stamps`` they belong to: a stamp outside
        the states' span has none.
    """
    times = np.asarray(state_stamps, dtype=float)
    q = np.asarray(state_q, dtype=float).reshape(-1, 6)
    rotations: list[np.ndarray] = []
    kept: list[int] = []
    if times.size < 2:
        return rotations, kept
    for k, stamp in enumerate(stamps):
        if not times[0] <= stamp <= times[-1]:
            continue
        q_at = np.array([np.interp(stamp, times, q[:, j]) for j in range(6)])
        kin = robot.forward(q_at)
        T = kin.T_world_S2 if sensor == Sensor.TOOL else kin.T_world_S1
        rotations.append(T[:3, :3].copy())
        kept.append(k)
    return rotations, kept

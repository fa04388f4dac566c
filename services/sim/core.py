"""SimCore: the MuJoCo sim as a pure stepping object, one robot tick per call (no I/O).

The Zenoh adapter of the sim calls :meth:`SimCore.step_tick` with the newest joint velocity
command and publishes what it returns: the robot state, every raw F/T sample of the tick and the
ground truth.

Actuation is that of a UR under ``speedJ`` (:mod:`.speedj`: the command, clamped to the URDF
speed limits, acts after a delay through a lag at the acceleration limit); the joint servos
(:mod:`.world`) track the reference (q_ref, v) with a critically damped PD; the arm links are
gravity compensated, the end structure is not. The joints are not set kinematically: the F/T
sensors see only the real inertial forces of the motion.

One physics step, with the MuJoCo pipeline split so that the inputs of a step see that step's
state (the sequence is exactly ``mj_step``'s, reordered):

    integrate (mj_implicit) → positions, velocities → set q_ref, v and the hand force from the
    new state → actuation, acceleration, constraints and, on a sample step, the F/T sensors.

So after every step the model is fully evaluated at the current time, and a sample stamped t is
the wrench at time t exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray, as_vector
from comanip.errors import ComanipError, ParameterError
from comanip.keys import Sensor
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import RawWrench, RobotState
from comanip.scenario import Scenario
from comanip.ur5 import NUM_JOINTS
from comanip.wire_schema import built

from .operator import Operator
from .sensors import MUJOCO_TO_READING, SensorSimulator, make_sensors, sample_plan
from .speedj import SpeedjServo, clamp_speed
from .start import misaligned_start, place
from .surface import remove, stick_slip
from .truth import SimTruth, TickContact, sim_truth
from .world import World, build_world

#: Joint acceleration limit of speedJ, [rad/s²] (design default: ≤ 2 rad/s²).
DEFAULT_ACCEL_LIMIT = 2.0
#: Simulated time spent settling the arm and the spring before sim time 0, [s]: ≫ the servo's
#: and the spring's time constants (3 ms and 14 ms).
DEFAULT_SETTLE_S = 0.5
#: The hand's target for the grip: position [m] and velocity [m/s], world, as six floats.
GripTarget = tuple[float, float, float, float, float, float]


class SimulationError(ComanipError):
    """The physics diverged: the MuJoCo state is no longer finite."""


@dataclass(frozen=True)
class TickOutput:
    """What the sim publishes after one robot tick.

    Attributes:
        state: The robot state at the end of the tick.
        raw: Every F/T sample of the tick, both sensors, in time order (handle before tool at
            the same instant), stamped with the sim time of the sample.
        truth: Ground truth at the end of the tick.
    """

    state: RobotState
    raw: tuple[RawWrench, ...]
    truth: SimTruth


class SimCore:
    """The UR5, the end structure, the surface and the person, stepped one robot tick a call.

    Attributes:
        scenario: The run.
        world: The MuJoCo model and its indices.
        data: The MuJoCo state (read it, do not step it behind SimCore's back).
        q_start: Joint angles at sim time 0 (q0 plus the misalignment), [rad], shape (6,).
        period: Robot control period 1 / robot_rate_hz, [s].
        steps_per_tick: Physics steps in one period.
        accel_limit: speedJ joint acceleration limit, [rad/s²].
        sensors: The handle (S1) and tool (S2) sensor simulators.
        operator: The simulated person.
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        accel_limit: float = DEFAULT_ACCEL_LIMIT,
        settle_s: float = DEFAULT_SETTLE_S,
        clock_start_s: float = 0.0,
    ) -> None:
        """Build the world, place the arm at q0 plus the misalignment, settle, reset time to 0.

        Args:
            scenario: The run.
            accel_limit: speedJ acceleration limit, [rad/s²], > 0.
            settle_s: Settling time before sim time 0, [s], >= 0.
            clock_start_s: The world's clock at sim time 0, [s]: the sensors' drift goes on
                from there (a run that follows a calibration: where the calibration ended).

        Raises:
            ParameterError: On a non-positive acceleration limit, a negative settling time, or a
                misalignment that cannot be reached.
            ModelError: If the world cannot be built.
            SimulationError: If the settling diverges.
        """
        if not (math.isfinite(accel_limit) and accel_limit > 0.0):
            raise ParameterError(f"accel_limit: must be finite and > 0 rad/s², got {accel_limit}")
        if not (math.isfinite(settle_s) and settle_s >= 0.0):
            raise ParameterError(f"settle_s: must be finite and >= 0 s, got {settle_s}")
        self.scenario = scenario
        self.world: World = build_world(scenario)
        self.q_start = misaligned_start(self.world, scenario.q0, scenario.misalignment_deg)
        self.accel_limit = accel_limit
        self.period = 1.0 / scenario.robot_rate_hz
        self.steps_per_tick = round(self.period / scenario.physics_dt)
        model = self.world.model
        self.data = mujoco.MjData(model)
        self._dt = scenario.physics_dt
        self._step = 0
        self._tick = 0
        self._command = np.zeros(NUM_JOINTS)
        self._servo = SpeedjServo(self.q_start, scenario.arm, scenario.physics_dt, accel_limit)
        self._mu_kinetic = scenario.surface.friction
        self._mu_static = scenario.surface.mu_static
        self._mu = (self._mu_static, self._mu_kinetic)
        self._qd_max = self.world.qd_max.tolist()
        self._hand_force = (0.0, 0.0, 0.0)
        self._velocity = np.zeros(6)
        self._cache_views()
        self._grip_target: GripTarget | None = None
        self._tick_contact = TickContact()
        # One stream each: the handle sensor, the tool sensor, the person. Spawning a third
        # child leaves the first two (the sensors' noise) as they were with two.
        streams = np.random.SeedSequence(scenario.seed).spawn(3)
        self.sensors = make_sensors(scenario, self.world.tool, self._dt, streams, clock_start_s)
        self._sample_plan = sample_plan(self.sensors)
        self._place()
        settle_steps = round(settle_s / self._dt)
        self._run(self._servo.hold_rows(settle_steps), hand=None, sample=False)
        self._step = 0
        self.data.time = 0.0
        self.operator = Operator(
            scenario.operator,
            tip_start=self.data.site_xpos[self.world.site_tip].copy(),
            grip_start=self.data.site_xpos[self.world.site_grip].copy(),
            dt=self._dt,
            seed=streams[2],
        )
        self._watch_tip = self.operator.watches_tip
        # The model is evaluated at t = 0 with the hand (at rest on its target: only the tremor
        # pulls) and the sensors, so the first samples are those of sim time 0.
        if self.operator.active:
            self._grip_target = self.operator.hand_target_floats(0.0)
        self._evaluate(self._grip_target, sensors=True)
        raw = [self._sample(sensor) for sensor in self.sensors]
        self._initial = TickOutput(self._state(), tuple(raw), self.truth())

    # -- stepping -------------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Sim time, [s] (physics steps since time 0 times dt)."""
        return self._step * self._dt

    @property
    def tick(self) -> int:
        """Robot ticks since time 0."""
        return self._tick

    @property
    def q_ref(self) -> FloatArray:
        """The servo reference position (integral of the speedJ velocity), [rad], shape (6,)."""
        return self._servo.q_ref.copy()

    @property
    def command(self) -> FloatArray:
        """The last command as executed (after the speed clamp), [rad/s], shape (6,)."""
        return self._command.copy()

    @property
    def v_ref(self) -> FloatArray:
        """The speedJ reference velocity, [rad/s], shape (6,)."""
        return self._servo.v_ref.copy()

    def initial_output(self) -> TickOutput:
        """The tick-0 output at sim time 0, before any command (the same object every call)."""
        return self._initial

    def step_tick(self, qd_cmd: npt.ArrayLike) -> TickOutput:
        """Apply a joint velocity command for one robot period, like ``speedJ``.

        Args:
            qd_cmd: Commanded joint velocities, [rad/s], shape (6,); scaled down as a whole to
                the URDF speed limits. Zeros stop the arm at the acceleration limit.

        Returns:
            The state at the end of the period, the samples within it (stamps in
            (t_start, t_end]) and the truth at its end.

        Raises:
            ShapeError: If qd_cmd is not 6 finite numbers.
            SimulationError: If the physics diverges.
        """
        command = clamp_speed(as_vector(qd_cmd, NUM_JOINTS, "qd_cmd"), self._qd_max)
        self._command = command
        self._maybe_remove_surface()
        self._update_friction()
        self._servo.command(self._step, command)
        rows = self._servo.rows(self._step, self.steps_per_tick)
        self._tick_contact.reset()
        raw = self._run(rows, hand=self.operator, sample=True)
        self._tick += 1
        self._check_finite()
        return TickOutput(self._state(), tuple(raw), self.truth())

    def stop(self) -> TickOutput:
        """One tick of a zero command: decelerate at the acceleration limit (``speedStop``)."""
        return self.step_tick(np.zeros(NUM_JOINTS))

    def _update_friction(self) -> None:
        """Stick-slip (:func:`.surface.stick_slip`): μ_s while the tip rests on the surface."""
        if self._mu_static != self._mu_kinetic:
            stick_slip(self.world, self.data, self._velocity, self._friction, self._mu)

    def _run(
        self, rows: FloatArray | list[list[float]], hand: Operator | None, sample: bool
    ) -> list[RawWrench]:
        """Advance len(rows) physics steps with these servo inputs; returns the samples.

        The per-step loop is kept to MuJoCo calls and float arithmetic.
        """
        model, data = self.world.model, self.data
        first = self._step + 1
        pull = hand if hand is not None and hand.active else None
        plan, cycle = self._sample_plan, len(self._sample_plan)
        raw: list[RawWrench] = []
        implicit, position, velocity, rest = (
            mujoco.mj_implicit,
            mujoco.mj_fwdPosition,
            mujoco.mj_fwdVelocity,
            mujoco.mj_forwardSkip,
        )
        after_velocity = mujoco.mjtStage.mjSTAGE_VEL
        ctrl, dt = data.ctrl, self._dt
        tick_contact = self._tick_contact if sample else None
        for j, row in enumerate(rows):
            implicit(model, data)
            step = first + j
            self._step = step
            ctrl[:] = row
            position(model, data)
            velocity(model, data)
            if pull is not None:
                self._grip_target = pull.hand_target_floats(step * dt)
                self._apply_hand(self._grip_target)
            due = plan[step % cycle] if sample else ()
            rest(model, data, after_velocity, 0 if due else 1)
            for sensor in due:
                raw.append(self._sample(sensor))
            if tick_contact is not None:  # the tick's truth: every step's contact, not its last
                tick_contact.add(self.world, data)
        return raw

    def _evaluate(self, target: GripTarget | None, sensors: bool) -> None:
        """Evaluate the model at the current state, with the hand pulling the grip toward
        ``target`` (position and velocity, 6 floats; None: no hand) and, if asked, the F/T
        sensors."""
        model, data = self.world.model, self.data
        mujoco.mj_fwdPosition(model, data)
        mujoco.mj_fwdVelocity(model, data)
        if target is not None:
            self._apply_hand(target)
        mujoco.mj_forwardSkip(model, data, mujoco.mjtStage.mjSTAGE_VEL, 0 if sensors else 1)

    def _apply_hand(self, target: GripTarget) -> None:
        """The hand force of :meth:`.Operator.force_floats` (the watched point, the tip or the
        grip, pulled toward ``target``) at the grip, as a force and a torque about the handle's
        centre of mass (where xfrc_applied acts).

        Plain float arithmetic: this runs every physics step, and numpy's per-call overhead on
        3-vectors would cost more than the physics."""
        world, data = self.world, self.data
        velocity = self._velocity
        watched = world.site_tip if self._watch_tip else world.site_grip
        mujoco.mj_objectVelocity(world.model, data, mujoco.mjtObj.mjOBJ_SITE, watched, velocity, 0)
        wx, wy, wz = (self._tip_xpos if self._watch_tip else self._grip_xpos).tolist()
        _, _, _, vx, vy, vz = velocity.tolist()  # [ω; v] in world axes
        fx, fy, fz = self.operator.force_floats(
            self._step * self._dt, target, (wx, wy, wz, vx, vy, vz)
        )
        gx, gy, gz = self._grip_xpos.tolist()
        cx, cy, cz = self._handle_xipos.tolist()
        lx, ly, lz = gx - cx, gy - cy, gz - cz
        self._handle_xfrc[:] = (
            fx,
            fy,
            fz,
            ly * fz - lz * fy,
            lz * fx - lx * fz,
            lx * fy - ly * fx,
        )
        self._hand_force = (fx, fy, fz)

    def _sample(self, sensor: SensorSimulator) -> RawWrench:
        force, torque = self._wrench_views[sensor.sensor]
        return sensor.sample_views(force, torque, MUJOCO_TO_READING, self._step)

    def _place(self) -> None:
        """Arm at q_start at rest, the spring at its static compression (:func:`.start.place`)."""
        place(self.world, self.data, self.q_start, self._servo.hold_rows(1)[0])
        self._evaluate(None, sensors=False)

    def _check_finite(self) -> None:
        # A sum is non-finite if any term is (inf − inf is NaN): one reduction per array. (The
        # split pipeline skips mj_step's own checks, which would silently reset the state.)
        if not math.isfinite(sum(self._qpos.tolist()) + sum(self._qvel.tolist())):
            raise SimulationError(f"the physics diverged at sim time {self.time:.4f} s")

    def _cache_views(self) -> None:
        """Numpy views of the MjData (and MjModel) rows read every step or tick. Their arrays
        never move, and each attribute access of the bindings builds a new array (~1 µs)."""
        world, data = self.world, self.data
        adr = world.sensor_adr
        sensordata = data.sensordata
        self._wrench_views = {
            Sensor.HANDLE: (sensordata[adr[0] : adr[0] + 3], sensordata[adr[1] : adr[1] + 3]),
            Sensor.TOOL: (sensordata[adr[2] : adr[2] + 3], sensordata[adr[3] : adr[3] + 3]),
        }
        self._grip_xpos = data.site_xpos[world.site_grip]
        self._tip_xpos = data.site_xpos[world.site_tip]
        self._S1_xpos = data.site_xpos[world.site_S1]
        self._S2_xpos = data.site_xpos[world.site_S2]
        self._S2_xmat = data.site_xmat[world.site_S2]
        self._handle_xipos = data.xipos[world.body_handle]
        self._handle_xfrc = data.xfrc_applied[world.body_handle]
        self._arm_qpos, self._arm_qvel = data.qpos[:NUM_JOINTS], data.qvel[:NUM_JOINTS]
        self._qpos, self._qvel, self._friction = data.qpos, data.qvel, world.model.geom_friction
        self._contiguous_arm = bool(
            np.array_equal(world.arm_qpos, np.arange(NUM_JOINTS))
            and np.array_equal(world.arm_dof, np.arange(NUM_JOINTS))
        )

    # -- outputs --------------------------------------------------------------------------------

    def _state(self) -> RobotState:
        world, data = self.world, self.data
        if self._contiguous_arm:
            q, qd = self._arm_qpos.tolist(), self._arm_qvel.tolist()
        else:
            q, qd = data.qpos[world.arm_qpos].tolist(), data.qvel[world.arm_dof].tolist()
        # Built without a second check: finite floats (the tick ends with _check_finite) and
        # the sim's own clock and counters (tests/test_sim_kernel.py holds it to RobotState(...)).
        return built(
            RobotState,
            stamp=self.time,
            seq=self._tick,
            q=tuple(q),
            qd=tuple(qd),
            robot_mode=RobotMode.RUNNING,
            safety_mode=SafetyMode.NORMAL,
            period=self.period,
        )

    def _maybe_remove_surface(self) -> None:
        """At ``surface.remove_at_s`` the surface stops colliding (:func:`.surface.remove`)."""
        remove_at = self.scenario.surface.remove_at_s
        if remove_at is not None and self.time >= remove_at:
            remove(self.world)

    def truth(self) -> SimTruth:
        """Ground truth at the current sim time (:func:`.truth.sim_truth`).

        After a tick, the contact force is its mean over the tick's physics steps and the tip
        touches if it touched in any of them (:func:`.truth.sim_truth`, ``tick_contact``).
        """
        target = self._grip_target
        return sim_truth(
            self.world,
            self.data,
            tick_contact=self._tick_contact.mean(),
            stamp=self.time,
            seq=self._tick,
            tip=self._tip_xpos.tolist(),
            R_world_S2=self._S2_xmat.tolist(),
            grip=self._grip_xpos.tolist(),
            S1=self._S1_xpos.tolist(),
            watched_target=None if target is None else list(target[:3]),
            watch_tip=self._watch_tip,
            grip_offset=None if target is None else self.operator.grip_offset_world.tolist(),
            hand_force=self._hand_force,
            q_ref=self._servo.q_ref.tolist(),
        )

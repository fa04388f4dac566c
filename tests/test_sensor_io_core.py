"""sensor_io's logic: compensation, world frame, the normal, saturation, matching by state."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from comanip.services.sensor_io.config import SensorIOConfig
from comanip.services.sensor_io.core import SensorIOLogic, load_params

from comanip.compensation import gravity_wrench
from comanip.keys import Sensor
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import RawWrench, RobotState
from comanip.model import RobotModel
from comanip.tool import ToolDescription
from comanip.tool_params import ToolParams
from comanip.ur5 import Q_HOME

TOOL = ToolParams(
    G=3.9,
    r=np.array([0.0, 0.001, 0.07]),
    f0=np.array([0.8, -0.5, 1.2]),
    tau0=np.array([0.02, -0.01, 0.01]),
)
HANDLE = ToolParams.offsets_only(np.array([-0.6, 0.4, -0.9]), np.array([0.0, 0.02, 0.0]))


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


def state(
    stamp: float, seq: int, q: np.ndarray | None = None, qd: np.ndarray | None = None
) -> RobotState:
    """A running arm's state, at home and at rest unless q and qd are given."""
    return RobotState(
        stamp=stamp,
        seq=seq,
        q=tuple(Q_HOME if q is None else q),
        qd=(0.0,) * 6 if qd is None else tuple(qd),
        robot_mode=RobotMode.RUNNING,
        safety_mode=SafetyMode.NORMAL,
        period=0.008,
    )


def raw(
    sensor: Sensor, stamp: float, seq: int, wrench: np.ndarray, saturated: bool = False
) -> RawWrench:
    return RawWrench(
        stamp=stamp, seq=seq, sensor=sensor.value, wrench=tuple(wrench), saturated=saturated
    )


def run(
    robot: RobotModel,
    contact_world: np.ndarray,
    seconds: float = 3.0,
    config: SensorIOConfig | None = None,
) -> tuple[SensorIOLogic, list]:
    logic = SensorIOLogic(
        config or SensorIOConfig(), {Sensor.TOOL: TOOL, Sensor.HANDLE: HANDLE}, robot
    )
    kin = robot.forward(np.array(Q_HOME))
    R2, R1 = kin.T_world_S2[:3, :3], kin.T_world_S1[:3, :3]
    contact_sensor = np.concatenate([R2.T @ contact_world[:3], R2.T @ contact_world[3:]])
    tool_raw = gravity_wrench(R2, TOOL) + TOOL.offset_wrench + contact_sensor
    handle_raw = gravity_wrench(R1, HANDLE) + HANDLE.offset_wrench
    out: list = []
    for k in range(int(seconds * 200)):
        t = k / 200.0
        logic.update(raw(Sensor.TOOL, t, k, tool_raw), t)
        logic.update(raw(Sensor.HANDLE, t, k, handle_raw), t)
        if k % 2 == 0:
            out = logic.update(state(t, k // 2), t)
    return logic, out


def test_compensated_wrench_is_the_contact_wrench_in_both_frames(robot: RobotModel) -> None:
    contact = np.array([0.3, -0.2, 6.0, 0.01, 0.02, 0.0])
    _, out = run(robot, contact)
    tool = next(w for w in out if w.sensor == Sensor.TOOL)
    handle = next(w for w in out if w.sensor == Sensor.HANDLE)
    np.testing.assert_allclose(tool.wrench_world, contact, atol=1e-9)
    np.testing.assert_allclose(tool.wrench_world_rate, 0.0, atol=1e-6)
    np.testing.assert_allclose(handle.wrench_world, 0.0, atol=1e-9)
    assert tool.in_contact and not handle.in_contact
    np.testing.assert_allclose(tool.normal, contact[:3] / np.linalg.norm(contact[:3]), atol=1e-9)
    R2 = robot.forward(np.array(Q_HOME)).T_world_S2[:3, :3]
    np.testing.assert_allclose(tool.wrench_sensor[:3], R2.T @ contact[:3], atol=1e-9)


def test_no_contact_no_normal(robot: RobotModel) -> None:
    _, out = run(robot, np.zeros(6))
    tool = next(w for w in out if w.sensor == Sensor.TOOL)
    assert not tool.in_contact and tool.normal is None
    np.testing.assert_allclose(tool.wrench_world, 0.0, atol=1e-9)


def test_normal_averages_a_chattering_friction_force(robot: RobotModel) -> None:
    """Friction flipping ±0.6 N as a 10 Hz square wave tilts the force ±5.7°; the normal's 1 Hz
    filter averages it out to under 0.1°, while the 5 Hz force filter alone leaves over 0.5°."""
    logic = SensorIOLogic(SensorIOConfig(), {Sensor.TOOL: TOOL, Sensor.HANDLE: HANDLE}, robot)
    kin = robot.forward(np.array(Q_HOME))
    R2 = kin.T_world_S2[:3, :3]
    worst_normal, worst_fast = 0.0, 0.0
    for k in range(1000):
        t = k / 200.0
        friction = 0.6 if (k // 10) % 2 else -0.6
        contact = np.array([friction, 0.0, 6.0])
        reading = gravity_wrench(R2, TOOL) + TOOL.offset_wrench
        reading[:3] += R2.T @ contact
        logic.update(raw(Sensor.TOOL, t, k, reading), t)
        out = logic.update(state(t, k), t)
        if k > 600:
            tool = next(w for w in out if w.sensor == Sensor.TOOL)
            worst_normal = max(worst_normal, float(np.degrees(np.arccos(tool.normal[2]))))
            f = np.asarray(tool.wrench_world[:3])
            worst_fast = max(worst_fast, float(np.degrees(np.arccos(f[2] / np.linalg.norm(f)))))
    assert worst_normal < 0.1
    assert worst_fast > 0.5


def test_saturation_latches_and_is_not_filtered(robot: RobotModel) -> None:
    logic, _ = run(robot, np.array([0.0, 0.0, 6.0, 0.0, 0.0, 0.0]), seconds=0.5)
    before = logic.channels[Sensor.TOOL].value.copy()
    logic.update(raw(Sensor.TOOL, 1.0, 999, np.array([0.0, 0.0, 190.0, 0, 0, 0])), 1.0)
    out = logic.update(state(1.0, 999), 1.0)
    tool = next(w for w in out if w.sensor == Sensor.TOOL)
    assert tool.saturated  # 190 N > 90 % of the 200 N range
    np.testing.assert_array_equal(logic.channels[Sensor.TOOL].value, before)


def test_load_params_rejects_unknown_sensors() -> None:
    with pytest.raises(KeyError):
        load_params({"wrist": TOOL.to_dict()})
    params = load_params({"tool": TOOL.to_dict()})
    assert params[Sensor.HANDLE].G == 0.0
    assert params[Sensor.TOOL] == TOOL


def test_realtime_a_silent_sensor_is_left_out_until_it_reads_again(robot: RobotModel) -> None:
    """A device that stops streaming must not be answered with its last value under a fresh
    state stamp: past 3 robot periods (8 ms each here; longer than 3 sample periods at 200 Hz)
    its wrench is not published, so the controller, missing an input, holds still."""
    logic = SensorIOLogic(
        SensorIOConfig(clock="realtime"), {Sensor.TOOL: TOOL, Sensor.HANDLE: HANDLE}, robot
    )
    zero = np.zeros(6)
    now = 100.0
    for k in range(10):  # both sensors at 125 Hz with the states
        now += 0.008
        logic.update(raw(Sensor.HANDLE, now, k, zero), now)
        logic.update(raw(Sensor.TOOL, now, k, zero), now)
        out = logic.update(state(now, k), now)
        assert {w.sensor for w in out} == {"handle", "tool"}
    t_last_tool = now
    for k in range(10, 20):  # the tool sensor falls silent
        now += 0.008
        logic.update(raw(Sensor.HANDLE, now, k, zero), now)
        out = logic.update(state(now, k), now)
        fresh = now - t_last_tool <= 3 * 0.008 + 1e-12
        assert {w.sensor for w in out} == ({"handle", "tool"} if fresh else {"handle"})
    assert logic.stale_answers[Sensor.TOOL] == 7
    assert logic.stale_answers[Sensor.HANDLE] == 0
    now += 0.008
    logic.update(raw(Sensor.TOOL, now, 10, zero), now)
    assert {w.sensor for w in logic.update(state(now, 20), now)} == {"handle", "tool"}


def test_lockstep_answers_every_state_whatever_the_wall_clock(robot: RobotModel) -> None:
    """In lockstep the sim steps only when answered: a slow machine makes readings old on the
    wall clock, and they must still be answered (their tick's samples came before the state)."""
    logic = SensorIOLogic(
        SensorIOConfig(clock="lockstep"), {Sensor.TOOL: TOOL, Sensor.HANDLE: HANDLE}, robot
    )
    logic.update(raw(Sensor.HANDLE, 0.0, 0, np.zeros(6)), 0.0)
    logic.update(raw(Sensor.TOOL, 0.0, 0, np.zeros(6)), 0.0)
    assert len(logic.update(state(0.0, 0), 0.0)) == 2
    assert len(logic.update(state(0.008, 1), 60.0)) == 2


def _sliding_run(
    robot: RobotModel,
    mu: float,
    stop_after_s: float,
    config: SensorIOConfig,
    ramp_N_s: float = 0.0,
) -> list[tuple[float, float, float]]:
    """The tip slides on a horizontal plane (shoulder pan at 0.1 rad/s, the tool pointing
    down), then stops; the surface pushes 6 N up and kinetic friction μ 6 N against the tip's
    velocity, static friction of the same size but along +y (any sign) once it stops.
    Returns (t, angle of the estimated normal from +z, angle of the force from +z) [deg]."""
    logic = SensorIOLogic(config, {Sensor.TOOL: TOOL, Sensor.HANDLE: HANDLE}, robot)
    tool = robot.tool
    rate, period = 0.1, 0.008
    q = np.array(Q_HOME, dtype=float)
    out_angles = []
    previous_tip = None
    for k in range(int(6.0 / period)):
        t = k * period
        moving = t < stop_after_s
        qd = np.array([rate if moving else 0.0, 0, 0, 0, 0, 0])
        kin = robot.forward(q)
        R2 = kin.T_world_S2[:3, :3]
        tip = kin.T_world_S2[:3, 3] + (tool.L - 6.0 / tool.k_s) * R2[:, 2]
        if previous_tip is not None and moving:
            v = (tip - previous_tip) / np.linalg.norm(tip - previous_tip)
            friction = -mu * 6.0 * v
        else:
            friction = np.array([0.0, mu * 6.0, 0.0])
        previous_tip = tip
        pressing = 6.0 if moving else min(6.0 + ramp_N_s * (t - stop_after_s), 20.0)
        f_world = np.array([0.0, 0.0, pressing]) + friction
        lever = tip - kin.T_world_S2[:3, 3]
        contact_sensor = np.concatenate([R2.T @ f_world, R2.T @ np.cross(lever, f_world)])
        reading = gravity_wrench(R2, TOOL) + TOOL.offset_wrench + contact_sensor
        msg = state(t, k, q, qd)
        for j in range(2):  # sensor at 250 Hz here: two samples a state
            logic.update(raw(Sensor.TOOL, t + j * period / 2, 2 * k + j, reading), t)
        out = logic.update(msg, t)
        wrench = next(w for w in out if w.sensor == Sensor.TOOL)
        if wrench.normal is not None:
            f = np.asarray(wrench.wrench_world[:3])
            out_angles.append(
                (
                    t,
                    float(np.degrees(np.arccos(min(1.0, wrench.normal[2])))),
                    float(np.degrees(np.arccos(f[2] / np.linalg.norm(f)))),
                )
            )
        q = q + qd * period
    return out_angles


def test_a_sliding_tip_takes_the_kinetic_friction_out_of_the_normal(robot: RobotModel) -> None:
    """μ = 0.1 tilts the force by atan(0.1) = 5.7°: Eq. 28 alone is that far off. With the
    friction along the tip's travel taken out, the normal is within 0.2° while sliding, and
    stays so after the tip stops, while static friction tilts the force the other way."""
    config = SensorIOConfig(sensor_rate_hz=250.0)
    angles = _sliding_run(robot, 0.1, 3.0, config)
    sliding = [a for t, a, _ in angles if 2.0 < t < 3.0]
    stopped = [a for t, a, _ in angles if t > 4.0]
    force = [f for t, _, f in angles if 2.0 < t < 3.0]
    assert min(force) > 5.0  # the force is 5.7° off the normal throughout
    assert max(sliding) < 0.2
    assert max(stopped) < 0.2
    paper = _sliding_run(robot, 0.1, 3.0, config.model_copy(update={"sliding_normal": False}))
    assert min(a for t, a, _ in paper if 2.0 < t < 3.0) > 5.0  # Eq. 28 alone


def test_a_stalled_tip_under_a_climbing_force_is_not_sliding(robot: RobotModel) -> None:
    """Issue 11's stall: the tip stops and the force climbs 6 → 20 N in 0.5 s. The tip sensor_io
    computes (L − δx) moves 7 mm along n as the spring compresses, faster than a sliding tip;
    taken for sliding (with the 0.5 s chord, mostly the slide before), the friction taken out
    along it tilted the estimate tens of degrees and the force loop pressed on. Only motion
    across n is sliding: the estimate stays within 3° of the normal (the 1 Hz filter's swing as
    the friction turns from kinetic to static, 2.5°); main's code: 90°."""
    config = SensorIOConfig(sensor_rate_hz=250.0)
    angles = _sliding_run(robot, 0.1, 3.0, config, ramp_N_s=28.0)
    climbing = [a for t, a, _ in angles if 3.0 < t < 4.0]
    assert max(climbing) < 3.0


def _turning_run(robot: RobotModel, config: SensorIOConfig) -> list[float]:
    """The tool turns at 0.6 rad/s about a point 4 mm short of its nominal tip (a lever known
    to a few millimetres), the real tip stuck on a horizontal plane: the nominal tip travels
    2.4 mm/s, over sensor_io's sliding thresholds, while nothing slides. The surface pushes 6 N
    up, and static friction of 0.6 N holds the tip along the nominal tip's travel. Returns the
    angle [deg] between the estimated normal and the filtered force, per state in contact
    after 0.7 s."""
    logic = SensorIOLogic(config, {Sensor.TOOL: TOOL, Sensor.HANDLE: HANDLE}, robot)
    tool, period = robot.tool, 0.008
    delta_x = 6.0 / tool.k_s
    q = np.array(Q_HOME, dtype=float)
    previous_tip = None
    out = []
    for k in range(int(1.0 / period)):
        t = k * period
        kin = robot.forward(q)
        R2 = kin.T_world_S2[:3, :3]
        tip = kin.T_world_S2[:3, 3] + (tool.L - delta_x) * R2[:, 2]
        travel = np.array([1.0, 0.0, 0.0]) if previous_tip is None else tip - previous_tip
        travel[2] = 0.0
        previous_tip = tip
        f_world = np.array([0.0, 0.0, 6.0]) + 0.6 * travel / np.linalg.norm(travel)
        lever = tip - kin.T_world_S2[:3, 3]
        contact_sensor = np.concatenate([R2.T @ f_world, R2.T @ np.cross(lever, f_world)])
        reading = gravity_wrench(R2, TOOL) + TOOL.offset_wrench + contact_sensor
        # The turn about the pivot 4 mm up the axis: the Jacobian of that point, ω about y.
        J = robot.contact_jacobian(q, delta_x + 0.004)
        qd = np.linalg.solve(J, np.array([0.0, 0.0, 0.0, 0.0, 0.6, 0.0]))
        msg = state(t, k, q, qd)
        for j in range(2):
            logic.update(raw(Sensor.TOOL, t + j * period / 2, 2 * k + j, reading), t)
        wrench = next(w for w in logic.update(msg, t) if w.sensor == Sensor.TOOL)
        if wrench.normal is not None and t > 0.7:  # the 1 Hz filter has settled
            f = np.asarray(wrench.wrench_world[:3])
            cos = float(np.dot(wrench.normal, f) / np.linalg.norm(f))
            out.append(float(np.degrees(np.arccos(min(1.0, cos)))))
        q = q + qd * period
    return out


def test_a_turning_tool_is_not_taken_for_a_sliding_tip(robot: RobotModel) -> None:
    """A turn about a point off the nominal tip moves that tip without any sliding: taken for
    sliding, the static friction's part along the travel was taken out of the normal (5.7°
    here, and up to 15° measured in an honest world, where the tool then aligned with it).
    The travel a lever error of sliding_lever_tolerance_m (5 mm) gives the turn is not
    sliding: the normal is the force's direction, to the slow filter's lag (0.25°; taken for
    sliding: 9.8°)."""
    config = SensorIOConfig(sensor_rate_hz=250.0)
    assert max(_turning_run(robot, config)) < 1.0
    old = config.model_copy(update={"sliding_lever_tolerance_m": 0.0})
    assert max(_turning_run(robot, old)) > 4.0


def _stroke_run(
    robot: RobotModel, config: SensorIOConfig, held_flags: list[tuple[float, bool]] | None = None
) -> list[float]:
    """The tip slides 1 s out (shoulder pan +0.01 rad/s, the tool pointing down on a horizontal
    plane: some 5 mm/s on an arc that turns 0.6° a leg) and 1 s back the same way, then rests:
    the surface pushes 6.2 N up on the way out and 5.8 N on the way back (a force loop holds
    one leg harder), kinetic friction μ 0.1 against the travel, at rest 0.6 N of static
    friction along +y. The force channels read 0.5 % of the axial force across the axis
    (their cross-talk); the torque channels are true.
    Returns the angle [deg] of the estimated normal from +z per state after 2.5 s; each state's
    (t, normal_held) in contact goes to ``held_flags``."""
    logic = SensorIOLogic(config, {Sensor.TOOL: TOOL, Sensor.HANDLE: HANDLE}, robot)
    tool, desc, period = robot.tool, ToolDescription.default(), 0.008
    q = np.array(Q_HOME, dtype=float)
    previous_tip = None
    out = []
    for k in range(int(3.0 / period)):
        t = k * period
        rate = 0.01 if t < 1.0 else -0.01 if t < 2.0 else 0.0
        push = 6.2 if t < 1.0 else 5.8 if t < 2.0 else 6.0
        qd = np.array([rate, 0, 0, 0, 0, 0])
        kin = robot.forward(q)
        R2 = kin.T_world_S2[:3, :3]
        tip = kin.T_world_S2[:3, 3] + (tool.L - push / tool.k_s) * R2[:, 2]
        if previous_tip is not None and rate != 0.0:
            travel = tip - previous_tip
            friction = -0.1 * push * travel / np.linalg.norm(travel)
        else:
            friction = np.array([0.0, 0.6, 0.0])
        previous_tip = tip
        f_world = np.array([0.0, 0.0, push]) + friction
        centre = (tool.L - desc.tip_radius - push / tool.k_s) * R2[:, 2]  # through the ball
        f_sensor = R2.T @ f_world
        read = f_sensor + np.array([0.005 * f_sensor[2], 0.0, 0.0])
        contact_sensor = np.concatenate([read, R2.T @ np.cross(centre, f_world)])
        reading = gravity_wrench(R2, TOOL) + TOOL.offset_wrench + contact_sensor
        msg = state(t, k, q, qd)
        for j in range(2):
            logic.update(raw(Sensor.TOOL, t + j * period / 2, 2 * k + j, reading), t)
        wrench = next(w for w in logic.update(msg, t) if w.sensor == Sensor.TOOL)
        if held_flags is not None and wrench.normal is not None:
            held_flags.append((t, wrench.normal_held))
        if wrench.normal is not None and t > 2.5:
            out.append(float(np.degrees(np.arccos(min(1.0, wrench.normal[2])))))
        q = q + qd * period
    return out


def test_out_and_back_the_friction_cancels_and_the_torque_reads_across_the_axis(
    robot: RobotModel,
) -> None:
    """Where the tip stops after sliding out and back, the held normal is the two legs'
    (comanip.stroke_normal): their directions, atan μ to either side of the normal, sum to
    it although one leg pressed 7 % harder (summed as forces, 0.2° along the travel would
    remain), and across the axis the torque's reading leaves out the force channels'
    0.29° of cross-talk: within 0.03° (0.015°: the arc turns between the legs' settled parts,
    and the lever is taken at the resting force). The force's own direction across the axis
    keeps the cross-talk (0.29°); the chord's sliding normal of the last leg is further off
    (0.97°: the chord tilts with δx's step at the turnaround)."""
    config = SensorIOConfig(sensor_rate_hz=250.0)
    flags: list[tuple[float, bool]] = []
    held = _stroke_run(robot, config, flags)
    assert len(held) > 50 and max(held) < 0.03
    # Published as held (safety's faster turn, services/safety) where the held normal is what
    # sensor_io publishes: never once a leg is seen sliding (from 0.3 s into it: the travel
    # over sliding_window_s), on every state from 0.5 s after the stop. (In a new leg's first
    # 0.4 s the tip is within hold_radius_m of the turnaround, not yet seen sliding, and the
    # normal held there is the one published.)
    assert not any(is_held for t, is_held in flags if 0.3 < t < 0.95 or 1.45 < t < 1.95)
    assert all(is_held for t, is_held in flags if t > 2.5)
    force_only = _stroke_run(robot, config.model_copy(update={"stroke_torque": False}))
    assert min(force_only) == pytest.approx(np.degrees(0.005), abs=0.02)
    chord = _stroke_run(robot, config.model_copy(update={"stroke_normal": False}))
    assert min(chord) > 0.25


def test_without_parameters_nothing_is_published_until_they_are_set(robot: RobotModel) -> None:
    """The raw readings carry the tool's 3.9 N and the offsets: published as they are, they
    would read as contact and as a push on the handle. Not armed, sensor_io publishes nothing;
    armed, the first compensated wrench is the contact wrench (zero here)."""
    logic = SensorIOLogic(SensorIOConfig(), None, robot)
    kin = robot.forward(np.array(Q_HOME))
    R2, R1 = kin.T_world_S2[:3, :3], kin.T_world_S1[:3, :3]
    tool_raw = gravity_wrench(R2, TOOL) + TOOL.offset_wrench
    handle_raw = gravity_wrench(R1, HANDLE) + HANDLE.offset_wrench

    def tick(k: int) -> list:
        t = k / 200.0
        logic.update(raw(Sensor.TOOL, t, k, tool_raw), t)
        logic.update(raw(Sensor.HANDLE, t, k, handle_raw), t)
        return logic.update(state(t, k), t)

    assert not logic.calibrated
    assert all(tick(k) == [] for k in range(50))
    assert all(np.isfinite(c.t_receive) for c in logic.channels.values())  # ages still known
    logic.set_params({Sensor.TOOL: TOOL, Sensor.HANDLE: HANDLE})
    assert logic.calibrated
    out = tick(50)
    assert {w.sensor for w in out} == {Sensor.TOOL, Sensor.HANDLE}
    for wrench in out:
        np.testing.assert_allclose(wrench.wrench_world, 0.0, atol=1e-9)
        assert not wrench.in_contact
    with pytest.raises(ValueError, match="set once"):
        logic.set_params({Sensor.TOOL: TOOL, Sensor.HANDLE: HANDLE})


def test_the_handles_push_goes_to_the_world_along_its_sensors_identified_axes(
    robot: RobotModel,
) -> None:
    """A handle sensor mounted 1° off its drawing reads the person's push in its own axes: the
    world's push is R_world_S1 R_mount times the reading, not R_world_S1 times it. The tool's
    wrench is not turned (the tool rides on its sensor)."""
    turn = pin.exp3(np.radians([1.0, 0.0, 0.0]))
    handle = ToolParams(
        G=HANDLE.G, r=HANDLE.r, f0=HANDLE.f0, tau0=HANDLE.tau0, mount_rotation=pin.log3(turn)
    )
    tool = ToolParams(G=TOOL.G, r=TOOL.r, f0=TOOL.f0, tau0=TOOL.tau0, mount_rotation=pin.log3(turn))
    logic = SensorIOLogic(SensorIOConfig(), {Sensor.TOOL: tool, Sensor.HANDLE: handle}, robot)
    kin = robot.forward(np.array(Q_HOME))
    R1, R2 = kin.T_world_S1[:3, :3], kin.T_world_S2[:3, :3]
    push_world = np.array([8.0, 0.0, 0.0])
    reading_S1 = (R1 @ turn).T @ push_world  # what the turned sensor reads of it
    handle_raw = gravity_wrench(R1, handle) + handle.offset_wrench
    handle_raw[:3] += reading_S1
    tool_raw = gravity_wrench(R2, tool) + tool.offset_wrench
    tool_raw[:3] += np.array([0.0, 0.0, -6.0])
    out: list = []
    for k in range(600):
        t = k / 200.0
        logic.update(raw(Sensor.HANDLE, t, k, handle_raw), t)
        logic.update(raw(Sensor.TOOL, t, k, tool_raw), t)
        out = logic.update(state(t, k), t)
    wrenches = {w.sensor: w for w in out}
    np.testing.assert_allclose(wrenches[Sensor.HANDLE].wrench_world[:3], push_world, atol=1e-9)
    tool_world = np.asarray(wrenches[Sensor.TOOL].wrench_world[:3])
    np.testing.assert_allclose(tool_world, R2 @ np.array([0.0, 0.0, -6.0]), atol=1e-9)


def test_force_peak_is_the_largest_unfiltered_force_since_the_previous_state(
    robot: RobotModel,
) -> None:
    """A one-sample 30 N spike on a 6 N contact: the 5 Hz filter passes a small part of it,
    ``force_peak`` the whole of it, for the state that follows it only."""
    logic, _ = run(robot, np.array([0.0, 0.0, 6.0, 0.0, 0.0, 0.0]), seconds=1.0)
    R2 = robot.forward(np.array(Q_HOME)).T_world_S2[:3, :3]
    spike = gravity_wrench(R2, TOOL) + TOOL.offset_wrench
    spike[:3] += R2.T @ np.array([0.0, 0.0, 30.0])
    logic.update(raw(Sensor.TOOL, 1.0, 500, spike), 1.0)
    out = logic.update(state(1.0, 500), 1.0)
    tool = next(w for w in out if w.sensor == Sensor.TOOL)
    handle = next(w for w in out if w.sensor == Sensor.HANDLE)
    assert tool.force_peak == pytest.approx(30.0, abs=1e-6)
    assert float(np.linalg.norm(tool.wrench_world[:3])) < 12.0  # the filter: not the spike
    assert handle.force_peak is None
    out = logic.update(state(1.005, 501), 1.005)  # no reading in between
    assert next(w for w in out if w.sensor == Sensor.TOOL).force_peak is None


def _lockstep_answers(robot: RobotModel, state_first: bool) -> list:
    """Lockstep sensor_io over 40 states whose raw samples (one each) are named by the state;
    with ``state_first`` every state arrives before its tick's samples (delivery overtaking)."""
    logic = SensorIOLogic(
        SensorIOConfig(clock="lockstep"), {Sensor.TOOL: TOOL, Sensor.HANDLE: HANDLE}, robot
    )
    rng = np.random.default_rng(7)
    answers = []
    for k in range(40):
        t = k * 0.008
        samples = [
            raw(sensor, t, k, offset.offset_wrench + rng.normal(scale=0.05, size=6))
            for sensor, offset in ((Sensor.TOOL, TOOL), (Sensor.HANDLE, HANDLE))
        ]
        named = state(t, k).model_copy(update={"raw_seq": (k, k)})
        order = [named, *samples] if state_first else [*samples, named]
        tick = [w for msg in order for w in logic.update(msg, t)]
        answers.append([w.model_dump() for w in tick])
    return answers


def test_lockstep_answers_a_state_with_the_samples_it_names_whatever_arrives_first(
    robot: RobotModel,
) -> None:
    """A state that overtakes its tick's samples waits for them: the answers are identical,
    field for field, to those of the in-order delivery (a lockstep run is deterministic)."""
    in_order = _lockstep_answers(robot, state_first=False)
    overtaken = _lockstep_answers(robot, state_first=True)
    assert all(len(tick) == 2 for tick in in_order)
    assert overtaken == in_order


def test_a_resent_state_is_answered_even_if_a_named_sample_never_comes(robot: RobotModel) -> None:
    """A lost sample must not stall the lockstep: the sim's resend of the state is answered."""
    logic = SensorIOLogic(
        SensorIOConfig(clock="lockstep"), {Sensor.TOOL: TOOL, Sensor.HANDLE: HANDLE}, robot
    )
    first = state(0.0, 0).model_copy(update={"raw_seq": (0, 0)})
    assert logic.update(first, 0.0) == []  # waits for samples 0 of both
    assert len(logic.update(first.model_copy(update={"seq": 1}), 0.1)) == 0  # nothing to send
    logic.update(raw(Sensor.TOOL, 0.0, 0, TOOL.offset_wrench), 0.1)
    again = state(0.008, 2).model_copy(update={"raw_seq": (0, 0)})
    assert logic.update(again, 0.2) == []  # the handle's sample 0 is still missing
    assert len(logic.update(again.model_copy(update={"seq": 3}), 0.3)) == 1  # resent: the tool's

"""Tests of SimCore: speedJ actuation, contact statics, samples per tick, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from comanip.services.sim.core import DEFAULT_ACCEL_LIMIT, SimCore
from comanip.services.sim.sensors import tool_com_at
from comanip.services.sim.start import misaligned_start
from comanip.services.sim.truth import SimTruth
from comanip.services.sim.world import SERVO_BANDWIDTH_HZ, build_world

from comanip.codec import decode, encode
from comanip.compensation import gravity_wrench
from comanip.errors import ParameterError, ShapeError
from comanip.keys import Sensor
from comanip.model import RobotModel
from comanip.scenario import Q_START, Scenario, SensorModel
from comanip.scenario_operator import Operator
from comanip.scenario_surface import Surface
from comanip.tool_params import ToolParams

QUIET = SensorModel(noise_force=0.0, noise_torque=0.0)
FREE = Surface(type="none")
COMMAND = np.array([0.3, -0.2, 0.25, 0.1, -0.15, 0.4])
#: A critically damped servo of bandwidth ω lags a velocity ramp of slope a by less than
#: 2a/ω after its start transient, plus half a physics step of the reference (a·dt/2).
OMEGA = 2.0 * math.pi * SERVO_BANDWIDTH_HZ


def _free_tip():
    return np.array(SimCore(Scenario(surface=FREE)).initial_output().truth.tip)


def _pressed(push=0.005, **surface):
    """A scenario whose plane lies ``push`` above the free tip: the tool starts pressed on it."""
    tip = _free_tip()
    position = (float(tip[0]), float(tip[1]), float(tip[2] + push))
    return Scenario(
        surface=Surface(type="plane", position=position, **surface),
        handle_sensor=QUIET,
        tool_sensor=QUIET,
    )


def test_initial_output():
    sim = SimCore(Scenario())
    out = sim.initial_output()
    assert out is sim.initial_output()
    assert out.state.stamp == 0.0 and out.state.seq == 0 and out.truth.stamp == 0.0
    assert [raw.sensor for raw in out.raw] == [Sensor.HANDLE, Sensor.TOOL]
    assert all(raw.stamp == 0.0 and raw.seq == 0 for raw in out.raw)
    assert out.state.period == pytest.approx(0.008)
    np.testing.assert_allclose(out.state.q, sim.q_start, atol=1e-4)  # servo sag under the load
    np.testing.assert_allclose(out.state.qd, 0.0, atol=1e-9)
    assert out.state.can_move
    assert not out.truth.in_contact and out.truth.gap > 0.0
    assert out.truth.target is None
    np.testing.assert_array_equal(out.truth.normal, [0.0, 0.0, 1.0])


def test_speedj_ramps_at_the_acceleration_limit():
    sim = SimCore(Scenario(surface=FREE))
    a = DEFAULT_ACCEL_LIMIT
    ramp_time = np.max(np.abs(COMMAND)) / a
    bound = 2.0 * a / OMEGA + 0.5 * a * sim.world.dt
    for _ in range(40):
        out = sim.step_tick(COMMAND)
        t = out.state.stamp
        expected = min(1.0, t / ramp_time) * COMMAND
        np.testing.assert_allclose(sim.v_ref, expected, atol=1e-12)
        if t >= 4.0 / OMEGA:  # past the servo's start transient
            np.testing.assert_allclose(out.state.qd, expected, atol=bound, rtol=0)
    np.testing.assert_allclose(out.state.qd, COMMAND, atol=1e-4)  # reached and held
    # The reference position is the integral of the reference velocity (trapezoid, exact here
    # up to the one step where the ramp ends: a dt²/8).
    displacement = sim.q_ref - sim.q_start
    integral = COMMAND * (out.state.stamp - 0.5 * ramp_time)
    np.testing.assert_allclose(displacement, integral, atol=a * sim.world.dt**2)


def test_zero_command_stops_within_v_over_a_plus_one_period():
    sim = SimCore(Scenario(surface=FREE))
    for _ in range(30):
        sim.step_tick(COMMAND)
    speed = float(np.max(np.abs(COMMAND)))
    start = sim.time
    while np.max(np.abs(sim.v_ref)) > 0.0:
        out = sim.stop()
        # Decelerating at the limit, keeping the direction: v_ref = c · COMMAND, c falling by
        # a · period / max|COMMAND| a tick.
        c = max(0.0, 1.0 - (sim.time - start) * DEFAULT_ACCEL_LIMIT / speed)
        np.testing.assert_allclose(sim.v_ref, c * COMMAND, atol=1e-12)
    assert sim.time - start <= speed / DEFAULT_ACCEL_LIMIT + sim.period + 1e-12
    # The joints follow within the servo's lag, and are at rest a few servo time constants on.
    np.testing.assert_allclose(out.state.qd, 0.0, atol=2.0 * DEFAULT_ACCEL_LIMIT / OMEGA)
    for _ in range(3):
        out = sim.stop()
    np.testing.assert_allclose(out.state.qd, 0.0, atol=1e-3)


def test_speed_is_clamped_keeping_the_direction():
    sim = SimCore(Scenario(surface=FREE))
    too_fast = np.array([6.0, -3.0, 1.0, 0.0, 0.0, 8.0])
    sim.step_tick(too_fast)
    np.testing.assert_allclose(sim.command * (8.0 / 3.2), too_fast, rtol=1e-12)
    assert np.max(np.abs(sim.command) / sim.world.qd_max) == pytest.approx(1.0)


def test_misalignment_tilts_the_tool_about_its_tip():
    world = build_world(Scenario(surface=FREE))
    robot = RobotModel.from_urdf(world.tool)
    tip_start = robot.forward(Q_START).y
    for misalignment_deg in (0.0, 7.5, 19.0, 40.0):
        q = misaligned_start(world, Q_START, misalignment_deg)
        kinematics = robot.forward(q)
        axis = kinematics.T_world_S2[:3, 2]
        angle = math.degrees(math.acos(min(1.0, -axis[2])))
        assert angle == pytest.approx(misalignment_deg, abs=1e-6)
        np.testing.assert_allclose(kinematics.y, tip_start, atol=1e-9)
        # About the wrist-1 axis (world y here): the axis tilts in the x–z plane.
        assert axis[1] == pytest.approx(0.0, abs=1e-9)
    sim = SimCore(Scenario(misalignment_deg=19.0, surface=FREE))
    truth = sim.initial_output().truth
    # After settling, the servos yield ~1e-5 rad under the end structure's weight.
    assert math.degrees(math.acos(-truth.axis[2])) == pytest.approx(19.0, abs=0.01)
    np.testing.assert_allclose(truth.tip, tip_start, atol=1e-4)


def test_pressed_on_a_plane_the_spring_balances_the_contact_force():
    """Straight down on a horizontal plane: k_s δx = F (the spring carries the weight at δx = 0),
    and sensor II reads weight plus contact: compensated with the true statics, the contact."""
    scenario = _pressed(push=0.005)
    sim = SimCore(scenario)
    for _ in range(40):
        out = sim.step_tick(np.zeros(6))
    truth = out.truth
    tool = scenario.tool
    assert truth.in_contact
    force = np.array(truth.contact_force)
    assert force[2] == pytest.approx(tool.k_s * truth.delta_x, rel=0.01)
    assert force[2] == pytest.approx(10.0, rel=0.05)  # ≈ 5 mm into a 2000 N/m spring
    np.testing.assert_allclose(force[:2], 0.0, atol=1e-6)
    # The contact is stiff: the tip is within 0.2 mm of the plane.
    assert -2e-4 < truth.gap < 0.0
    # Sensor II: the reading is the weight and the surface's push on the tool.
    sample = [raw for raw in out.raw if raw.sensor == Sensor.TOOL][-1]
    R_world_S2 = sim.data.site_xmat[sim.world.site_S2].reshape(3, 3)
    statics = ToolParams(
        G=tool.weight_N, r=tool_com_at(tool, truth.delta_x), f0=[0] * 3, tau0=[0] * 3
    )
    contact = np.array(sample.wrench) - gravity_wrench(R_world_S2, statics)
    np.testing.assert_allclose(contact[:3], R_world_S2.T @ force, atol=1e-5)
    # Joint tracking under the 10 N contact.
    tracking = np.max(np.abs(np.array(out.state.q) - np.array(truth.q_ref)))
    assert tracking < 1e-4


def test_the_truth_contact_is_the_tick_mean_of_its_physics_steps(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The truth's contact force is the mean of the tip's contact force over the tick's
    physics steps, and the tip touches if it touched in any of them; a step out of contact
    (the tip within a micrometre of MuJoCo's threshold, the tool's load unchanged) no longer
    reads as a tick without contact. Checked step by step against truth.contact_force on a
    tick at 125 Hz (8 steps of 1 ms), pressed on a plane and with one step's contact
    removed."""
    from comanip.services.sim import truth

    scenario = _pressed(push=0.005).model_copy(update={"robot_rate_hz": 125.0})
    sim = SimCore(scenario)
    for _ in range(20):
        sim.step_tick(np.zeros(6))
    steps: list[np.ndarray] = []
    original = truth.contact_force_floats

    def recording(world, data, local):  # the step's own force, and step 5 made contactless
        fx, fy, fz, touching = original(world, data, local)
        if len(steps) == 5:
            fx, fy, fz, touching = 0.0, 0.0, 0.0, False
        steps.append(np.array([fx, fy, fz]))
        return fx, fy, fz, touching

    monkeypatch.setattr(truth, "contact_force_floats", recording)  # TickContact's, each step
    out = sim.step_tick(np.zeros(6))
    k = sim.steps_per_tick
    assert len(steps) == k >= 8
    assert out.truth.in_contact
    np.testing.assert_allclose(out.truth.contact_force, np.mean(steps, axis=0), rtol=0, atol=1e-12)
    assert out.truth.contact_force[2] == pytest.approx(10.0 * (k - 1) / k, rel=0.05)


@pytest.mark.parametrize(("tilt_axis", "angle_deg"), [("x", 15.0), ("y", -25.0)])
def test_frictionless_contact_force_is_along_the_plane_normal(tilt_axis, angle_deg):
    scenario = _pressed(push=0.004, angle_deg=angle_deg, tilt_axis=tilt_axis, friction=0.0)
    sim = SimCore(scenario)
    for _ in range(30):
        out = sim.step_tick(np.zeros(6))
    force, normal = np.array(out.truth.contact_force), np.array(out.truth.normal)
    assert out.truth.in_contact and np.linalg.norm(force) > 5.0
    angle = math.degrees(math.acos(min(1.0, force @ normal / np.linalg.norm(force))))
    assert angle < 0.1
    expected = np.array([0.0, 0.0, 1.0])
    tilt = math.radians(angle_deg)
    if tilt_axis == "x":
        expected = np.array([0.0, -math.sin(tilt), math.cos(tilt)])
    else:
        expected = np.array([math.sin(tilt), 0.0, math.cos(tilt)])
    np.testing.assert_allclose(normal, expected, atol=1e-12)


def test_sliding_friction_is_coulomb():
    """Dragged across the plane, the tangential force is μ times the normal force."""
    mu = 0.3
    sim = SimCore(_pressed(push=0.005, friction=mu))
    for _ in range(10):
        sim.step_tick(np.zeros(6))
    for _ in range(60):
        out = sim.step_tick(np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]))  # the base turns
    force = np.array(out.truth.contact_force)
    tangential = math.hypot(force[0], force[1])
    assert tangential == pytest.approx(mu * force[2], rel=0.02)


@pytest.mark.parametrize("robot_rate_hz", [125.0, 500.0])
def test_each_tick_carries_the_samples_of_its_period(robot_rate_hz):
    sim = SimCore(Scenario(robot_rate_hz=robot_rate_hz, surface=FREE))
    per_tick = 200.0 / robot_rate_hz
    last = {sensor: 0 for sensor in Sensor}
    for _ in range(50):
        start = sim.time
        out = sim.step_tick(np.zeros(6))
        stamps = [raw.stamp for raw in out.raw]
        assert stamps == sorted(stamps)
        assert all(start < stamp <= out.state.stamp + 1e-12 for stamp in stamps)
        for sensor in Sensor:
            samples = [raw for raw in out.raw if raw.sensor == sensor]
            assert math.floor(per_tick) <= len(samples) <= math.ceil(per_tick)
            for raw in samples:
                assert raw.seq == last[sensor] + 1
                last[sensor] = raw.seq
    assert out.state.seq == 50
    assert out.state.stamp == pytest.approx(50 / robot_rate_hz)


def test_two_sims_are_bit_identical():
    scenario = Scenario(
        operator=Operator(path="circle", start_s=0.1),
        misalignment_deg=5.0,
        handle_sensor=SensorModel(drift_rate=(0.01, 0, 0, 0, 0, 0.001)),
    )
    sims = [SimCore(scenario), SimCore(scenario)]
    rng = np.random.default_rng(5)
    commands = rng.normal(scale=0.05, size=(40, 6))

    def payloads(out):
        return [encode(out.state), *(encode(raw) for raw in out.raw), encode(out.truth)]

    assert payloads(sims[0].initial_output()) == payloads(sims[1].initial_output())
    for command in commands:
        outputs = [sim.step_tick(command) for sim in sims]
        assert payloads(outputs[0]) == payloads(outputs[1])


def test_truth_round_trips_through_the_codec():
    sim = SimCore(Scenario(operator=Operator(path="line", start_s=0.0)))
    for _ in range(20):
        out = sim.step_tick(np.zeros(6))
    truth = out.truth
    assert truth.target is not None and np.linalg.norm(truth.hand_wrench[:3]) > 0.0
    # target is the path point for the tip; grip_target the same carried to the grip.
    np.testing.assert_allclose(truth.target, sim.operator.path(sim.time).position, atol=1e-15)
    start = sim.initial_output().truth
    np.testing.assert_allclose(start.target, start.tip, atol=1e-12)
    np.testing.assert_allclose(start.grip_target, start.grip, atol=1e-12)
    assert decode(encode(truth), SimTruth) == truth
    np.testing.assert_allclose(np.linalg.norm(truth.array("axis")), 1.0, atol=1e-12)


def test_bad_inputs_raise():
    with pytest.raises(ParameterError):
        SimCore(Scenario(), accel_limit=0.0)
    with pytest.raises(ParameterError):
        SimCore(Scenario(), settle_s=-1.0)
    sim = SimCore(Scenario())
    with pytest.raises(ShapeError):
        sim.step_tick(np.zeros(5))
    with pytest.raises(ShapeError):
        sim.step_tick([0.0, 0.0, math.nan, 0.0, 0.0, 0.0])

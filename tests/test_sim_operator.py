"""Tests of the simulated person: paths without steps, a spring-damper hand, the lever torque."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from comanip.services.sim.core import SimCore
from comanip.services.sim.operator import (
    RAMP_TIME_S,
    Operator,
    ramp_integral,
    smoothstep,
)
from comanip.services.sim.sensors import true_handle_params

from comanip.compensation import gravity_wrench
from comanip.errors import ParameterError
from comanip.keys import Sensor
from comanip.scenario import Scenario, SensorModel
from comanip.scenario_operator import Operator as OperatorSettings
from comanip.scenario_surface import Surface

RNG_SEED = 3
TIP = np.array([0.49, 0.11, 0.2])
GRIP = np.array([0.49, -0.06, 0.4])
#: Time step of the finite differences of the paths, [s].
FD_DT = 1e-4
#: A person with no reaction delay, no tremor and a constant impedance: the spring-damper law
#: alone, for the tests of that law and of the lever (the person is tested in test_sim_hand.py).
CALM = dict(reaction_delay_s=0.0, tremor_N=0.0, impedance_variation=0.0)


def _operator(**settings):
    return Operator(OperatorSettings(**settings), TIP, GRIP)


def _sampled(operator, duration):
    t = np.arange(0.0, duration, FD_DT)
    return t, operator.path_many(t)


def wrench_about(force: np.ndarray, grip: np.ndarray, point: np.ndarray) -> np.ndarray:
    """The test's oracle: the wrench of a force applied at the grip, about another point,
    [f; (grip − point) × f].

    Args:
        force: The force, world [N], shape (3,).
        grip: Where it acts, world [m], shape (3,).
        point: The reference point (a body's centre of mass, the sensor origin), world [m].

    Returns:
        [f; τ] in world axes, [N, N·m], shape (6,).
    """
    f = np.asarray(force, dtype=float)
    lever = np.asarray(grip, dtype=float) - np.asarray(point, dtype=float)
    return np.concatenate([f, np.cross(lever, f)])


def test_ramp_closed_form():
    R = RAMP_TIME_S
    t = np.linspace(-0.2, 2.0, 2201)
    h = np.array([smoothstep(time / R) for time in t])
    numeric = np.concatenate([[0.0], np.cumsum(0.5 * (h[1:] + h[:-1]) * np.diff(t))])
    closed = np.array([ramp_integral(time, R) for time in t])
    np.testing.assert_allclose(closed, numeric, atol=1e-6)
    assert ramp_integral(R, R) == pytest.approx(R / 2)
    assert smoothstep(0.5) == 0.5 and smoothstep(-1.0) == 0.0 and smoothstep(2.0) == 1.0


@pytest.mark.parametrize("path", ["circle", "line", "back_and_forth"])
def test_paths_start_at_rest_and_have_no_velocity_step(path):
    settings = dict(path=path, speed=0.05, start_s=0.3, radius=0.04, length=0.06)
    operator = _operator(**settings)
    t, point = _sampled(operator, 6.0)
    # At rest before the start and at it.
    assert np.all(point.velocity[t <= 0.3] == 0.0)
    np.testing.assert_allclose(
        point.position[t <= 0.3], np.tile(operator.start, (np.sum(t <= 0.3), 1))
    )
    # The velocity is the derivative of the position (central differences, error ~ FD_DT² |p'''|).
    numeric = (point.position[2:] - point.position[:-2]) / (2 * FD_DT)
    np.testing.assert_allclose(numeric, point.velocity[1:-1], atol=1e-6)
    # No step: the velocity changes by at most |a|max · dt between samples, with
    # |a| <= 1.5 v / ramp (smoothstep) + v² / (r/2) (the lead-in's curvature).
    a_max = 1.5 * 0.05 / RAMP_TIME_S + 0.05**2 / (0.5 * 0.04)
    jumps = np.linalg.norm(np.diff(point.velocity, axis=0), axis=1)
    assert np.max(jumps) <= a_max * FD_DT * 1.001
    speed = np.linalg.norm(point.velocity, axis=1)
    assert np.max(speed) == pytest.approx(0.05, rel=1e-3)


def test_circle_lead_in_then_circle():
    operator = _operator(path="circle", speed=0.05, start_s=0.0, radius=0.04)
    t_circle = operator.time_at_arc_length(operator.lead_in_length)
    t, point = _sampled(operator, t_circle + 2 * math.pi * 0.04 / 0.05)
    distance = np.linalg.norm((point.position - TIP)[:, :2], axis=1)
    on_circle = t >= t_circle + 1e-9
    np.testing.assert_allclose(distance[on_circle], 0.04, atol=1e-12)
    assert np.all(distance[~on_circle] <= 0.04 + 1e-12)
    np.testing.assert_allclose(point.position[:, 2], TIP[2])  # horizontal
    np.testing.assert_allclose(np.linalg.norm(point.velocity[on_circle], axis=1), 0.05, rtol=1e-9)
    # Counter-clockwise seen from above: (p − centre) × v points up.
    radial = point.position[on_circle] - TIP
    assert np.all(np.cross(radial, point.velocity[on_circle])[:, 2] > 0.0)


def test_circle_with_an_explicit_centre_starts_on_it():
    centre = TIP - np.array([0.05, 0.0, 0.0])
    operator = _operator(path="circle", centre=tuple(centre), radius=0.05, start_s=0.5)
    assert operator.lead_in_length == 0.0
    np.testing.assert_allclose(operator.path(0.0).position, TIP, atol=1e-15)
    _, point = _sampled(operator, 4.0)
    distance = np.linalg.norm((point.position - centre)[:, :2], axis=1)
    np.testing.assert_allclose(distance, 0.05, atol=1e-12)


def test_line_stops_at_its_length():
    operator = _operator(path="line", speed=0.05, start_s=0.0, length=0.1, direction=(1, 1, 0))
    end = operator.path(10.0)
    np.testing.assert_allclose(
        end.position, TIP + 0.1 * np.array([1, 1, 0]) / math.sqrt(2), atol=1e-12
    )
    np.testing.assert_array_equal(end.velocity, 0.0)


def test_back_and_forth_amplitude():
    operator = _operator(path="back_and_forth", speed=0.05, start_s=0.0, length=0.07)
    _, point = _sampled(operator, 15.0)
    offsets = (point.position - TIP) @ np.array([1.0, 0.0, 0.0])
    assert offsets.max() == pytest.approx(0.07, abs=1e-6)
    assert offsets.min() == pytest.approx(-0.07, abs=1e-6)


def test_force_pulls_toward_the_target_horizontally():
    # watch="grip": the force pulls the grip toward grip_target (the tip-watching law is
    # checked in the sim, where the tip and the grip are both known).
    operator = _operator(
        path="line", speed=0.05, start_s=0.0, stiffness=400.0, damping=0.0, watch="grip", **CALM
    )
    rng = np.random.default_rng(RNG_SEED)
    target = operator.grip_target(1.0)
    for _ in range(20):
        grip = target.position + rng.normal(scale=0.02, size=3)
        f = operator.force(1.0, grip, target.velocity)
        towards = target.position - grip
        towards[2] = 0.0
        np.testing.assert_allclose(f, 400.0 * towards, atol=1e-12)
        assert f[2] == 0.0
    vertical = Operator(
        OperatorSettings(path="line", damping=0.0, watch="grip", vertical=True, **CALM), TIP, GRIP
    )
    grip = vertical.grip_target(2.0).position - np.array([0.0, 0.0, 0.01])
    assert vertical.force(2.0, grip, vertical.grip_target(2.0).velocity)[2] == pytest.approx(4.0)


def test_force_damping_and_no_hand():
    operator = _operator(path="line", speed=0.05, start_s=0.0, damping=20.0, watch="grip", **CALM)
    target = operator.grip_target(2.0)
    f = operator.force(2.0, target.position, np.zeros(3))
    np.testing.assert_allclose(f, 20.0 * np.array([0.05, 0.0, 0.0]), atol=1e-12)
    assert not _operator(path="none").active
    np.testing.assert_array_equal(_operator(path="none").force(2.0, GRIP, np.ones(3)), 0.0)
    # The target starts at the grip: no pull at time 0.
    np.testing.assert_allclose(operator.force(0.0, GRIP, np.zeros(3)), 0.0, atol=1e-12)


def test_wrench_about_is_lever_cross_force():
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(10):
        f, grip, point = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        w = wrench_about(f, grip, point)
        np.testing.assert_array_equal(w[:3], f)
        lever = grip - point
        expected = [
            lever[1] * f[2] - lever[2] * f[1],
            lever[2] * f[0] - lever[0] * f[2],
            lever[0] * f[1] - lever[1] * f[0],
        ]
        np.testing.assert_allclose(w[3:], expected, atol=1e-14)
        # Moving the reference point along the force changes nothing.
        np.testing.assert_allclose(wrench_about(f, grip, point + 0.3 * f), w, atol=1e-14)


def test_circle_needs_a_horizontal_direction():
    with pytest.raises(ParameterError):
        _operator(path="circle", direction=(0.0, 0.0, 1.0))


def test_handle_sensor_reads_the_hand_wrench_with_its_lever():
    """In the sim, the handle sensor reads its load's weight plus the hand's force and the
    torque of the lever from S1's origin to the grip (§6, experiment 3)."""
    quiet = SensorModel(noise_force=0.0, noise_torque=0.0)
    # watch="grip": the hand pulls the grip, whose state the test reads back; a calm hand, so
    # the force is the law at this instant's state.
    operator = OperatorSettings(
        path="line", start_s=0.0, speed=0.05, grip_offset=(0.02, 0.01, 0.03), watch="grip", **CALM
    )
    scenario = Scenario(
        surface=Surface(type="none"), handle_sensor=quiet, tool_sensor=quiet, operator=operator
    )
    sim = SimCore(scenario)
    checked = 0
    for _ in range(100):
        out = sim.step_tick(np.zeros(6))
        handle = [
            raw for raw in out.raw if raw.sensor == Sensor.HANDLE and raw.stamp == out.state.stamp
        ]
        if not handle or out.state.stamp < 0.6:  # after the ramp, the force changes slowly
            continue
        R_world_S1 = sim.data.site_xmat[sim.world.site_S1].reshape(3, 3)
        hand = np.array(out.truth.hand_wrench)
        # The sim's per-step force is Operator.force at the grip's state.
        velocity = np.zeros(6)
        mujoco.mj_objectVelocity(
            sim.world.model, sim.data, mujoco.mjtObj.mjOBJ_SITE, sim.world.site_grip, velocity, 0
        )
        applied = sim.operator.force(sim.time, out.truth.grip, velocity[3:])
        np.testing.assert_allclose(hand[:3], applied, atol=1e-12)
        S1 = sim.data.site_xpos[sim.world.site_S1]
        np.testing.assert_allclose(hand, wrench_about(hand[:3], out.truth.grip, S1), atol=1e-12)
        assert np.linalg.norm(hand[3:]) > 0.05  # a real lever
        expected = gravity_wrench(R_world_S1, true_handle_params(scenario.tool, quiet, 0.0))
        expected += np.concatenate([R_world_S1.T @ hand[:3], R_world_S1.T @ hand[3:]])
        # The arm yields a little to the growing pull; its acceleration is what remains.
        np.testing.assert_allclose(handle[0].wrench, expected, atol=1e-5)
        checked += 1
    assert checked >= 5


def test_the_tip_watching_hand_pulls_by_the_tip_error_it_saw() -> None:
    """watch="tip" (the default): f = S [K (p(t) − tip(t − τ)) + D (v_p(t) − v_tip(t − τ))],
    applied at the grip: the path now, the tip as the person saw it τ = reaction_delay_s ago
    (tremor and impedance wander off, so the law is exact)."""
    quiet = SensorModel(noise_force=0.0, noise_torque=0.0)
    operator = OperatorSettings(
        path="line", start_s=0.0, speed=0.05, tremor_N=0.0, impedance_variation=0.0
    )
    assert operator.watch == "tip" and operator.reaction_delay_s == 0.2
    scenario = Scenario(
        surface=Surface(type="none"), handle_sensor=quiet, tool_sensor=quiet, operator=operator
    )
    sim = SimCore(scenario)
    delay_ticks = round(operator.reaction_delay_s * scenario.robot_rate_hz)  # 25 ticks, exact
    K, D = operator.stiffness, operator.damping
    selection = np.array([1.0, 1.0, 0.0])
    turn = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])  # the base turns: the tip moves ~5 cm/s
    seen = []  # (tip, tip velocity) at the end of every tick
    for _ in range(100):
        out = sim.step_tick(turn)
        velocity = np.zeros(6)
        mujoco.mj_objectVelocity(
            sim.world.model, sim.data, mujoco.mjtObj.mjOBJ_SITE, sim.world.site_tip, velocity, 0
        )
        seen.append((np.array(out.truth.tip), velocity[3:].copy()))
    tip_then, velocity_then = seen[-1 - delay_ticks]
    path = sim.operator.path(sim.time)
    expected = selection * (K * (path.position - tip_then) + D * (path.velocity - velocity_then))
    np.testing.assert_allclose(out.truth.hand_wrench[:3], expected, atol=1e-9)
    np.testing.assert_allclose(out.truth.target, path.position, atol=1e-12)
    assert np.linalg.norm(expected) > 1.0  # the hand really pulls
    # Not the law on the tip of now: the tip has moved by some K v τ since the person saw it.
    tip_now, velocity_now = seen[-1]
    undelayed = selection * (K * (path.position - tip_now) + D * (path.velocity - velocity_now))
    assert np.linalg.norm(undelayed - expected) > 1.0


def test_a_path_anchored_at_the_start_follows_the_real_tip_not_the_world():
    """anchor = start: the centre is measured from the tip where the person takes hold, so a
    tool 3 mm longer than drawn moves the person's circle with it; anchor = world does not."""
    offset = (-0.05, 0.0, 0.0)
    settings = dict(path="circle", radius=0.05, centre=offset, **CALM)
    for tip in (TIP, TIP + np.array([0.0, 0.0, -0.003])):
        anchored = Operator(OperatorSettings(anchor="start", **settings), tip, GRIP)
        np.testing.assert_allclose(anchored.path(0.0).position, tip, atol=1e-12)
        fixed = Operator(OperatorSettings(**settings), tip, GRIP)
        # centre (−0.05, 0, 0) in world, radius 0.05 along +x: the world's origin, tip or not.
        np.testing.assert_allclose(fixed.path(0.0).position, np.zeros(3), atol=1e-12)


def test_the_scenarios_vertical_hand_corrects_the_height_and_the_default_does_not():
    target_below = np.array([0.0, 0.0, 0.01])
    for vertical, expected in ((True, 4.0), (False, 0.0)):
        hand = Operator(
            OperatorSettings(path="line", damping=0.0, watch="grip", vertical=vertical, **CALM),
            TIP,
            GRIP,
        )
        grip = hand.grip_target(2.0).position - target_below
        assert hand.force(2.0, grip, hand.grip_target(2.0).velocity)[2] == pytest.approx(expected)

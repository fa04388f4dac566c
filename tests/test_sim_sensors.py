"""Tests of the simulated F/T sensors: sign convention, gravity, noise, rate, saturation, drift."""

from __future__ import annotations

import math

import numpy as np
import pytest
from comanip.services.sim.core import SimCore
from comanip.services.sim.sensors import (
    SensorSimulator,
    static_compression,
    steps_per_sample,
    tool_com_at,
    true_handle_params,
    true_tool_params,
)

from comanip.compensation import gravity_wrench
from comanip.errors import ParameterError, ShapeError
from comanip.keys import Sensor
from comanip.scenario import Scenario, SensorModel
from comanip.scenario_surface import Surface
from comanip.tool import SensorSpec, ToolDescription
from comanip.tool_params import ToolParams

RNG_SEED = 22
QUIET = SensorModel(noise_force=0.0, noise_torque=0.0)
#: The arm settles for 0.5 s before time 0 (servo time constant 3 ms, spring 14 ms): what is
#: left of the transients is ~1e-13; a static reading must match the statics to this.
STATIC_TOL = 1e-7


def _readings(sim):
    out = sim.initial_output()
    by_sensor = {raw.sensor: np.array(raw.wrench) for raw in out.raw}
    return by_sensor[Sensor.HANDLE], by_sensor[Sensor.TOOL]


def test_hanging_readings_are_the_gravity_model_over_random_orientations():
    """A tool at rest, nothing touching, reads f = R_world_sensorᵀ [0, 0, −G], τ = r × f.

    Bound for the constant-r model of comanip.compensation: the spring compresses by
    δx = G (1 − cos θ) / k_s with θ the tool's angle from straight down, which moves the centre
    of mass by δx along Z of {S2}; the torque changes by δx e_z × f, of norm G δx sin θ
    (≤ 1.3 G² / k_s = 0.01 N·m for the default tool, at θ = 120°). The force is unaffected.
    """
    tool = ToolDescription.default()
    rng = np.random.default_rng(RNG_SEED)
    largest_shift = 0.0
    for _ in range(8):
        q0 = tuple(rng.uniform(-math.pi, math.pi, 6))
        scenario = Scenario(
            q0=q0, surface=Surface(type="none"), handle_sensor=QUIET, tool_sensor=QUIET
        )
        sim = SimCore(scenario)
        handle, tool_reading = _readings(sim)
        R_world_S1 = sim.data.site_xmat[sim.world.site_S1].reshape(3, 3)
        R_world_S2 = sim.data.site_xmat[sim.world.site_S2].reshape(3, 3)
        np.testing.assert_allclose(
            handle,
            gravity_wrench(R_world_S1, true_handle_params(tool, QUIET, 0.0)),
            atol=STATIC_TOL,
            rtol=0,
        )
        # Exact statics: the centre of mass where the spring has put it.
        delta_x = static_compression(tool, R_world_S2)
        assert sim.initial_output().truth.delta_x == pytest.approx(delta_x, abs=1e-9)
        exact = ToolParams(G=tool.weight_N, r=tool_com_at(tool, delta_x), f0=[0] * 3, tau0=[0] * 3)
        np.testing.assert_allclose(
            tool_reading, gravity_wrench(R_world_S2, exact), atol=STATIC_TOL, rtol=0
        )
        # The calibration model with the spring's sag (c = 1/k_s) is the statics exactly...
        truth = true_tool_params(tool, QUIET, 0.0)
        np.testing.assert_allclose(
            tool_reading, gravity_wrench(R_world_S2, truth), atol=STATIC_TOL, rtol=0
        )
        # ... and a rigid model (r at δx = 0, c = 0) is off by the derived bound only.
        rigid = ToolParams(G=truth.G, r=truth.r, f0=truth.f0, tau0=truth.tau0)
        model = gravity_wrench(R_world_S2, rigid)
        np.testing.assert_allclose(tool_reading[:3], model[:3], atol=STATIC_TOL, rtol=0)
        sin_theta = math.sqrt(max(0.0, 1.0 - R_world_S2[2, 2] ** 2))
        bound = tool.weight_N * delta_x * sin_theta
        shift = float(np.linalg.norm(tool_reading[3:] - model[3:]))
        assert shift <= bound + STATIC_TOL
        assert shift == pytest.approx(bound, abs=STATIC_TOL)
        largest_shift = max(largest_shift, shift)
    assert largest_shift <= 1.3 * tool.weight_N**2 / tool.spring_stiffness


def test_straight_down_reads_the_weight_along_plus_z():
    """The sign convention: hanging straight down, Z of {S2} points down, along the weight."""
    sim = SimCore(Scenario(surface=Surface(type="none"), handle_sensor=QUIET, tool_sensor=QUIET))
    _, tool_reading = _readings(sim)
    tool = sim.scenario.tool
    assert tool_reading[2] == pytest.approx(tool.weight_N, abs=1e-3)
    assert sim.initial_output().truth.delta_x == pytest.approx(0.0, abs=1e-9)


def test_static_compression_closed_form():
    tool = ToolDescription.default()
    down = np.diag([1.0, -1.0, -1.0])  # Z of {S2} along world −Z
    up = np.eye(3)
    sideways = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    assert static_compression(tool, down) == 0.0
    assert static_compression(tool, sideways) == pytest.approx(tool.weight_N / tool.k_s)
    assert static_compression(tool, up) == pytest.approx(2.0 * tool.weight_N / tool.k_s)
    weak = ToolDescription(spring_stiffness=100.0, spring_travel=0.05)
    assert static_compression(weak, up) == weak.spring_travel


def test_true_params():
    tool = ToolDescription.default()
    model = SensorModel(offset=(1, 2, 3, 0.1, 0.2, 0.3), drift_rate=(0.1, 0, -0.1, 0.01, 0, 0))
    params = true_tool_params(tool, model, 2.0)
    assert tool.weight_N == params.G
    np.testing.assert_array_equal(params.r, tool.tool_com)
    np.testing.assert_allclose(params.f0, [1.2, 2.0, 2.8])
    np.testing.assert_allclose(params.tau0, [0.12, 0.2, 0.3])
    handle = true_handle_params(tool, model, 0.0)
    assert tool.handle_weight_N == handle.G
    np.testing.assert_array_equal(handle.r, tool.handle_com)


DEFAULT_SPEC = SensorSpec()


def _simulator(model, spec=DEFAULT_SPEC, dt=0.001, seed=RNG_SEED):
    return SensorSimulator(Sensor.TOOL, model, spec, dt, np.random.default_rng(seed))


def test_noise_standard_deviation_and_mean():
    model = SensorModel(noise_force=0.05, noise_torque=0.002, offset=(0.5, 0, 0, 0, 0.01, 0))
    sensor = _simulator(model)
    true_wrench = np.array([1.0, -2.0, 3.0, 0.1, 0.0, -0.1])
    readings = np.array([sensor.measure(true_wrench, 0.0)[0] for _ in range(20000)])
    sigma = np.array([0.05] * 3 + [0.002] * 3)
    # The sample std of 20000 Gaussian samples is within 0.5 % (one sigma) of the true one.
    np.testing.assert_allclose(readings.std(axis=0), sigma, rtol=0.05)
    mean_error = readings.mean(axis=0) - (true_wrench + np.array(model.offset))
    assert np.all(np.abs(mean_error) <= 5.0 * sigma / math.sqrt(len(readings)))
    # Channels are independent.
    correlation = np.corrcoef(readings.T)
    assert np.max(np.abs(correlation - np.eye(6))) < 0.05


def test_sensors_have_separate_seeded_streams():
    noisy = SensorModel(noise_force=1.0, noise_torque=1.0)
    scenario = Scenario(surface=Surface(type="none"), handle_sensor=noisy, tool_sensor=noisy)
    sims = [SimCore(scenario) for _ in range(2)]
    handle_a, tool_a = _readings(sims[0])
    handle_b, tool_b = _readings(sims[1])
    np.testing.assert_array_equal(handle_a, handle_b)  # same seed: same noise
    np.testing.assert_array_equal(tool_a, tool_b)
    other = SimCore(scenario.model_copy(update={"seed": 1}))
    assert not np.array_equal(_readings(other)[1], tool_a)
    # The two sensors' noise is not the same draw (their true wrenches differ by the load only).
    noise_handle = (
        handle_a - _readings(SimCore(scenario.model_copy(update={"handle_sensor": QUIET})))[0]
    )
    noise_tool = tool_a - _readings(SimCore(scenario.model_copy(update={"tool_sensor": QUIET})))[1]
    assert not np.allclose(noise_handle, noise_tool)


def test_rate_is_samples_per_second():
    scenario = Scenario(surface=Surface(type="none"))
    sim = SimCore(scenario)
    stamps = {Sensor.HANDLE: [], Sensor.TOOL: []}
    while sim.time < 1.0 - 1e-9:
        for raw in sim.step_tick(np.zeros(6)).raw:
            stamps[raw.sensor].append(raw.stamp)
    for sensor in Sensor:
        assert len(stamps[sensor]) == 200  # samples in (0, 1] s at 200 Hz
        np.testing.assert_allclose(np.diff(stamps[sensor]), 0.005, atol=1e-12)


def test_steps_per_sample_rounding():
    assert steps_per_sample(200.0, 0.001) == 5
    assert steps_per_sample(300.0, 0.001) == 3  # 333 Hz: the nearest whole number of steps
    assert steps_per_sample(5000.0, 0.001) == 1  # never faster than the physics
    sensor = _simulator(SensorModel(rate_hz=300.0))
    assert sensor.rate_hz == pytest.approx(1000.0 / 3.0)
    with pytest.raises(ParameterError):
        steps_per_sample(0.0, 0.001)


def test_saturation_clips_and_flags():
    spec = SensorSpec(force_range=10.0, torque_range=1.0)
    sensor = _simulator(QUIET, spec)
    reading, saturated = sensor.measure([12.0, -3.0, 0.0, 0.0, -1.5, 0.2], 0.0)
    assert saturated
    np.testing.assert_array_equal(reading, [10.0, -3.0, 0.0, 0.0, -1.0, 0.2])
    reading, saturated = sensor.measure([9.99, -10.0, 0.0, 1.0, -0.5, 0.2], 0.0)
    assert not saturated
    with pytest.raises(ShapeError):
        sensor.measure([1.0, 2.0], 0.0)
    # In the sim: a 3.9 N tool on a 1 N sensor.
    tiny = ToolDescription(tool_sensor=SensorSpec(force_range=1.0))
    sim = SimCore(Scenario(tool=tiny, surface=Surface(type="none")))
    by_sensor = {raw.sensor: raw for raw in sim.initial_output().raw}
    assert by_sensor[Sensor.TOOL].saturated
    assert max(abs(x) for x in by_sensor[Sensor.TOOL].wrench[:3]) == 1.0
    assert not by_sensor[Sensor.HANDLE].saturated


def test_drift_is_linear_in_time():
    model = SensorModel(
        noise_force=0.0,
        noise_torque=0.0,
        offset=(0.3, -0.2, 0.1, 0.01, 0.0, -0.02),
        drift_rate=(0.05, 0.0, -0.02, 0.001, -0.002, 0.0),
    )
    scenario = Scenario(surface=Surface(type="none"), tool_sensor=model, handle_sensor=QUIET)
    drifting, still = SimCore(scenario), SimCore(scenario.model_copy(update={"tool_sensor": QUIET}))
    stamps, differences = [], []
    for _ in range(60):
        raws_a, raws_b = drifting.step_tick(np.zeros(6)).raw, still.step_tick(np.zeros(6)).raw
        for a, b in zip(raws_a, raws_b, strict=True):
            if a.sensor == Sensor.TOOL:
                stamps.append(a.stamp)
                differences.append(np.array(a.wrench) - np.array(b.wrench))
    t = np.array(stamps)
    expected = np.array(model.offset) + np.outer(t, model.drift_rate)
    np.testing.assert_allclose(np.array(differences), expected, atol=1e-12)

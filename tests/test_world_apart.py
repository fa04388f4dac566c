"""The sim's world is not the services' model: a rig that departs from its description, sensors
with gain, cross-talk, resolution and drift that runs on, an arm that lags speedJ, a surface
with its own stiffness and stick-slip; and no service is ever told any of it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from comanip.services.experiments.calibration import calibrate_in_world
from comanip.services.experiments.runner import service_settings
from comanip.services.lab.scenario_io import EXPERIMENTS, default_scenarios
from comanip.services.sim.core import SimCore
from comanip.services.sim.sensors import SensorSimulator, sensitivity, true_tool_params

from comanip.errors import ParameterError
from comanip.keys import Sensor
from comanip.scenario import Arm, MountError, Rig, Scenario, SensorModel, true_tool, world_deviation
from comanip.scenario_surface import Surface
from comanip.scenario_toml import parse_scenario
from comanip.tool import SensorSpec, ToolDescription

QUIET = SensorModel(noise_force=0.0, noise_torque=0.0)


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_default_world_differs_from_its_description(experiment: str) -> None:
    for scenario in default_scenarios(experiment):  # type: ignore[arg-type]
        deviation = world_deviation(scenario)
        for kind in ("tool_mass_pct", "tool_length_mm", "spring_stiffness_pct"):
            assert deviation[kind] != 0.0, (scenario.name, kind)
        assert deviation["tool_sensor_mount_deg"] > 0.1
        assert deviation["tool_sensor_gain_pct"] > 0.0
        assert deviation["speedj_lag_ms"] > 0.0


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_no_service_is_told_the_world(experiment: str, tmp_path: Path) -> None:
    """The services' settings hold the nominal description and the task, nothing of the
    world: not the true masses, length, stiffness or mounts, not the rig, the arm, the
    sensors' errors, the surface or the person."""
    for scenario in default_scenarios(experiment):  # type: ignore[arg-type]
        settings = service_settings(scenario, tmp_path / "params.json")
        services = {name: value for name, value in settings.items() if name != "sim"}
        text = json.dumps(services)
        world = true_tool(scenario.tool, scenario.rig)
        for value in (world.tool_mass, world.tool_length, world.spring_stiffness):
            assert repr(value) not in text
        for key in ("rig", "arm", "surface", "operator", "gain_error", "cross_talk", "friction"):
            assert f'"{key}"' not in text
        nominal = scenario.tool.model_dump(mode="json")
        assert services["controller"]["control"]["tool"] == nominal
        assert services["safety"]["safety"]["tool"] == nominal
        assert services["sensor_io"]["sensors"]["tool"] == nominal


def test_the_true_rig_applies_each_error_to_the_description() -> None:
    nominal = ToolDescription.default()
    rig = Rig(
        tool_mass_rel=0.2,
        tool_length_offset=0.003,
        spring_stiffness_rel=-0.15,
        tool_sensor_mount=MountError(xyz=(0.001, 0.0, 0.0), rpy_deg=(0.5, 0.0, 0.0)),
    )
    world = true_tool(nominal, rig)
    assert world.tool_mass == pytest.approx(1.2 * nominal.tool_mass)
    assert world.tool_length == pytest.approx(nominal.tool_length + 0.003)
    assert world.spring_stiffness == pytest.approx(0.85 * nominal.spring_stiffness)
    z_nominal = nominal.tool_sensor_mount.rotation()[:, 2]
    z_world = world.tool_sensor_mount.rotation()[:, 2]
    assert math.degrees(math.acos(float(z_nominal @ z_world))) == pytest.approx(0.5, abs=1e-9)
    shift = world.tool_sensor_mount.translation() - nominal.tool_sensor_mount.translation()
    np.testing.assert_allclose(shift, [0.001, 0.0, 0.0], atol=1e-15)


def test_a_world_outside_physical_sense_names_its_field() -> None:
    for text, field in (
        ("[rig]\ntool_mass_rel = 0.6\n", "rig.tool_mass_rel"),
        ("[surface]\nfriction = -0.1\n", "surface.friction"),
        ("[tool]\ntool_mass = -0.4\n", "tool.tool_mass"),
        ("[surface]\nfriction = 0.2\nfriction_static = 0.1\n", "surface"),
        ("[tool_sensor]\ngain_error = [0.6, 0, 0, 0, 0, 0]\n", "tool_sensor"),
    ):
        with pytest.raises(ParameterError, match=field.replace(".", r"\.")):
            parse_scenario(text, "world.toml")


def test_a_sensor_reads_gain_cross_talk_offset_drift_and_resolution() -> None:
    """raw = quantise(C true + offset + drift (t0 + t)), C with cross-talk in fractions of full
    scale; closed form against one noiseless sample."""
    model = SensorModel(
        offset=(0.5, -0.2, 1.0, 0.01, 0.0, -0.02),
        drift_rate=(1e-3, 0.0, -2e-3, 0.0, 1e-5, 0.0),
        noise_force=0.0,
        noise_torque=0.0,
        gain_error=(0.01, -0.02, 0.0, 0.0, 0.03, 0.0),
        cross_talk=tuple(
            tuple(0.005 if (i, j) == (3, 0) else 0.0 for j in range(6)) for i in range(6)
        ),  # type: ignore[arg-type]
        resolution_force=0.01,
        resolution_torque=0.001,
    )
    spec = SensorSpec(force_range=200.0, torque_range=10.0)
    sensor = SensorSimulator(Sensor.TOOL, model, spec, 0.001, np.random.default_rng(0), 100.0)
    true = np.array([10.0, -4.0, 6.0, 0.2, -0.1, 0.05])
    reading, saturated = sensor.measure(true, 20.0)
    C = sensitivity(model, spec)
    assert C[3, 0] == pytest.approx(0.005 * 10.0 / 200.0)  # a full-scale Fx reads 0.5 % of Tx's
    expected = C @ true + np.array(model.offset) + np.array(model.drift_rate) * 120.0
    steps = np.array([0.01] * 3 + [0.001] * 3)
    np.testing.assert_allclose(reading, steps * np.round(expected / steps), atol=1e-12)
    assert np.all(np.abs(reading - expected) <= steps / 2 + 1e-12)
    assert not saturated


def test_speedj_acts_after_its_delay_through_its_lag() -> None:
    """A step command: nothing moves before the delay; then the reference follows a first-order
    lag (63 % one time constant later), far below the acceleration limit."""
    arm = Arm(speedj_delay_s=0.004, speedj_time_constant_s=0.02)
    scenario = Scenario(
        surface=Surface(type="none"), handle_sensor=QUIET, tool_sensor=QUIET, arm=arm
    )
    sim = SimCore(scenario, accel_limit=100.0, settle_s=0.0)
    command = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.1])
    v = []
    for _ in range(8):  # 64 ms at 125 Hz
        sim.step_tick(command)
        v.append(sim.v_ref[5])
    # After tick k (8 ms each) the reference has had 8k − 4 steps of lag: 1 − exp(−t/τ).
    for k, value in enumerate(v, start=1):
        t = 0.008 * k - 0.004
        expected = 0.1 * (1.0 - (1.0 / (1.0 + 0.001 / 0.02)) ** round(t / 0.001))
        assert value == pytest.approx(expected, rel=1e-9)


def test_a_heavier_tool_in_the_world_is_tracked_by_the_identified_parameters(
    tmp_path: Path,
) -> None:
    """The world's tool 20 % heavier than its description: the calibration every run starts
    with finds the world's load (within 0.5 %, 1 mm), not the description's."""
    base = default_scenarios("contact")[0]
    scenario = base.model_copy(update={"rig": base.rig.model_copy(update={"tool_mass_rel": 0.2})})
    result = calibrate_in_world(scenario, tmp_path)
    fit = result.calibration.fits[Sensor.TOOL.value].params
    truth = true_tool_params(true_tool(scenario.tool, scenario.rig), scenario.tool_sensor, 0.0)
    assert pytest.approx(1.2 * scenario.tool.weight_N) == truth.G
    assert abs(fit.G - truth.G) / truth.G < 0.005
    assert float(np.linalg.norm(fit.r - truth.r)) < 1e-3
    assert result.clock_end_s > 10.0  # the run's drift starts where this ended

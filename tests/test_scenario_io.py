"""Tests of the experiments' default scenarios, their TOML form and docs/scenarios.md."""

from __future__ import annotations

import math
import pathlib
import tomllib
from typing import Any

import numpy as np
import pytest
from comanip.services.lab import scenario_io
from comanip.services.lab.metrics import DEFAULT_MARGIN_OUT_M
from comanip.services.lab.scenario_docs import (
    GENERATED_BLOCKS,
    generated_block,
    scenario_fields,
    update_docs,
)
from comanip.services.lab.scenario_io import (
    EXPERIMENTS,
    START_CONTACT_POINT,
    default_scenario,
    default_scenarios,
)
from pydantic import BaseModel

from comanip.errors import ParameterError
from comanip.regions import Annulus
from comanip.scenario import Q_START, Scenario
from comanip.scenario_toml import dump_scenario, load_scenario, parse_scenario, save_scenario

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "scenarios.md"
ALL_DEFAULTS = [s for name in EXPERIMENTS for s in default_scenarios(name)]


@pytest.mark.parametrize("scenario", ALL_DEFAULTS, ids=[s.name for s in ALL_DEFAULTS])
def test_toml_round_trip_of_every_default(scenario: Scenario, tmp_path: pathlib.Path) -> None:
    text = dump_scenario(scenario)
    assert parse_scenario(text) == scenario
    assert load_scenario(save_scenario(scenario, tmp_path / "a" / "run.toml")) == scenario


def test_none_fields_are_left_out_of_the_toml() -> None:
    scenario = default_scenario("compensation")
    assert scenario.operator.centre is None and scenario.task.region.centre is None
    data = tomllib.loads(dump_scenario(scenario))
    assert "centre" not in data["operator"]
    assert "centre" not in data["task"]["region"]
    assert data["operator"]["path"] == "none"


def test_load_errors_name_the_file_and_the_field(tmp_path: pathlib.Path) -> None:
    data = dump_scenario(default_scenario("contact"))
    bad_value = tmp_path / "bad_value.toml"
    bad_value.write_text(data.replace("angle_deg = 0.0", "angle_deg = 75.0"))
    with pytest.raises(ParameterError, match=r"(?s)bad_value\.toml.*surface\.angle_deg") as info:
        load_scenario(bad_value)
    assert "less than or equal to 60" in str(info.value)
    typo = tmp_path / "typo.toml"
    typo.write_text(data.replace("[surface]", "[surface]\nfriciton = 0.2"))
    with pytest.raises(ParameterError, match=r"(?s)typo\.toml.*surface\.friciton"):
        load_scenario(typo)
    not_toml = tmp_path / "broken.toml"
    not_toml.write_text("duration_s = = 3\n")
    with pytest.raises(ParameterError, match=r"broken\.toml: not valid TOML"):
        load_scenario(not_toml)
    with pytest.raises(FileNotFoundError):
        load_scenario(tmp_path / "missing.toml")


def test_unknown_experiment_is_rejected() -> None:
    with pytest.raises(ParameterError, match="unknown experiment"):
        default_scenarios("exp5")  # type: ignore[arg-type]


def test_start_contact_point_is_the_models_tool_tip() -> None:
    from comanip.model import RobotModel

    model = RobotModel.from_urdf(default_scenario("contact").tool)
    kinematics = model.forward(np.array(Q_START))
    np.testing.assert_allclose(kinematics.y, START_CONTACT_POINT, atol=1e-6)
    np.testing.assert_allclose(kinematics.T_world_S2[:3, 2], [0.0, 0.0, -1.0], atol=1e-9)


def test_sensor_defaults_from_the_datasheet_with_distinct_offsets() -> None:
    scenario = default_scenario("compensation")
    tool, handle = scenario.tool_sensor, scenario.handle_sensor
    # ATI Mini45 SI-145-5: resolution 1/16 N and 1/752 N·m, read as ±2σ, not a figure chosen
    # so that the paper's RMS (0.02 N, 0.001 N·m) is reachable: here it is not, on force.
    assert tool.noise_force == pytest.approx(1.0 / 32.0)
    assert tool.noise_torque == pytest.approx(1.0 / 1504.0)
    assert tool.noise_force > scenario_io.PAPER_TOOL_NOISE_FORCE_N
    assert tool.resolution_force == pytest.approx(145.0 / 2**15)
    for sensor in (tool, handle):
        assert all(v != 0.0 for v in sensor.offset)
        assert all(v != 0.0 for v in sensor.drift_rate)
    assert all(a != b for a, b in zip(tool.offset, handle.offset, strict=True))
    assert scenario.surface.type == "none" and scenario.operator.path == "none"
    assert all(s.tool_sensor == tool for s in ALL_DEFAULTS)


def test_contact_default_geometry() -> None:
    s = default_scenario("contact")
    assert s.misalignment_deg == 19.0
    assert s.task.approach and s.task.force_setpoint == 6.0 and s.task.theta_r_deg == 0.0
    assert s.operator.path == "none"
    assert s.surface.type == "plane" and s.surface.angle_deg == 0.0
    gap = START_CONTACT_POINT[2] - s.surface.position[2]
    assert gap == pytest.approx(0.025)


def test_guiding_paths_start_at_the_tool_and_fit_the_run() -> None:
    """The person traces the paths from the real tip (anchored at the start, so a tool longer
    than drawn moves them with it) and holds its height in free space."""
    from comanip.services.sim.operator import Operator

    circle, line = default_scenarios("guiding")
    assert default_scenario("guiding") == circle
    for s in (circle, line):
        assert s.surface.type == "none"
        assert s.operator.vertical
    nominal = np.array(START_CONTACT_POINT)
    for tip in (nominal, nominal + np.array([0.0, 0.0, 0.003])):
        for s in (circle, line):
            hand = Operator(s.operator, tip_start=tip, grip_start=tip)
            np.testing.assert_allclose(hand.path(0.0).position, tip, atol=1e-12)
    op = circle.operator
    assert op.path == "circle" and op.anchor == "start" and op.centre is not None
    assert np.linalg.norm(np.array(op.centre)[:2]) == pytest.approx(op.radius)
    assert op.centre[2] == 0.0
    lap_s = 2.0 * math.pi * op.radius / op.speed
    assert op.start_s + lap_s + 1.0 < circle.duration_s  # a whole lap and a second to spare
    op = line.operator
    assert op.path == "line" and op.centre is None  # from the start contact point
    assert op.start_s + op.length / op.speed + 1.0 < line.duration_s


def _back_and_forth(s: Scenario, t: np.ndarray) -> np.ndarray:
    """The target as the sim moves it (its own Operator), at sim times t."""
    from comanip.services.sim.operator import Operator

    start = np.array(START_CONTACT_POINT)
    hand = Operator(s.operator, tip_start=start, grip_start=start)
    return np.asarray(hand.path_many(t).position)


def test_multi_default_starts_midway_and_crosses_each_boundary_six_times() -> None:
    s = default_scenario("multi")
    region = s.task.region
    assert region.type == "annulus" and region.centre is not None
    annulus = Annulus(
        axis_point=region.centre, axis_direction=region.axis, r_in=region.r_in, r_out=region.r_out
    )
    start = np.array(START_CONTACT_POINT)
    half_width = 0.5 * (region.r_out - region.r_in)
    assert annulus.signed_distance(start) == pytest.approx(-half_width)
    assert s.surface.angle_deg == 15.0 and s.task.approach and s.task.theta_r_deg == 0.0
    # The plane passes below the tip (the tool must approach it).
    n = np.array([math.sin(math.radians(15.0)), 0.0, math.cos(math.radians(15.0))])
    assert 0.0 < (start - np.array(s.surface.position)) @ n < 0.01
    # The target overshoots the boundary at every turn: six episodes with d > 0, and is far inside
    # when the run ends.
    t = np.arange(0.0, s.duration_s, 0.01)
    d = np.array([annulus.signed_distance(p) for p in _back_and_forth(s, t)])
    outside = d > 0.0
    entries = np.count_nonzero(outside[1:] & ~outside[:-1])
    assert entries == 6
    assert annulus.signed_distance(_back_and_forth(s, np.array([s.duration_s]))[0]) < (
        -DEFAULT_MARGIN_OUT_M
    )


def _walk_model(model: type[BaseModel], prefix: str = "") -> list[str]:
    """Every dotted field path of a pydantic model, by its own annotations."""
    paths = []
    for name, info in model.model_fields.items():
        paths.append(prefix + name)
        annotation: Any = info.annotation
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            paths.extend(_walk_model(annotation, f"{prefix}{name}."))
    return paths


def test_field_table_lists_every_field_once() -> None:
    rows = scenario_fields()
    paths = [row.path for row in rows]
    assert paths == _walk_model(Scenario)
    assert len(set(paths)) == len(paths)
    by_path = {row.path: row for row in rows}
    assert by_path["surface.angle_deg"].unit == "deg"
    assert by_path["surface.angle_deg"].valid == "≥ -60, ≤ 60"
    assert by_path["tool.handle_sensor_mount.rpy"].default == "[0, 1.5708, 0]"  # parent's default
    assert by_path["operator.centre"].type == "float[3] or none"
    assert by_path["surface.type"].type.startswith("one of `plane`")


def test_docs_generated_blocks_are_current() -> None:
    text = DOC.read_text(encoding="utf-8")
    for block, generate in GENERATED_BLOCKS.items():
        assert generated_block(text, block) == generate(), (
            f"docs/scenarios.md is stale ({block}); run "
            "python -m comanip.services.lab.scenario_docs --write-docs docs/scenarios.md"
        )
    assert update_docs(text) == text
    for path in _walk_model(Scenario):
        assert f"`{path}`" in text, path
    with pytest.raises(ParameterError, match="no generated block"):
        generated_block("no markers here", "scenario-fields")

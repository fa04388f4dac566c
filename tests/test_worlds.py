"""Worlds drawn within tolerances: reproducible by seed, within bounds, bad bounds refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from comanip.services.lab.scenario_io import EXPERIMENTS, default_scenario, default_scenarios
from comanip.services.lab.world_tolerances import WorldTolerances
from comanip.services.lab.worlds import (
    CONTACT_TIMECONST_STEPS,
    WORLD_SEED_STRIDE,
    draw_world,
    resolving_physics_dt,
    world_seed,
    world_summary,
)
from comanip.services.sim import surface as sim_surface
from pydantic import ValidationError

from comanip.errors import ParameterError
from comanip.scenario import MountError, Scenario, SensorModel
from comanip.scenario_toml import dump_scenario, parse_scenario

SEEDS = range(200)
MM = 1e-3
#: Round-off allowed on a bound: a value drawn in [−b, b] and scaled from mm to m.
SLACK = 1e-12


def _within(value: float, bound: float) -> bool:
    return abs(value) <= bound * (1.0 + SLACK)


def _in_range(value: float, bounds: tuple[float, float]) -> bool:
    lo, hi = bounds
    return lo * (1.0 - SLACK) - SLACK <= value <= hi * (1.0 + SLACK) + SLACK


def test_the_same_seed_gives_the_same_world_and_another_seed_another() -> None:
    base = default_scenario("contact")
    tolerances = WorldTolerances()
    first = draw_world(base, tolerances, 1001)
    assert draw_world(base, tolerances, 1001) == first
    assert dump_scenario(draw_world(base, tolerances, 1001)) == dump_scenario(first)
    other = draw_world(base, tolerances, 1002)
    assert other != first
    assert other.rig != first.rig
    assert other.tool_sensor != first.tool_sensor
    assert other.surface.stiffness != first.surface.stiffness


def test_a_world_survives_its_toml() -> None:
    world = draw_world(default_scenario("multi"), WorldTolerances(), 7)
    assert parse_scenario(dump_scenario(world)) == world


def test_the_nominal_model_the_task_the_operator_and_the_geometry_are_the_bases() -> None:
    for name in EXPERIMENTS:
        for base in default_scenarios(name):
            world = draw_world(base, WorldTolerances(), 3)
            assert world.tool == base.tool
            assert world.task == base.task
            assert world.operator == base.operator
            assert (world.q0, world.misalignment_deg, world.duration_s) == (
                base.q0,
                base.misalignment_deg,
                base.duration_s,
            )
            keep = {"type", "position", "angle_deg", "tilt_axis", "radius", "damping"}
            assert world.surface.model_dump(include=keep) == base.surface.model_dump(include=keep)
            assert world.seed == 3
            if base.surface.type == "none":
                assert world.surface == base.surface


def test_the_circle_and_the_line_of_guiding_share_their_world() -> None:
    circle, line = default_scenarios("guiding")
    a, b = (draw_world(s, WorldTolerances(), 42) for s in (circle, line))
    assert (a.rig, a.arm, a.tool_sensor, a.handle_sensor) == (
        b.rig,
        b.arm,
        b.tool_sensor,
        b.handle_sensor,
    )


def _check_sensor(drawn: SensorModel, base: SensorModel, t: WorldTolerances) -> None:
    force, torque = drawn.offset[:3], drawn.offset[3:]
    assert all(_within(v, t.offset_force_N) for v in force)
    assert all(_within(v, t.offset_torque_Nm) for v in torque)
    assert all(_within(v, t.drift_force_N_s) for v in drawn.drift_rate[:3])
    assert all(_within(v, t.drift_torque_Nm_s) for v in drawn.drift_rate[3:])
    assert all(_within(v, t.gain_error) for v in drawn.gain_error)
    C = np.array(drawn.cross_talk)
    assert np.all(np.abs(C) <= t.cross_talk) and np.all(np.diag(C) == 0.0)
    scale_f = drawn.noise_force / base.noise_force
    assert _in_range(scale_f, t.noise_scale)
    assert math.isclose(drawn.noise_torque / base.noise_torque, scale_f, rel_tol=1e-12)
    assert (drawn.rate_hz, drawn.resolution_force, drawn.resolution_torque) == (
        base.rate_hz,
        base.resolution_force,
        base.resolution_torque,
    )


def _check_mount(mount: MountError, offset_mm: float, rotation_deg: float) -> None:
    assert all(_within(v, offset_mm * MM) for v in mount.xyz)
    assert all(_within(v, rotation_deg) for v in mount.rpy_deg)


def _check_world(world: Scenario, base: Scenario, t: WorldTolerances) -> None:
    rig, arm, surface = world.rig, world.arm, world.surface
    assert _within(rig.tool_mass_rel, t.mass_rel) and _within(rig.handle_mass_rel, t.mass_rel)
    for offset in (rig.tool_com_offset, rig.handle_com_offset):
        assert all(_within(v, t.com_offset_mm * MM) for v in offset)
    assert _within(rig.tool_length_offset, t.tool_length_mm * MM)
    assert _within(rig.spring_stiffness_rel, t.spring_stiffness_rel)
    assert _in_range(rig.spring_damping_ratio, t.spring_damping_ratio)
    _check_mount(rig.tool_sensor_mount, t.tool_sensor_mount_mm, t.tool_sensor_mount_deg)
    _check_mount(rig.handle_sensor_mount, t.handle_sensor_mount_mm, t.handle_sensor_mount_deg)
    assert _in_range(1000.0 * arm.speedj_delay_s, t.speedj_delay_ms)
    assert _in_range(1000.0 * arm.speedj_time_constant_s, t.speedj_lag_ms)
    _check_sensor(world.tool_sensor, base.tool_sensor, t)
    _check_sensor(world.handle_sensor, base.handle_sensor, t)
    if surface.type == "none":
        return
    assert surface.stiffness is not None
    assert _in_range(surface.stiffness, t.surface_stiffness_N_m)
    assert _in_range(surface.friction, t.friction_kinetic)
    assert _in_range(surface.mu_static / surface.friction, t.friction_static_ratio)


def test_every_drawn_value_is_within_its_tolerance_over_200_seeds() -> None:
    base = default_scenario("multi")
    for tolerances in (WorldTolerances(), WorldTolerances(mass_rel=0.5, gain_error=0.5)):
        for seed in SEEDS:
            _check_world(draw_world(base, tolerances, seed), base, tolerances)


def test_the_default_lab_worlds_are_worlds_the_tolerances_can_draw() -> None:
    """The one lab of scenario_io is inside the tolerances: they are no tighter than it."""
    for name in EXPERIMENTS:
        for base in default_scenarios(name):
            _check_world(base, base, WorldTolerances())


def test_the_draws_fill_their_tolerances() -> None:
    """Uniform, not stuck at the nominal: over 200 seeds the extremes reach most of each bound."""
    base = default_scenario("contact")
    t = WorldTolerances()
    worlds = [draw_world(base, t, seed) for seed in SEEDS]
    masses = np.array([w.rig.tool_mass_rel for w in worlds])
    assert masses.max() > 0.9 * t.mass_rel and masses.min() < -0.9 * t.mass_rel
    stiffness = np.array([w.surface.stiffness for w in worlds], dtype=float)
    span = t.surface_stiffness_N_m[1] - t.surface_stiffness_N_m[0]
    assert stiffness.max() > t.surface_stiffness_N_m[1] - 0.1 * span
    assert stiffness.min() < t.surface_stiffness_N_m[0] + 0.1 * span
    # Draws of different kinds are not the same numbers reused.
    lengths = np.array([w.rig.tool_length_offset for w in worlds]) / (t.tool_length_mm * MM)
    assert abs(np.corrcoef(masses / t.mass_rel, lengths)[0, 1]) < 0.3


def test_zero_tolerances_give_the_nominal_rig_and_the_bases_noise() -> None:
    base = default_scenario("contact")
    zero = WorldTolerances(
        mass_rel=0.0,
        com_offset_mm=0.0,
        tool_length_mm=0.0,
        spring_stiffness_rel=0.0,
        spring_damping_ratio=(0.3, 0.3),
        tool_sensor_mount_mm=0.0,
        tool_sensor_mount_deg=0.0,
        handle_sensor_mount_mm=0.0,
        handle_sensor_mount_deg=0.0,
        gain_error=0.0,
        cross_talk=0.0,
        noise_scale=(1.0, 1.0),
    )
    world = draw_world(base, zero, 5)
    assert world.rig.tool_mass_rel == 0.0 and world.rig.tool_com_offset == (0.0, 0.0, 0.0)
    assert world.rig.spring_damping_ratio == 0.3
    assert world.tool_sensor.noise_force == base.tool_sensor.noise_force
    assert world.tool_sensor.gain_error == (0.0,) * 6


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("mass_rel", 0.6),
        ("spring_stiffness_rel", 0.51),
        ("gain_error", 0.7),
        ("cross_talk", 0.55),
        ("mass_rel", -0.1),
        ("noise_scale", (0.4, 1.0)),
        ("noise_scale", (1.0, 1.6)),
        ("friction_static_ratio", (1.0, 1.6)),
        ("friction_static_ratio", (0.9, 1.2)),
        ("spring_damping_ratio", (0.5, 0.1)),
        ("spring_damping_ratio", (0.0, 0.5)),
        ("surface_stiffness_N_m", (0.0, 1e5)),
        ("speedj_delay_ms", (0.0, 60.0)),
        ("tool_length_mm", 25.0),
        ("com_offset_mm", 60.0),
        ("tool_sensor_mount_mm", 11.0),
        ("handle_sensor_mount_deg", 12.0),
        ("offset_force_N", -1.0),
    ],
)
def test_bad_tolerances_are_rejected_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(ValidationError, match=field):
        WorldTolerances.model_validate({field: value})


def test_a_tolerance_over_50_percent_says_so() -> None:
    with pytest.raises(ValidationError, match="over 50%"):
        WorldTolerances(mass_rel=0.6)


def test_unknown_tolerances_are_rejected() -> None:
    with pytest.raises(ValidationError, match="mass_rell"):
        WorldTolerances.model_validate({"mass_rell": 0.1})


def test_world_seeds_follow_the_documented_scheme() -> None:
    assert world_seed(1, 0) == 1000 and world_seed(1, 19) == 1019 and world_seed(0, 3) == 3
    seeds = {world_seed(s, k) for s in range(5) for k in range(WORLD_SEED_STRIDE)}
    assert len(seeds) == 5 * WORLD_SEED_STRIDE
    for seed, index in ((-1, 0), (0, -1), (0, WORLD_SEED_STRIDE)):
        with pytest.raises(ParameterError):
            world_seed(seed, index)
    with pytest.raises(ParameterError):
        draw_world(default_scenario("contact"), WorldTolerances(), -1)


def test_the_world_summary_names_the_material_and_the_noise() -> None:
    world = draw_world(default_scenario("contact"), WorldTolerances(), 11)
    summary = world_summary(world)
    assert summary["surface_stiffness_N_m"] == world.surface.stiffness
    assert summary["friction_static"] == world.surface.mu_static
    assert summary["tool_noise_force_N"] == world.tool_sensor.noise_force
    free = world_summary(draw_world(default_scenario("compensation"), WorldTolerances(), 11))
    assert free["surface_stiffness_N_m"] is None


def test_the_physics_step_resolves_the_contact_closed_form() -> None:
    # √(0.4 / 1e5) = 2 ms = 2 steps of 1 ms: resolved as it is.
    assert resolving_physics_dt(0.001, 1e5, 0.4) == 0.001
    assert resolving_physics_dt(0.001, 1.2e5, 0.4) == 0.0005
    assert resolving_physics_dt(0.001, 4.1e5, 0.4) == 0.00025
    assert resolving_physics_dt(0.002, 5e4, 0.4) == 0.001


def test_the_worlds_rule_is_the_sims() -> None:
    assert CONTACT_TIMECONST_STEPS == sim_surface.CONTACT_TIMECONST_STEPS


def test_a_stiff_surface_gets_the_coarsest_step_that_resolves_it() -> None:
    base = default_scenario("contact")
    refined = 0
    for seed in SEEDS:
        world = draw_world(base, WorldTolerances(), seed)
        assert world.surface.stiffness is not None
        mass = base.tool.tool_mass * (1.0 + world.rig.tool_mass_rel)
        time_constant = math.sqrt(mass / world.surface.stiffness)
        halvings = math.log2(base.physics_dt / world.physics_dt)
        assert halvings == round(halvings) >= 0
        assert time_constant >= CONTACT_TIMECONST_STEPS * world.physics_dt
        if world.physics_dt < base.physics_dt:
            refined += 1
            assert time_constant < CONTACT_TIMECONST_STEPS * 2.0 * world.physics_dt
    assert 0 < refined < len(SEEDS)
    free = default_scenario("guiding")
    assert all(
        draw_world(free, WorldTolerances(), seed).physics_dt == free.physics_dt for seed in SEEDS
    )

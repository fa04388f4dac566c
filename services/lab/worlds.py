"""Many worlds for one experiment: how a lab's rigs, sensors, arms and surfaces differ.

A default scenario (:mod:`comanip.services.lab.scenario_io`) is *one* lab's world. Whether the
controller holds its figures depends on that world, so the robustness study
(``comanip experiment NAME --worlds N``) draws many: :class:`WorldTolerances` bounds each kind
of error of the real set-up against the nominal description the services are given, and
:func:`draw_world` draws one world uniformly within them from a seed.

What a drawn world keeps from its base scenario: the nominal ``tool`` (what the services are
configured with), the ``task``, the operator's path, the initial pose and misalignment, and the
surface's geometry (the experiment's set-up). What it draws: the rig (masses, centres of mass,
tool length, spring, both sensors' mounts), the arm's speedJ delay and lag, each sensor's
offset, drift, noise, gain error and cross-talk, and the surface's material (stiffness,
kinetic friction, static over kinetic friction). The scenario's ``seed`` (sensor noise) is the
world's seed, so one seed is one reproducible world, noise included.

The tolerances are those of ``docs/scenarios.md`` ("Robustness over worlds"), each with its
reason in its field's description.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from comanip.errors import ParameterError
from comanip.scenario import Arm, MountError, Rig, Scenario, SensorModel, Vector3
from comanip.scenario_surface import Surface

from .world_tolerances import Range, WorldTolerances

#: World k of a study with seed S has the seed S · WORLD_SEED_STRIDE + k: studies with
#: different seeds never share a world as long as they have fewer worlds than the stride.
WORLD_SEED_STRIDE = 1000

#: A contact is resolved by the sim when its time constant √(m/k) (true tool mass m, surface
#: stiffness k) spans at least this many physics steps: MuJoCo's guideline for solref, the
#: sim's own ``CONTACT_TIMECONST_STEPS`` (a test keeps the two equal). A stiffer surface at a
#: coarser step chatters numerically: the tip leaves and hits the surface every few steps, which
#: no real plate does.
CONTACT_TIMECONST_STEPS = 2.0


def resolving_physics_dt(physics_dt: float, stiffness: float, mass: float) -> float:
    """The physics step that resolves a contact: ``physics_dt`` halved until the contact's time
    constant √(mass / stiffness) spans :data:`CONTACT_TIMECONST_STEPS` steps (halving keeps it
    a divisor of every period the base step divides).

    Args:
        physics_dt: The base scenario's step [s].
        stiffness: Contact stiffness of the surface [N/m], > 0.
        mass: The true tool mass on the contact [kg], > 0.

    Returns:
        The step [s], ≤ ``physics_dt``.
    """
    time_constant = math.sqrt(mass / stiffness)
    while time_constant < CONTACT_TIMECONST_STEPS * physics_dt:
        physics_dt /= 2.0
    return physics_dt


def world_seed(seed: int, index: int) -> int:
    """The seed of world ``index`` of a study seeded ``seed``: ``seed · 1000 + index``.

    Raises:
        ParameterError: If ``seed`` is negative or ``index`` is outside [0, 1000).
    """
    if seed < 0:
        raise ParameterError(f"seed {seed}: must be ≥ 0")
    if not 0 <= index < WORLD_SEED_STRIDE:
        raise ParameterError(
            f"world index {index}: must be in [0, {WORLD_SEED_STRIDE}) so that studies with "
            "different seeds share no world"
        )
    return seed * WORLD_SEED_STRIDE + index


def _vector3(values: Any) -> Vector3:
    x, y, z = (float(v) for v in values)
    return (x, y, z)


class _Draw:
    """Uniform draws from one generator, in the order they are called."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def symmetric(self, bound: float) -> float:
        return float(self.rng.uniform(-bound, bound))

    def vector(self, bound: float) -> Vector3:
        return _vector3(self.rng.uniform(-bound, bound, 3))

    def within(self, bounds: Range) -> float:
        return float(self.rng.uniform(bounds[0], bounds[1]))


def _draw_sensor(draw: _Draw, base: SensorModel, tolerances: WorldTolerances) -> SensorModel:
    force, torque = tolerances.offset_force_N, tolerances.offset_torque_Nm
    offset = (*draw.vector(force), *draw.vector(torque))
    drift = (
        *draw.vector(tolerances.drift_force_N_s),
        *draw.vector(tolerances.drift_torque_Nm_s),
    )
    gain = tuple(draw.symmetric(tolerances.gain_error) for _ in range(6))
    C = draw.rng.uniform(-tolerances.cross_talk, tolerances.cross_talk, (6, 6))
    np.fill_diagonal(C, 0.0)
    scale = draw.within(tolerances.noise_scale)
    fields = base.model_dump()
    fields.update(
        offset=offset,
        drift_rate=drift,
        gain_error=gain,
        cross_talk=tuple(tuple(float(v) for v in row) for row in C),
        noise_force=base.noise_force * scale,
        noise_torque=base.noise_torque * scale,
    )
    return SensorModel.model_validate(fields)


def draw_world(base: Scenario, tolerances: WorldTolerances, seed: int) -> Scenario:
    """The base scenario in a world drawn uniformly within the tolerances.

    The same seed gives the same world (numpy's ``default_rng``; the values are drawn in a fixed
    order whatever the base, so the circle and the line of guiding share their world). The
    nominal ``tool``, the ``task``, the operator, the pose and the surface's geometry are the
    base's; the rig and the arm are drawn afresh against the nominal description; each sensor
    keeps its rate and resolution, its noise σ is the base's times a drawn factor; a surface
    (not ``none``) gets a drawn stiffness, μ_k and μ_s, keeping its damping, and the physics
    step is refined if the sim would not resolve that contact at the base's
    (:func:`resolving_physics_dt`). The scenario's ``seed`` (sensor noise) is ``seed``.

    Args:
        base: The experiment's scenario (its set-up).
        tolerances: The bounds of each kind of error.
        seed: The world's seed (see :func:`world_seed`), ≥ 0.

    Returns:
        The scenario of that world, validated.

    Raises:
        ParameterError: If ``seed`` is negative.
    """
    if seed < 0:
        raise ParameterError(f"seed {seed}: must be ≥ 0")
    t = tolerances
    draw = _Draw(seed)
    mm = 1e-3
    rig = Rig(
        tool_mass_rel=draw.symmetric(t.mass_rel),
        tool_com_offset=draw.vector(t.com_offset_mm * mm),
        handle_mass_rel=draw.symmetric(t.mass_rel),
        handle_com_offset=draw.vector(t.com_offset_mm * mm),
        tool_length_offset=draw.symmetric(t.tool_length_mm * mm),
        spring_stiffness_rel=draw.symmetric(t.spring_stiffness_rel),
        spring_damping_ratio=draw.within(t.spring_damping_ratio),
        tool_sensor_mount=MountError(
            xyz=draw.vector(t.tool_sensor_mount_mm * mm),
            rpy_deg=draw.vector(t.tool_sensor_mount_deg),
        ),
        handle_sensor_mount=MountError(
            xyz=draw.vector(t.handle_sensor_mount_mm * mm),
            rpy_deg=draw.vector(t.handle_sensor_mount_deg),
        ),
    )
    arm = Arm(
        speedj_delay_s=draw.within(t.speedj_delay_ms) * mm,
        speedj_time_constant_s=draw.within(t.speedj_lag_ms) * mm,
    )
    tool_sensor = _draw_sensor(draw, base.tool_sensor, t)
    handle_sensor = _draw_sensor(draw, base.handle_sensor, t)
    stiffness = draw.within(t.surface_stiffness_N_m)
    mu_k = draw.within(t.friction_kinetic)
    mu_s = mu_k * draw.within(t.friction_static_ratio)
    surface, physics_dt = base.surface, base.physics_dt
    if surface.type != "none":
        surface = Surface.model_validate(
            surface.model_dump()
            | {"stiffness": stiffness, "friction": mu_k, "friction_static": mu_s}
        )
        true_mass = base.tool.tool_mass * (1.0 + rig.tool_mass_rel)
        physics_dt = resolving_physics_dt(physics_dt, stiffness, true_mass)
    fields = base.model_dump()
    fields.update(
        seed=seed,
        physics_dt=physics_dt,
        rig=rig.model_dump(),
        arm=arm.model_dump(),
        tool_sensor=tool_sensor.model_dump(),
        handle_sensor=handle_sensor.model_dump(),
        surface=surface.model_dump(),
    )
    return Scenario.model_validate(fields)


def world_summary(scenario: Scenario) -> dict[str, float | None]:
    """What :func:`~comanip.scenario.world_deviation` leaves out of a world: the surface's
    material, each sensor's noise σ, the spring's damping ratio and the physics step
    (robustness.json records them per world)."""
    surface = scenario.surface
    return {
        "surface_stiffness_N_m": surface.stiffness if surface.type != "none" else None,
        "friction_kinetic": surface.friction if surface.type != "none" else None,
        "friction_static": surface.mu_static if surface.type != "none" else None,
        "tool_noise_force_N": scenario.tool_sensor.noise_force,
        "tool_noise_torque_Nm": scenario.tool_sensor.noise_torque,
        "handle_noise_force_N": scenario.handle_sensor.noise_force,
        "handle_noise_torque_Nm": scenario.handle_sensor.noise_torque,
        "spring_damping_ratio": scenario.rig.spring_damping_ratio,
        "physics_dt_s": scenario.physics_dt,
    }


__all__ = [
    "WORLD_SEED_STRIDE",
    "draw_world",
    "resolving_physics_dt",
    "world_seed",
    "world_summary",
]

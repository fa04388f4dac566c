"""comanip.services.lab.surfaces: issue 11's scenarios carry a material and a step that resolves
it."""

from __future__ import annotations

import math

import pytest
from comanip.services.lab.scenario_io import SURFACE_DAMPING_N_S_M, SURFACE_STIFFNESS_N_M
from comanip.services.lab.surfaces import all_scenarios, resolving_dt

from comanip.scenario_surface import Bump, Surface


@pytest.mark.parametrize(
    ("stiffness", "steps"), [(5e3, 1), (1e5, 1), (2e5, 2), (1e6, 4), (1e7, 10)]
)
def test_the_step_resolves_the_stiffest_material(stiffness: float, steps: int) -> None:
    """√(m/k) ≥ 2 dt, dt = 1 ms / n, n the least such integer (0.4 kg)."""
    dt = resolving_dt(Surface(stiffness=stiffness), 0.4, 0.001)
    assert dt == pytest.approx(0.001 / steps)
    assert math.sqrt(0.4 / stiffness) >= 2.0 * dt - 1e-12
    if steps > 1:
        assert math.sqrt(0.4 / stiffness) < 2.0 * 0.001 / (steps - 1)


def test_a_bump_counts_and_no_material_keeps_the_step() -> None:
    bumped = Surface(stiffness=1e5, bumps=(Bump(position=(0.0, 0.0, 0.0), stiffness=1e6),))
    assert resolving_dt(bumped, 0.4, 0.001) == pytest.approx(0.00025)
    assert resolving_dt(Surface(), 0.4, 0.001) == 0.001


def test_every_scenario_has_a_material_and_a_step_dividing_its_periods() -> None:
    for name, scenario in all_scenarios().items():
        surface = scenario.surface
        assert surface.stiffness is not None, name
        if surface.stiffness == SURFACE_STIFFNESS_N_M:
            assert surface.damping == SURFACE_DAMPING_N_S_M, name
        ticks = (1.0 / scenario.robot_rate_hz) / scenario.physics_dt
        assert ticks == pytest.approx(round(ticks)), name


def test_the_surfaces_runner_refuses_an_unknown_name_and_names_the_known(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from comanip.services.experiments.surfaces import main

    assert main(["/nonexistent-out", "sphere_r0.1"]) == 2
    printed = capsys.readouterr().out
    assert "unknown surface run(s) sphere_r0.1" in printed
    assert "sphere-r0.1" in printed

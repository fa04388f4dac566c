"""Experiment 4's set-up on the surfaces of issue 11: curved, concave, ending, soft, free-form.

Each scenario is experiment 4's (:func:`comanip.services.lab.scenario_io.default_scenario`
``"multi"``: the lab's rig, sensors and arm, f_d = 6 N, approach on) with its surface and the
person changed: the tip starts :data:`GAP_M` above the surface's top, and the person drags the
handle :data:`DRAG_M` along +x at :data:`DRAG_SPEED_M_S` from :data:`DRAG_START_S` (issue 11's
trial), inside a box region large enough not to matter. Nothing here is tuned to a figure: the
radii and materials are the issue's, the waves' the defaults of
:class:`~comanip.scenario_surface.Surface`.
A surface without a material of its own is experiment 4's plate (1e5 N/m, 200 N·s/m,
:data:`~comanip.services.lab.scenario_io.SURFACE_STIFFNESS_N_M`), not MuJoCo's default contact
(time constant 2 dt), whose true force chatters in single 1 ms events between 0 and 12 N under
a sliding tip (docs/choices.md).

``python -m comanip.services.lab.surfaces DIR`` writes them all as TOML, for
``comanip experiment multi --scenario FILE``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Final

from comanip.scenario import Region, Scenario
from comanip.scenario_operator import Operator
from comanip.scenario_surface import Bump, Surface
from comanip.scenario_toml import save_scenario

from .scenario_io import (
    START_CONTACT_POINT,
    SURFACE_DAMPING_N_S_M,
    SURFACE_STIFFNESS_N_M,
    default_scenario,
)

#: Clearance of the tip above the surface's top at the start [m] (experiment 4's).
GAP_M: Final = 0.005
#: The person's drag: distance along +x [m], speed [m/s], start [s] (issue 11).
DRAG_M: Final = 0.15
DRAG_SPEED_M_S: Final = 0.02
DRAG_START_S: Final = 5.0
#: Time after the drag ends [s].
TAIL_S: Final = 2.0
#: Issue 11's friction on the curved parts (μ_k = μ_s) [-].
FRICTION: Final = 0.03
#: Materials [N/m]: a soft one (rubber, a padded limb) and a stiff one (steel on a stiff arm).
SOFT_N_M: Final = 5e3
STIFF_N_M: Final = 1e6

_X0, _Y0, _Z0 = START_CONTACT_POINT
_X0Y0Z0 = START_CONTACT_POINT


def _below(depth: float) -> tuple[float, float, float]:
    return (_X0, _Y0, _Z0 - GAP_M - depth)


def resolving_dt(surface: Surface, tool_mass: float, dt: float) -> float:
    """The physics step that resolves the stiffest material of ``surface`` under the tool:
    ``dt`` / n, n the least integer with √(m/k) ≥ 2 dt / n (MuJoCo's rule for a contact's time
    constant, two steps at least). At 1 ms a 1e6 N/m contact (√(m/k) = 0.63 ms for 0.4 kg) is
    not integrated but rattles: the tip's true force jumps 0–20 N each few ticks while the
    spring behind it, and sensor II, see a steady 6 N (docs/choices.md)."""
    stiffest = max([surface.stiffness or 0.0, *(b.stiffness for b in surface.bumps)])
    if stiffest <= 0.0:
        return dt
    n = math.ceil(2.0 * dt / math.sqrt(tool_mass / stiffest) - 1e-9)
    return dt / max(n, 1)


def _run(name: str, surface: Surface, drag_m: float = DRAG_M) -> Scenario:
    base = default_scenario("multi")
    if surface.stiffness is None:  # experiment 4's material unless the run names its own
        surface = surface.model_copy(
            update={"stiffness": SURFACE_STIFFNESS_N_M, "damping": SURFACE_DAMPING_N_S_M}
        )
    return base.model_copy(
        update={
            "name": name,
            "physics_dt": resolving_dt(surface, base.tool.tool_mass, base.physics_dt),
            "duration_s": DRAG_START_S + drag_m / DRAG_SPEED_M_S + TAIL_S,
            "surface": surface,
            "operator": Operator(
                path="line",
                centre=START_CONTACT_POINT,
                direction=(1.0, 0.0, 0.0),
                length=drag_m,
                speed=DRAG_SPEED_M_S,
                start_s=DRAG_START_S,
            ),
            "task": base.task.model_copy(
                update={
                    "region": Region(
                        type="box", centre=START_CONTACT_POINT, half_extents=(0.3, 0.3, 0.3)
                    )
                }
            ),
        }
    )


def sphere(radius: float, stiffness: float | None = None) -> Scenario:
    """The outside of a sphere whose top is under the tip (issue 11's run at 0.1 m)."""
    surface = Surface(
        type="sphere",
        position=_below(radius),
        radius=radius,
        friction=FRICTION,
        stiffness=stiffness,
    )
    return _run(f"sphere-r{radius:g}", surface)


def cylinder(radius: float, stiffness: float | None = None) -> Scenario:
    """The outside of a cylinder across the drag (axis along y): the tool goes over it."""
    surface = Surface(
        type="cylinder",
        position=_below(radius),
        radius=radius,
        tilt_axis="y",
        friction=FRICTION,
        stiffness=stiffness,
    )
    suffix = "" if stiffness is None else f"-k{stiffness:g}"
    return _run(f"cylinder-r{radius:g}{suffix}", surface)


def bowl(radius: float = 0.1) -> Scenario:
    """The inside of a sphere, the tip above its bottom: the drag climbs its wall."""
    surface = Surface(type="bowl", position=_below(-radius), radius=radius, friction=FRICTION)
    return _run(f"bowl-r{radius:g}", surface, drag_m=0.06)


def trough(radius: float = 0.1) -> Scenario:
    """The inside of a cylinder across the drag (axis along y)."""
    surface = Surface(
        type="trough", position=_below(-radius), radius=radius, tilt_axis="y", friction=FRICTION
    )
    return _run(f"trough-r{radius:g}", surface, drag_m=0.06)


def edge(to_edge_m: float = 0.04) -> Scenario:
    """A horizontal plate whose edge is ``to_edge_m`` ahead of the tip: the drag slides off."""
    half = 0.1
    surface = Surface(
        type="plane",
        position=(_X0 + to_edge_m - half, _Y0, _Z0 - GAP_M),
        extent=half,
        friction=FRICTION,
    )
    return _run("edge", surface, drag_m=to_edge_m + 0.03)


def waves() -> Scenario:
    """The free-form height field at its defaults; its height under the tip is ½ A sin 1."""
    surface = Surface(type="waves", position=_X0Y0Z0, friction=FRICTION)
    top = 0.5 * surface.wave_amplitude * math.sin(1.0)
    return _run("waves", surface.model_copy(update={"position": _below(top)}), drag_m=0.1)


def bump(stiffness: float = 2e5, ahead_m: float = 0.02, radius: float = 0.004) -> Scenario:
    """A horizontal plane (issue 11's friction) with a stiff half-buried bump ``ahead_m`` along
    the drag: the contact-force ceiling's trial."""
    top = _Z0 - GAP_M
    surface = Surface(
        type="plane",
        position=(_X0, _Y0, top),
        friction=FRICTION,
        bumps=(Bump(position=(_X0 + ahead_m, _Y0, top), radius=radius, stiffness=stiffness),),
    )
    return _run("bump", surface, drag_m=0.05)


def lift(amplitude_m: float = 0.05) -> Scenario:
    """Letting go (issue 11, item 4): on experiment 4's plane the person's hand goes straight
    up ``amplitude_m`` and back down as far, p = start + A sin(s/A) ẑ (peak speed
    :data:`DRAG_SPEED_M_S`), correcting the height (a 3-D hand): its pull along n grows past
    the lift-off threshold on the way up (400 N/m: 15 N 3.75 cm above the tip), the tool
    follows it off the surface, and on the way down the hand puts it back on."""
    top = _Z0 - GAP_M
    surface = Surface(type="plane", position=(_X0, _Y0, top), friction=FRICTION)
    run = _run("lift", surface)
    period = 2.0 * math.pi * amplitude_m / DRAG_SPEED_M_S
    operator = run.operator.model_copy(
        update={
            "path": "back_and_forth",
            "direction": (0.0, 0.0, 1.0),
            "length": amplitude_m,
            "vertical": True,
        }
    )
    return run.model_copy(
        update={"operator": operator, "duration_s": DRAG_START_S + 0.75 * period + TAIL_S}
    )


def all_scenarios() -> dict[str, Scenario]:
    """Every surface of issue 11, by name."""
    runs = [
        sphere(0.1),
        *(cylinder(r) for r in (0.05, 0.1, 0.2)),
        cylinder(0.1, SOFT_N_M),
        cylinder(0.1, STIFF_N_M),
        bowl(),
        trough(),
        edge(),
        waves(),
        bump(),
        lift(),
    ]
    return {run.name: run for run in runs}


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m comanip.services.lab.surfaces DIR", file=sys.stderr)
        return 2
    out = Path(argv[0])
    for name, scenario in all_scenarios().items():
        save_scenario(scenario, out / f"{name}.toml")
        print(out / f"{name}.toml")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

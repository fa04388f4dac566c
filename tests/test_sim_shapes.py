"""The sim's height fields, plates and bumps: MuJoCo's geometry is the shape the truth uses.

A probe sphere is placed along the analytic normal at points of each surface, 0.3 mm into it
and 0.3 mm clear of it: MuJoCo's collision must find a contact in the first case, of the
analytic depth and normal, and none in the second (the height field's facets: chord sag
under 0.02 mm, facet normals within ~1° on a 5 cm radius).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from comanip.services.sim import shapes
from comanip.services.sim.surface import add_surface, surface_distance, surface_rotation

from comanip.scenario_surface import Bump, Surface
from comanip.tool import ToolDescription

PROBE_M = 0.003


def _probe_world(surface: Surface) -> tuple[mujoco.MjModel, mujoco.MjData, int, int]:
    spec = mujoco.MjSpec()
    add_surface(spec, surface, ToolDescription.default(), 0.001)
    body = spec.worldbody.add_body(name="probe")  # not mocap: static pairs do not collide
    body.add_freejoint()
    body.add_geom(name="probe", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[PROBE_M, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    probe = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "probe")
    target = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "surface")
    return model, data, probe, target


def _mujoco_contacts(
    surface: Surface, points: list[np.ndarray]
) -> list[tuple[float, np.ndarray] | None]:
    """At each probe centre: MuJoCo's (depth, normal out of the surface) of the probe's
    deepest contact with the surface, or None."""
    model, data, _probe, target = _probe_world(surface)
    out: list[tuple[float, np.ndarray] | None] = []
    for p in points:
        data.qpos[:3] = p
        data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_forward(model, data)
        best: tuple[float, np.ndarray] | None = None
        for i in range(data.ncon):
            c = data.contact[i]
            if target not in (c.geom1, c.geom2):
                continue
            normal = np.array(c.frame[:3]) * (1.0 if c.geom1 == target else -1.0)
            if best is None or c.dist < best[0]:
                best = (float(c.dist), normal)
        out.append(best)
    return out


SURFACES = {
    "bowl": Surface(type="bowl", position=(0.5, 0.1, 0.3), radius=0.1),
    "trough": Surface(type="trough", position=(0.5, 0.1, 0.3), radius=0.05, tilt_axis="x"),
    "waves": Surface(type="waves", position=(0.5, 0.1, 0.2)),
    "plate": Surface(type="plane", position=(0.5, 0.1, 0.2), angle_deg=10.0, extent=0.05),
}


@pytest.mark.parametrize("name", list(SURFACES))
def test_mujoco_geometry_is_the_analytic_shape(name: str) -> None:
    surface = SURFACES[name]
    R = surface_rotation(surface)
    rng = np.random.default_rng(3)
    on_surface = []
    for _ in range(12):
        x = surface.position[0] + rng.uniform(-0.04, 0.04)
        y = surface.position[1] + rng.uniform(-0.03, 0.03)
        if name == "plate":
            p = np.array([x, y, surface.position[2]])
            p -= float(R[:, 2] @ (p - np.array(surface.position))) * R[:, 2]
        else:
            p = np.array([x, y, float(shapes.height(surface, np.array(x), np.array(y)))])
        on_surface.append(p)
    normals = []
    for p in on_surface:
        nearest = surface_distance(surface, p)
        assert nearest is not None and abs(nearest[1]) < 1e-4
        normals.append(nearest[0])
    depth = 3e-4
    inside = [p + n * (PROBE_M - depth) for p, n in zip(on_surface, normals, strict=True)]
    clear = [p + n * (PROBE_M + depth) for p, n in zip(on_surface, normals, strict=True)]
    for found, n in zip(_mujoco_contacts(surface, inside), normals, strict=True):
        assert found is not None, name
        dist, normal = found
        assert dist == pytest.approx(-depth, abs=5e-5), name
        angle = math.degrees(math.acos(min(1.0, float(normal @ n))))
        assert angle < (1.5 if name in shapes.HFIELD_TYPES else 1e-3), name
    assert all(found is None for found in _mujoco_contacts(surface, clear)), name


def test_a_plate_ends_at_its_edge() -> None:
    surface = SURFACES["plate"]
    R = surface_rotation(surface)
    beyond = np.array(surface.position) + R[:, 0] * 0.06 + R[:, 2] * 0.001
    _normal, distance = surface_distance(surface, beyond)  # type: ignore[misc]
    assert distance == pytest.approx(math.hypot(0.01, 0.001), abs=1e-9)
    below = np.array(surface.position) + R[:, 0] * 0.06 - R[:, 2] * 0.001
    assert _mujoco_contacts(surface, [below]) == [None]  # nothing under the tip past the edge


def test_a_bump_is_the_nearest_surface_on_it() -> None:
    bump = Bump(position=(0.5, 0.1, 0.2), radius=0.004)
    surface = Surface(type="plane", position=(0.5, 0.1, 0.2), bumps=(bump,))
    normal, distance = surface_distance(surface, np.array([0.5, 0.1, 0.21]))  # type: ignore[misc]
    assert distance == pytest.approx(0.006)
    np.testing.assert_allclose(normal, (0.0, 0.0, 1.0))
    point = np.array([0.505, 0.1, 0.203])  # 3 mm above the plane, 1.8 mm off the bump
    normal, distance = surface_distance(surface, point)  # type: ignore[misc]
    assert distance == pytest.approx(math.hypot(0.005, 0.003) - 0.004)
    np.testing.assert_allclose(normal, np.array([0.005, 0.0, 0.003]) / math.hypot(0.005, 0.003))

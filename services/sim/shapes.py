"""The sim's surfaces beyond MuJoCo's primitives: height fields, plates with edges, bumps.

Each shape is described twice from the same numbers, so that the sim's truth is the world's:
as MuJoCo geometry (what the tool collides with) and analytically (the true normal and the
tip's clearance that grade a run, :func:`shape_distance`). Neither reaches the services.

* ``bowl``, ``trough``: the inside of a sphere, of a cylinder (axis along ``tilt_axis``), of
  ``radius`` about ``position``, sampled into a height field z(x, y) = c_z − √(r² − u²) (u the
  distance from the centre, or from the axis, in the horizontal);
* ``waves``: z = z₀ + A (sin(2π x/λ) + ½ sin(2π (0.6 x + 0.8 y)/(0.7 λ) + 1)), x, y from
  ``position``: a free-form surface whose slope reaches ~36° and whose curvature radius
  falls to ~4 cm at the defaults, described to nobody;
* a ``plane`` with ``extent``: a plate (a box) whose top face is the plane, with edges;
* ``bumps``: spheres of their own stiffness.

A height field's grid is at most :data:`HFIELD_CELL_M` apart; MuJoCo collides the tip with
its triangulated prisms, so the facets' normals differ from the analytic one by about
cell / radius of curvature (1 mm on a 5 cm radius: 1.1°; their average is the surface's).
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np

from comanip._typing import FloatArray
from comanip.scenario_surface import Bump, Surface

#: Largest spacing of a height field's grid [m].
HFIELD_CELL_M: Final = 0.001
#: Default half-width of a height field [m] (``Surface.extent`` None).
DEFAULT_HFIELD_EXTENT_M: Final = 0.15
#: A bowl's or a trough's field covers at most this fraction of its radius (the rim is
#: vertical: a tip there is not on a height field any more).
MAX_RIM_FRACTION: Final = 0.95
#: Depth of the base below a height field's lowest point, and half-thickness of a plate [m].
BASE_M: Final = 0.02

HFIELD_TYPES: Final = ("bowl", "trough", "waves")


def hfield_extent(surface: Surface) -> float:
    """Half-width of a height field's square [m]."""
    extent = DEFAULT_HFIELD_EXTENT_M if surface.extent is None else surface.extent
    if surface.type in ("bowl", "trough"):
        extent = min(extent, MAX_RIM_FRACTION * surface.radius)
    return extent


def _across(surface: Surface, dx: FloatArray, dy: FloatArray) -> FloatArray:
    """Horizontal distance from a bowl's centre, or across a trough's axis."""
    if surface.type == "bowl":
        return np.asarray(np.hypot(dx, dy))
    return np.asarray(np.abs(dy) if surface.tilt_axis == "x" else np.abs(dx))


def height(surface: Surface, x: FloatArray, y: FloatArray) -> FloatArray:
    """The height field's z at world (x, y) [m] (bowl, trough, waves)."""
    px, py, pz = surface.position
    dx, dy = np.asarray(x) - px, np.asarray(y) - py
    if surface.type == "waves":
        A, lam = surface.wave_amplitude, surface.wave_length
        z = A * (
            np.sin(2.0 * math.pi * dx / lam)
            + 0.5 * np.sin(2.0 * math.pi * (0.6 * dx + 0.8 * dy) / (0.7 * lam) + 1.0)
        )
        return np.asarray(pz + z)
    r = surface.radius
    u = np.minimum(_across(surface, dx, dy), MAX_RIM_FRACTION * r)
    return np.asarray(pz - np.sqrt(r * r - u * u))


def height_grid(surface: Surface) -> tuple[FloatArray, float]:
    """The field's heights on its grid, rows along world y from −extent, columns along x
    (MuJoCo's layout), shape (n, n) [m], and the half-width [m]."""
    extent = hfield_extent(surface)
    n = math.ceil(2.0 * extent / HFIELD_CELL_M) + 1
    axis = np.linspace(-extent, extent, n)
    px, py, _ = surface.position
    X, Y = np.meshgrid(px + axis, py + axis)  # X[row, col] = x of col, Y = y of row
    return height(surface, X, Y), extent


def _waves_distance(surface: Surface, point: FloatArray) -> tuple[FloatArray, float]:
    """Normal (−h_x, −h_y, 1)/|·| at the point's (x, y) and the clearance to first order."""
    px, py, _ = surface.position
    dx, dy = float(point[0] - px), float(point[1] - py)
    A, lam = surface.wave_amplitude, surface.wave_length
    k1, k2 = 2.0 * math.pi / lam, 2.0 * math.pi / (0.7 * lam)
    phase = k2 * (0.6 * dx + 0.8 * dy) + 1.0
    hx = A * (k1 * math.cos(k1 * dx) + 0.5 * k2 * 0.6 * math.cos(phase))
    hy = A * 0.5 * k2 * 0.8 * math.cos(phase)
    normal = np.array([-hx, -hy, 1.0]) / math.sqrt(hx * hx + hy * hy + 1.0)
    z = float(height(surface, np.array(point[0]), np.array(point[1])))
    return normal, (float(point[2]) - z) * float(normal[2])


def _inside_distance(surface: Surface, point: FloatArray) -> tuple[FloatArray, float]:
    """Inside a sphere (bowl) or a cylinder (trough): toward the centre or the axis."""
    v = np.array(surface.position) - point
    if surface.type == "trough":
        axis = np.zeros(3)
        axis["xy".index(surface.tilt_axis)] = 1.0
        v = v - float(v @ axis) * axis
    rho = float(np.linalg.norm(v))
    normal = v / rho if rho > 0.0 else np.array([0.0, 0.0, 1.0])
    return normal, surface.radius - rho


def _box_distance(
    half: FloatArray, R: FloatArray, centre: FloatArray, point: FloatArray
) -> tuple[FloatArray, float]:
    """Outward normal and signed distance of a box (half sizes, rotation, centre)."""
    local = R.T @ (point - centre)
    q = np.abs(local) - half
    outside = np.maximum(q, 0.0)
    if float(np.max(q)) > 0.0:
        distance = float(np.linalg.norm(outside))
        grad = np.sign(local) * outside / distance
    else:
        distance = float(np.max(q))
        grad = np.zeros(3)
        i = int(np.argmax(q))
        grad[i] = 1.0 if local[i] >= 0.0 else -1.0
    return R @ grad, distance


def plate_box(surface: Surface, R: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Half sizes and centre of a finite plane's plate: its top face is the plane."""
    assert surface.extent is not None
    half = np.array([surface.extent, surface.extent, BASE_M])
    centre = np.array(surface.position) - BASE_M * R[:, 2]
    return half, centre


def bump_distance(bump: Bump, point: FloatArray) -> tuple[FloatArray, float]:
    """Outward normal and signed distance of a bump's sphere."""
    v = point - np.array(bump.position)
    rho = float(np.linalg.norm(v))
    normal = v / rho if rho > 0.0 else np.array([0.0, 0.0, 1.0])
    return normal, rho - bump.radius


def shape_distance(
    surface: Surface, point: FloatArray, R: FloatArray
) -> tuple[FloatArray, float] | None:
    """The outward normal and signed distance of the shapes of this module, or None for the
    primitives (``comanip.services.sim.surface.surface_distance`` handles those)."""
    if surface.type == "waves":
        return _waves_distance(surface, point)
    if surface.type in ("bowl", "trough"):
        return _inside_distance(surface, point)
    if surface.type == "plane" and surface.extent is not None:
        half, centre = plate_box(surface, R)
        return _box_distance(half, R, centre, point)
    return None

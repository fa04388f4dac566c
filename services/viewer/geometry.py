"""Shapes the view draws: the safe region's outline, the orientation cone, the surface's mesh.

Plain numpy, no rerun: each function returns points (world frame, [m]) that
:class:`~comanip.services.viewer.scene.Scene` logs as ``LineStrips3D`` or ``Mesh3D``.

* :func:`region_outline` — the safe region y_r of the safety service's settings
  (:class:`comanip.scenario.Region`): an annulus as its two coaxial cylinders (the region has
  no ends along its axis, so a band ``ANNULUS_HALF_HEIGHT`` either side of the centre is
  drawn: rings and generators), a box as its 12 edges, a sphere as three great circles.
* :func:`cone_outline` — the cone of half-angle θ_r about the contact normal (§5.2), apex at
  the contact point {C2}, opening along +n where the tool's body is (the tool axis must stay
  inside it, about −n): a rim circle and four generators; θ_r = 0 is one line, the normal.
* :func:`surface_mesh` — the sim's surface (:class:`comanip.scenario_surface.Surface`) as triangles:
  a plane as a square (its plate's top face with ``extent``, else ``PLANE_HALF_WIDTH``), a
  sphere, a cylinder over ``CYLINDER_HALF_LENGTH``, a height field (bowl, trough, waves) on a
  ``HFIELD_GRID`` grid, and its bumps as small spheres.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np

from comanip._typing import FloatArray
from comanip.regions import unit_perpendicular
from comanip.scenario import Region
from comanip.scenario_surface import Surface

from ..sim import shapes
from ..sim.surface import surface_rotation

ANNULUS_HALF_HEIGHT: Final = 0.1
"""Half-height of the band of an annulus that is drawn, about its centre [m]."""

CONE_LENGTH: Final = 0.12
"""Length of the cone's generators from the contact point [m]."""

PLANE_HALF_WIDTH: Final = 0.25
"""Half-width of the square drawn for an infinite plane [m]."""

CYLINDER_HALF_LENGTH: Final = 0.25
"""Half-length of a cylinder surface drawn along its axis [m] (the sim's is 2 m)."""

CIRCLE_POINTS: Final = 48
"""Points of a circle's strip."""

HFIELD_GRID: Final = 41
"""Points a side of a height field's drawn grid."""

SPHERE_RINGS: Final = 16
"""Rings (and segments) of a sphere's mesh."""

Mesh = tuple[FloatArray, np.ndarray]
"""Vertices (n, 3) [m] and triangles (m, 3) of vertex indices."""


def _basis(axis: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Unit axis and two unit vectors perpendicular to it and to each other."""
    a = axis / np.linalg.norm(axis)
    u = unit_perpendicular(a)
    return a, u, np.cross(a, u)


def circle(centre: FloatArray, axis: FloatArray, radius: float) -> FloatArray:
    """A closed strip of ``CIRCLE_POINTS`` + 1 points about ``axis``, shape (n, 3)."""
    _, u, v = _basis(axis)
    angles = np.linspace(0.0, 2.0 * math.pi, CIRCLE_POINTS + 1)
    return np.asarray(centre + radius * (np.outer(np.cos(angles), u) + np.outer(np.sin(angles), v)))


def region_outline(region: Region) -> list[FloatArray]:
    """Strips outlining ``region``; empty for ``type = "none"`` or a region with no centre.

    Raises nothing: a region the safety service accepted is drawable.
    """
    if region.type == "none" or region.centre is None:
        return []
    centre = np.asarray(region.centre, dtype=np.float64)
    if region.type == "annulus":
        return _annulus(centre, np.asarray(region.axis, dtype=np.float64), region)
    if region.type == "box":
        return _box(centre, np.asarray(region.half_extents, dtype=np.float64))
    return [circle(centre, np.eye(3)[i], region.r_out) for i in range(3)]


def _annulus(centre: FloatArray, axis: FloatArray, region: Region) -> list[FloatArray]:
    a, u, v = _basis(axis)
    strips = []
    for radius in (region.r_in, region.r_out):
        if radius <= 0.0:
            continue
        for h in (-ANNULUS_HALF_HEIGHT, 0.0, ANNULUS_HALF_HEIGHT):
            strips.append(circle(centre + h * a, a, radius))
        for k in range(8):
            angle = k * math.pi / 4.0
            foot = centre + radius * (math.cos(angle) * u + math.sin(angle) * v)
            strips.append(
                np.array([foot - ANNULUS_HALF_HEIGHT * a, foot + ANNULUS_HALF_HEIGHT * a])
            )
    return strips


def _box(centre: FloatArray, half: FloatArray) -> list[FloatArray]:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    corners = centre + signs * half
    strips = []
    for i in range(8):
        for j in range(i + 1, 8):
            if int(np.sum(signs[i] != signs[j])) == 1:  # corners one edge apart
                strips.append(np.array([corners[i], corners[j]]))
    return strips


def cone_outline(apex: FloatArray, normal: FloatArray, theta_r: float) -> list[FloatArray]:
    """Strips of the cone of half-angle ``theta_r`` [rad] about ``normal`` at ``apex``."""
    n, u, v = _basis(np.asarray(normal, dtype=np.float64))
    tip = apex + CONE_LENGTH * n
    if theta_r <= 0.0:
        return [np.array([apex, tip])]
    length = CONE_LENGTH * math.cos(theta_r)
    radius = CONE_LENGTH * math.sin(theta_r)
    rim_centre = apex + length * n
    strips = [circle(rim_centre, n, radius)]
    for k in range(4):
        angle = k * math.pi / 2.0
        rim = rim_centre + radius * (math.cos(angle) * u + math.sin(angle) * v)
        strips.append(np.array([apex, rim]))
    return strips


def surface_mesh(surface: Surface) -> list[Mesh]:
    """Meshes of ``surface`` and its bumps; empty for ``type = "none"``."""
    if surface.type == "none":
        return []
    position = np.asarray(surface.position, dtype=np.float64)
    R = surface_rotation(surface)
    if surface.type in shapes.HFIELD_TYPES:
        meshes = [_height_field(surface)]
    elif surface.type == "plane":
        half = PLANE_HALF_WIDTH if surface.extent is None else surface.extent
        meshes = [_grid(position, R[:, 0] * half, R[:, 1] * half, np.zeros((2, 2)), R[:, 2])]
    elif surface.type == "sphere":
        meshes = [_sphere(position, surface.radius)]
    else:
        meshes = [_cylinder(position, R[:, 2], surface.radius)]
    meshes += [_sphere(np.asarray(b.position, dtype=np.float64), b.radius) for b in surface.bumps]
    return meshes


def _grid(
    centre: FloatArray, half_u: FloatArray, half_v: FloatArray, offset: FloatArray, up: FloatArray
) -> Mesh:
    """A grid over centre ± half_u ± half_v, each point raised by ``offset[i, j]`` along up."""
    n = offset.shape[0]
    s = np.linspace(-1.0, 1.0, n)
    vertices = (
        centre
        + s[:, None, None] * half_v  # rows
        + s[None, :, None] * half_u  # columns
        + offset[:, :, None] * up
    ).reshape(-1, 3)
    return vertices, _grid_triangles(n)


def _grid_triangles(n: int) -> np.ndarray:
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    b, c, d = a + 1, a + n, a + n + 1
    return np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])


def _height_field(surface: Surface) -> Mesh:
    extent = shapes.hfield_extent(surface)
    px, py, _ = surface.position
    axis = np.linspace(-extent, extent, HFIELD_GRID)
    X, Y = np.meshgrid(px + axis, py + axis)
    Z = shapes.height(surface, X, Y)
    return np.stack([X, Y, Z], axis=-1).reshape(-1, 3), _grid_triangles(HFIELD_GRID)


def _sphere(centre: FloatArray, radius: float) -> Mesh:
    polar = np.linspace(0.0, math.pi, SPHERE_RINGS + 1)
    azimuth = np.linspace(0.0, 2.0 * math.pi, SPHERE_RINGS + 1)
    P, A = np.meshgrid(polar, azimuth, indexing="ij")
    unit = np.stack([np.sin(P) * np.cos(A), np.sin(P) * np.sin(A), np.cos(P)], axis=-1)
    return (centre + radius * unit).reshape(-1, 3), _grid_triangles(SPHERE_RINGS + 1)


def _cylinder(centre: FloatArray, axis: FloatArray, radius: float) -> Mesh:
    a, u, v = _basis(axis)
    angles = np.linspace(0.0, 2.0 * math.pi, SPHERE_RINGS + 1)
    heights = np.linspace(-CYLINDER_HALF_LENGTH, CYLINDER_HALF_LENGTH, SPHERE_RINGS + 1)
    H, A = np.meshgrid(heights, angles, indexing="ij")
    radial = np.cos(A)[..., None] * u + np.sin(A)[..., None] * v
    vertices = centre + H[..., None] * a + radius * radial
    return vertices.reshape(-1, 3), _grid_triangles(SPHERE_RINGS + 1)

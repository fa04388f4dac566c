"""The ideal paths of experiment 3 (a circle and a line in a plane) and the tip's distance from
them, in the plane, in 3-D and off the plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray, as_array, frozen, unit_vector
from comanip.errors import ParameterError

# ---------------------------------------------------------------------------------------------
# Experiment 3: hand guiding along a circle and a line


class PlanarPath(Protocol):
    """An ideal path in a plane: what the operator was asked to follow."""

    @property
    def kind(self) -> str:
        """A label: ``"circle"`` or ``"line"``."""

    @property
    def plane_normal(self) -> FloatArray:
        """Unit normal of the plane of motion, world, shape (3,)."""

    @property
    def origin(self) -> FloatArray:
        """A point of the path, world [m], shape (3,)."""

    @property
    def loop_length(self) -> float:
        """Length of a closed path [m] (arc lengths are modulo it); ``math.inf`` if open."""

    def deviation(self, points: npt.ArrayLike) -> FloatArray:
        """In-plane distance of each point from the path [m], (N, 3) → (N,)."""

    def distance(self, points: npt.ArrayLike) -> FloatArray:
        """Distance of each point from the path in 3-D [m], (N, 3) → (N,)."""

    def arc_length(self, points: npt.ArrayLike) -> FloatArray:
        """Arc length of each point's projection on the path from its start [m], (N,)."""

    def sample(self, count: int) -> FloatArray:
        """``count`` points along the path, world [m], shape (count, 3) (for plots)."""


def _in_plane(points: npt.ArrayLike, origin: FloatArray, normal: FloatArray) -> FloatArray:
    v = as_array(points, (-1, 3), "points") - origin
    projected: FloatArray = v - np.outer(v @ normal, normal)
    return projected


def _plane_basis(normal: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors spanning the plane; the first is world x projected when possible."""
    e = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = e - (e @ normal) * normal
    u /= np.linalg.norm(u)
    return u, np.cross(normal, u)


@dataclass(frozen=True)
class CirclePath:
    """A circle of ``radius`` about ``centre`` in the plane with unit normal ``normal``.

    Attributes:
        centre: Centre, world [m], shape (3,).
        radius: Radius [m], > 0.
        normal: Normal of the circle's plane, world (normalised on construction).
    """

    centre: FloatArray
    radius: float
    normal: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        centre = as_array(self.centre, (3,), "centre").copy()
        centre.setflags(write=False)
        object.__setattr__(self, "centre", centre)
        object.__setattr__(self, "normal", frozen(unit_vector(self.normal, "normal")))
        if not (math.isfinite(self.radius) and self.radius > 0.0):
            raise ParameterError(f"radius must be > 0 m, got {self.radius}")

    @property
    def kind(self) -> str:
        """``"circle"``."""
        return "circle"

    @property
    def plane_normal(self) -> FloatArray:
        """Unit normal of the circle's plane, shape (3,)."""
        return self.normal

    @property
    def origin(self) -> FloatArray:
        """The centre [m], shape (3,)."""
        return self.centre

    @property
    def loop_length(self) -> float:
        """The circumference 2πr [m]."""
        return 2.0 * math.pi * self.radius

    def deviation(self, points: npt.ArrayLike) -> FloatArray:
        """| ρ − radius | with ρ the in-plane distance from the centre [m], shape (N,)."""
        rho = np.linalg.norm(_in_plane(points, self.centre, self.normal), axis=1)
        deviation: FloatArray = np.abs(rho - self.radius)
        return deviation

    def distance(self, points: npt.ArrayLike) -> FloatArray:
        """√((ρ − radius)² + h²), h the height above the circle's plane [m], shape (N,)."""
        v = as_array(points, (-1, 3), "points") - self.centre
        height = v @ self.normal
        distance: FloatArray = np.hypot(self.deviation(points), height)
        return distance

    def arc_length(self, points: npt.ArrayLike) -> FloatArray:
        """radius · φ, φ in [0, 2π) the angle of the projection from the first point of
        :meth:`sample`, counter-clockwise about ``normal`` [m], shape (N,)."""
        v = _in_plane(points, self.centre, self.normal)
        u, w = _plane_basis(self.normal)
        phi = np.mod(np.arctan2(v @ w, v @ u), 2.0 * math.pi)
        arc: FloatArray = self.radius * phi
        return arc

    def sample(self, count: int) -> FloatArray:
        """``count`` points around the circle, the first and last equal, shape (count, 3)."""
        u, v = _plane_basis(self.normal)
        phi = np.linspace(0.0, 2.0 * math.pi, count)
        points: FloatArray = self.centre + self.radius * (
            np.outer(np.cos(phi), u) + np.outer(np.sin(phi), v)
        )
        return points


@dataclass(frozen=True)
class LinePath:
    """The segment from ``start`` along unit ``direction`` for ``length``, in a plane.

    Attributes:
        start: First point, world [m], shape (3,).
        direction: Direction of travel, world (normalised on construction).
        length: Length of the segment [m], > 0.
        normal: Normal of the plane of motion (normalised); must be perpendicular to direction.
    """

    start: FloatArray
    direction: FloatArray
    length: float
    normal: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    #: Largest |direction · normal| accepted.
    PERPENDICULAR_TOLERANCE = 1e-6

    def __post_init__(self) -> None:
        start = as_array(self.start, (3,), "start").copy()
        start.setflags(write=False)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "direction", frozen(unit_vector(self.direction, "direction")))
        object.__setattr__(self, "normal", frozen(unit_vector(self.normal, "normal")))
        if not (math.isfinite(self.length) and self.length > 0.0):
            raise ParameterError(f"length must be > 0 m, got {self.length}")
        if abs(float(self.direction @ self.normal)) > self.PERPENDICULAR_TOLERANCE:
            raise ParameterError(
                "direction must lie in the plane of motion (perpendicular to normal), "
                f"got direction·normal = {float(self.direction @ self.normal):.3g}"
            )

    @property
    def kind(self) -> str:
        """``"line"``."""
        return "line"

    @property
    def plane_normal(self) -> FloatArray:
        """Unit normal of the plane of motion, shape (3,)."""
        return self.normal

    @property
    def origin(self) -> FloatArray:
        """The start point [m], shape (3,)."""
        return self.start

    @property
    def loop_length(self) -> float:
        """``math.inf``: a segment is open."""
        return math.inf

    def deviation(self, points: npt.ArrayLike) -> FloatArray:
        """In-plane distance from the segment (its ends included) [m], shape (N,)."""
        v = _in_plane(points, self.start, self.normal)
        along = np.clip(v @ self.direction, 0.0, self.length)
        deviation: FloatArray = np.linalg.norm(v - np.outer(along, self.direction), axis=1)
        return deviation

    def distance(self, points: npt.ArrayLike) -> FloatArray:
        """Distance from the segment (its ends included) in 3-D [m], shape (N,)."""
        v = as_array(points, (-1, 3), "points") - self.start
        along = np.clip(v @ self.direction, 0.0, self.length)
        distance: FloatArray = np.linalg.norm(v - np.outer(along, self.direction), axis=1)
        return distance

    def arc_length(self, points: npt.ArrayLike) -> FloatArray:
        """(p − start) · direction [m], not clipped to the segment, shape (N,)."""
        arc: FloatArray = (as_array(points, (-1, 3), "points") - self.start) @ self.direction
        return arc

    def sample(self, count: int) -> FloatArray:
        """``count`` points from start to end, shape (count, 3)."""
        s = np.linspace(0.0, self.length, count)
        points: FloatArray = self.start + np.outer(s, self.direction)
        return points

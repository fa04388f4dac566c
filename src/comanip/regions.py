"""Safe regions y_r of §5.2 as signed distance functions (SDFs).

A region answers one question for a point p (world frame, [m]): how far is p from the region's
boundary, and which way is out. The signed distance d(p) is **negative inside**, zero on the
boundary and positive outside; its gradient ∇d(p) is the outward unit normal of the boundary at
the point nearest to p. All three regions here are exact SDFs (|∇d| = 1 and
p − d(p) ∇d(p) is the nearest boundary point) everywhere, corners included, so d is 1-Lipschitz:
|d(p) − d(q)| ≤ |p − q|. :mod:`comanip.safety` relies on that to bound how fast the weights W
change.

* :class:`Annulus` — the region between two coaxial cylinders of the paper's experiment 4,
  optionally cut by two planes across the axis. In the meridian half-plane (ρ, h) of a point
  (ρ its distance from the axis, h its coordinate along it) the solid is the rectangle
  [r_in, r_out] × [z_min, z_max]; because the solid is rotationally symmetric, the nearest
  boundary point lies in the same half-plane, so the exact 3-D SDF is the exact 2-D SDF of that
  rectangle: with q = (max(r_in − ρ, ρ − r_out), max(z_min − h, h − z_max)),
  d = |max(q, 0)| + min(max(q_ρ, q_h), 0). With ``r_in = 0`` the region is a solid cylinder and
  the axis is not a boundary, so q_ρ = ρ − r_out.
* :class:`Box` — a box with centre, half extents and an optional rotation R_world_box.
* :class:`Sphere` — a ball.

Where the gradient is not unique (on the axis of an annulus, at the centre of a sphere, on a
medial surface inside) a direction is picked deterministically, documented on each class, so the
gradient is always a finite unit vector.

Each evaluation is a few small numpy operations (25–40 µs on a slow 2-core VM), fine at 1 kHz.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray, as_array, as_vector, frozen
from comanip.errors import ParameterError

Vector3 = tuple[float, float, float]
Matrix3 = tuple[Vector3, Vector3, Vector3]

_AXIS_TOLERANCE = 1e-12  # [m]: closer than this to an axis or centre, the radial direction is moot
_ROTATION_TOLERANCE = 1e-9  # accepted max |Rᵀ R − I| of a rotation matrix
_IDENTITY: Matrix3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


class RegionDistance(NamedTuple):
    """Signed distance and its gradient at one point."""

    distance: float  # [m], < 0 inside, 0 on the boundary, > 0 outside
    gradient: FloatArray  # (3,) unit, world axes, outward normal of the nearest boundary point


def unit_perpendicular(u: npt.ArrayLike) -> FloatArray:
    """A unit vector perpendicular to ``u``, chosen deterministically.

    It is u × e_k normalized, where e_k is the world axis least aligned with u (the lowest index
    on a tie), so the result depends on u only and is well conditioned (|u × e_k| ≥ √(2/3)|u|).

    Args:
        u: A nonzero 3-vector, shape (3,).

    Returns:
        Unit vector, shape (3,), with u · result = 0.
    """
    u_arr = as_array(u, (3,), "u")
    k = int(np.argmin(np.abs(u_arr)))
    e_k = np.zeros(3)
    e_k[k] = 1.0
    # u × e_k written out: np.cross is slow at this size.
    v = np.array(
        [
            u_arr[1] * e_k[2] - u_arr[2] * e_k[1],
            u_arr[2] * e_k[0] - u_arr[0] * e_k[2],
            u_arr[0] * e_k[1] - u_arr[1] * e_k[0],
        ]
    )
    norm = math.sqrt(float(v @ v))
    if norm == 0.0:
        raise ParameterError("u: a zero vector has no perpendicular direction")
    return np.asarray(v / norm, dtype=np.float64)


def _vector3(value: npt.ArrayLike, name: str) -> Vector3:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name}: need 3 finite floats, got {value!r}") from exc
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name}: need 3 finite floats, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


class Region(ABC):
    """A safe region: signed distance (negative inside) and outward gradient of a point."""

    @abstractmethod
    def evaluate(self, p: npt.ArrayLike) -> RegionDistance:
        """Signed distance of ``p`` and its gradient.

        Args:
            p: Point in world coordinates [m], shape (3,).

        Raises:
            ShapeError: If p is not a finite 3-vector.
        """

    def signed_distance(self, p: npt.ArrayLike) -> float:
        """Signed distance of ``p`` in [m]: negative inside, positive outside."""
        return self.evaluate(p).distance

    def gradient(self, p: npt.ArrayLike) -> FloatArray:
        """Gradient of the signed distance at ``p``: outward unit normal, shape (3,)."""
        return self.evaluate(p).gradient


@dataclass(frozen=True)
class Annulus(Region):
    """The region between two coaxial cylinders, optionally limited along the axis.

    The exact SDF of the solid of revolution (see the module docstring), corners included.
    On the axis (ρ < 1e-12 m) the radial direction is undefined; it is taken as
    :func:`unit_perpendicular` of the axis direction, so the gradient stays a finite unit vector.
    On the medial surfaces inside (equal distance to two boundaries) the radial boundary wins a
    tie against the end caps, and the outer cylinder against the inner one.

    Attributes:
        axis_point: A point on the axis, world frame [m].
        axis_direction: Direction of the axis, world axes; normalized on construction.
        r_in: Inner radius [m], >= 0 (0: a solid cylinder).
        r_out: Outer radius [m], > r_in.
        z_min: Lower limit of h = (p − axis_point) · axis_direction [m]; -inf for none.
        z_max: Upper limit of h [m], > z_min; +inf for none.
    """

    axis_point: Vector3
    axis_direction: Vector3
    r_in: float
    r_out: float
    z_min: float = -math.inf
    z_max: float = math.inf
    _a: FloatArray = field(init=False, repr=False, compare=False)
    _u: FloatArray = field(init=False, repr=False, compare=False)
    _e_axis_normal: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        a = _vector3(self.axis_point, "axis_point")
        u = np.asarray(_vector3(self.axis_direction, "axis_direction"))
        norm = float(np.linalg.norm(u))
        if not norm > 0.0:
            raise ParameterError("axis_direction: must be a nonzero vector")
        u = u / norm
        if not (math.isfinite(self.r_in) and self.r_in >= 0.0):
            raise ParameterError(f"r_in: need a finite radius >= 0 m, got {self.r_in!r}")
        if not (math.isfinite(self.r_out) and self.r_out > self.r_in):
            raise ParameterError(
                f"r_out: need a finite radius > r_in = {self.r_in}, got {self.r_out!r}"
            )
        if math.isnan(self.z_min) or self.z_min == math.inf:
            raise ParameterError(f"z_min: need a float < +inf (or -inf), got {self.z_min!r}")
        if math.isnan(self.z_max) or not self.z_max > self.z_min:
            raise ParameterError(f"z_max: need a float > z_min = {self.z_min}, got {self.z_max!r}")
        object.__setattr__(self, "axis_point", a)
        object.__setattr__(self, "axis_direction", (float(u[0]), float(u[1]), float(u[2])))
        object.__setattr__(self, "_a", frozen(a))
        object.__setattr__(self, "_u", frozen(u))
        object.__setattr__(self, "_e_axis_normal", frozen(unit_perpendicular(u)))

    def evaluate(self, p: npt.ArrayLike) -> RegionDistance:
        """Signed distance of ``p`` and its gradient; see :meth:`Region.evaluate`."""
        x = as_vector(p, 3, "p") - self._a
        h = float(x @ self._u)
        x_perp = x - h * self._u
        rho = math.sqrt(float(x_perp @ x_perp))
        e_rho = x_perp / rho if rho >= _AXIS_TOLERANCE else self._e_axis_normal
        # Radial slab: signed distance q_rad and its gradient (outward: +e_rho at the outer
        # cylinder, -e_rho at the inner one).
        q_rad = rho - self.r_out
        g_rad = e_rho
        if self.r_in > 0.0 and self.r_in - rho > q_rad:
            q_rad = self.r_in - rho
            g_rad = -e_rho
        # Axial slab; with infinite limits q_ax = -inf, which drops out of max() below.
        q_ax = h - self.z_max
        g_ax = self._u
        if self.z_min - h > q_ax:
            q_ax = self.z_min - h
            g_ax = -self._u
        if q_rad > 0.0 and q_ax > 0.0:  # outside, nearest to a rim circle
            distance = math.hypot(q_rad, q_ax)
            gradient = (q_rad * g_rad + q_ax * g_ax) / distance
        elif q_rad >= q_ax:
            distance, gradient = q_rad, g_rad
        else:
            distance, gradient = q_ax, g_ax
        return RegionDistance(distance, np.array(gradient, dtype=np.float64))


@dataclass(frozen=True)
class Box(Region):
    """A box, exact SDF.

    Inside, the gradient is the normal of the nearest face (the lowest axis index on a tie, and
    the + face when the point is on the box's mid-plane), so it is a finite unit vector
    everywhere.

    Attributes:
        centre: Centre of the box, world frame [m].
        half_extents: Half side lengths along the box's own axes [m], each > 0.
        R_world_box: Rotation of the box's axes into the world frame (identity: axis-aligned).
    """

    centre: Vector3
    half_extents: Vector3
    R_world_box: Matrix3 = _IDENTITY
    _c: FloatArray = field(init=False, repr=False, compare=False)
    _h: FloatArray = field(init=False, repr=False, compare=False)
    _R: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        c = _vector3(self.centre, "centre")
        half = _vector3(self.half_extents, "half_extents")
        if min(half) <= 0.0:
            raise ParameterError(f"half_extents: each must be > 0 m, got {half}")
        try:
            R = np.asarray(self.R_world_box, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"R_world_box: need a 3×3 rotation, got {exc}") from exc
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ParameterError(f"R_world_box: need a finite 3×3 rotation, got shape {R.shape}")
        if (
            float(np.max(np.abs(R.T @ R - np.eye(3)))) > _ROTATION_TOLERANCE
            or np.linalg.det(R) <= 0.0
        ):
            raise ParameterError("R_world_box: need an orthonormal matrix with det = +1")
        rows = tuple((float(r[0]), float(r[1]), float(r[2])) for r in R)
        object.__setattr__(self, "centre", c)
        object.__setattr__(self, "half_extents", half)
        object.__setattr__(self, "R_world_box", rows)
        object.__setattr__(self, "_c", frozen(c))
        object.__setattr__(self, "_h", frozen(half))
        object.__setattr__(self, "_R", frozen(R))

    def evaluate(self, p: npt.ArrayLike) -> RegionDistance:
        """Signed distance of ``p`` and its gradient; see :meth:`Region.evaluate`."""
        x_box = (as_array(p, (3,), "p") - self._c) @ self._R  # R_box_world (p − c)
        sign = np.where(x_box >= 0.0, 1.0, -1.0)
        q = np.abs(x_box) - self._h
        q_out = np.maximum(q, 0.0)
        outside = float(np.linalg.norm(q_out))
        if outside > 0.0:
            distance = outside
            g_box = sign * q_out / outside
        else:
            k = int(np.argmax(q))
            distance = float(q[k])
            g_box = np.zeros(3)
            g_box[k] = sign[k]
        return RegionDistance(distance, np.asarray(self._R @ g_box, dtype=np.float64))


@dataclass(frozen=True)
class Sphere(Region):
    """A ball, d = |p − centre| − radius. At the centre the gradient is +z of the world.

    Attributes:
        centre: Centre, world frame [m].
        radius: Radius [m], > 0.
    """

    centre: Vector3
    radius: float
    _c: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        c = _vector3(self.centre, "centre")
        if not (math.isfinite(self.radius) and self.radius > 0.0):
            raise ParameterError(f"radius: need a finite radius > 0 m, got {self.radius!r}")
        object.__setattr__(self, "centre", c)
        object.__setattr__(self, "_c", frozen(c))

    def evaluate(self, p: npt.ArrayLike) -> RegionDistance:
        """Signed distance of ``p`` and its gradient; see :meth:`Region.evaluate`."""
        x = as_array(p, (3,), "p") - self._c
        r = math.sqrt(float(x @ x))
        gradient = x / r if r >= _AXIS_TOLERANCE else np.array([0.0, 0.0, 1.0])
        return RegionDistance(r - self.radius, np.asarray(gradient, dtype=np.float64))

"""Motion constraint by impedance: the weights W and the reference velocity ẏ_r, Eq. (33)–(35).

The output velocity blends the person's velocity with a reference that keeps the tool safe,

    ẏ = (I − W) ẏ_r + W ẏ_fh + ẏ_fc,   W = diag(w₁ … w₆), wᵢ ∈ [0, 1]        (Eq. 33–34)

Choices made here (the paper gives no formula for W or ẏ_r):

* **Linear weights, one for all three axes** (w₁ = w₂ = w₃ = w_pos, the paper's diagonal form).
  A direction-aware W would have to stiffen only the normal of the region boundary, which a
  diagonal matrix in world axes cannot do for a boundary not aligned with those axes; the paper's
  own experiment reports the arm becoming impossible to drag at the boundary, which is this form.
* **w_pos from the signed distance d** of the contact point to the region (:mod:`comanip.regions`,
  negative inside): w_pos = 1 − S((d + m)/m) with S the C¹ smoothstep 3s² − 2s³ clamped to
  s ∈ [0, 1] and m = ``region_margin``. So w_pos = 1 deeper than m inside, falls smoothly through
  the band −m < d < 0 and is 0 on and outside the boundary. |dS/ds| ≤ 3/2 and d is 1-Lipschitz,
  so |Δw_pos| ≤ (1.5 / m) |Δp|.
* **Linear reference** v_r = −min(k_region (d + m)₊, v_region_max) ∇d: zero deep inside, pushing
  back along the inward normal from where w_pos starts to fall, like a spring whose force the
  person feels grow with depth into the band (the paper: feedback force ∝ deviation). Because
  w_pos = 0 at d = 0 while |v_r| > 0 there, a person pushing outward at any constant speed v_h
  settles strictly inside: the equilibrium (1 − S(s)) v_h = S(s) |v_r(s)|, s = (d + m)/m, has its
  root in s ∈ (0, 1). When v_r is saturated there, S(s*) = v_h / (v_h + v_region_max) and
  s* = ½ − sin(asin(1 − 2 S(s*)) / 3) (the inverse smoothstep), d* = m (s* − 1) < 0.
* **Tangent projection** (``project_on_tangent``, default on): in contact, the linear part of ẏ_r
  is projected by P_p of Eq. (30), (I − n nᵀ). Eq. (35) calls (I − W) ẏ_r + W ẏ_fh the tangential
  velocity, so ẏ_r is tangential; unprojected, its normal component would fight the force loop
  of Eq. (32) and leave a force error while the tool is held at the boundary. The projection still
  moves the tool inward (∇d · v_r = −|v_r|(1 − (∇d · n)²) ≤ 0), but not when the region boundary is
  parallel to the contact surface; there the force loop owns that direction.
* **Tool angle** θ = ∠(z_tool, −n) ∈ [0, π]. n is the normal of Eq. (28), n = f_t/|f_t|, pointing
  out of the surface toward the tool; z_tool (the Z axis of {S2}, from the sensor to the tip)
  points into the surface in contact, so "aligned" means z_tool = −n.
* **Angular weights** w₄ = w₅ = w₆ = w_rot = 1 − S((θ − θ_r + m_a)/m_a), m_a = ``angle_margin``:
  1 inside the cone deeper than m_a, 0 on and outside the cone's surface. With θ_r = 0 (the
  paper's experiments) w_rot = 0 for every θ ≥ 0, so in contact the orientation is driven by ẏ_r
  alone and the person's torque is ignored. Out of contact there is no normal and no cone:
  w_rot = ``w_rot_no_contact`` (default 1, the person orients the tool freely) and ω_r = 0.
  W jumps at the contact onset (the normal appears then); the controller's acceleration limits
  smooth that step.
* **Angular reference** ω_r = min(k_angle (θ − θ_on)₊, omega_max) · unit(z_tool × (−n)), with the
  onset θ_on = max(θ_r − m_a, 0). It turns z_tool toward −n about an axis perpendicular to both
  (so it never spins the tool about its own axis); unsaturated, θ̇ = −k_angle (θ − θ_on), an
  exponential approach. Aligned (θ = 0) gives ω_r = 0; antiparallel (θ = π, the axis undefined)
  turns about :func:`comanip.regions.unit_perpendicular` of z_tool.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np
import numpy.typing as npt

from comanip import vec3
from comanip._typing import (
    UNIT_TOLERANCE,
    FloatArray,
    as_array,
    as_vector,
    checked_unit_vector,
)
from comanip.errors import ParameterError
from comanip.regions import Region, unit_perpendicular

_PARALLEL_TOLERANCE = 1e-12  # |z × (−n)| below which z and n count as (anti)parallel


@dataclass(frozen=True)
class SafetyParams:
    """Parameters of the region and cone constraint.

    Attributes:
        region_margin: Width m [m] of the band inside the region boundary where w_pos falls
            from 1 to 0 and the push back ẏ_r starts, > 0.
        k_region: Gain [1/s] of the push back, |v_r| = k_region (d + m) before saturation, > 0.
        v_region_max: Largest push-back speed [m/s], > 0.
        theta_r: Half-angle θ_r [rad] of the safe cone about −n, in [0, π).
        angle_margin: Width m_a [rad] of the band inside the cone where w_rot falls to 0, > 0.
        k_angle: Gain [1/s] turning the tool axis toward the cone, > 0.
        omega_max: Largest turning speed [rad/s], > 0.
        project_on_tangent: Project the linear ẏ_r on the contact's tangent plane, Eq. (30).
        w_rot_no_contact: Angular weight [-] with no contact normal, in [0, 1].
    """

    region_margin: float = 0.02
    k_region: float = 2.5
    v_region_max: float = 0.05
    theta_r: float = 0.0
    angle_margin: float = math.radians(5.0)
    k_angle: float = 2.0
    omega_max: float = 0.5
    project_on_tangent: bool = True
    w_rot_no_contact: float = 1.0

    def __post_init__(self) -> None:
        for name in (
            "region_margin",
            "k_region",
            "v_region_max",
            "angle_margin",
            "k_angle",
            "omega_max",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name}: need a finite value > 0, got {value!r}")
        if not (math.isfinite(self.theta_r) and 0.0 <= self.theta_r < math.pi):
            raise ParameterError(f"theta_r: need an angle in [0, π) rad, got {self.theta_r!r}")
        if not (math.isfinite(self.w_rot_no_contact) and 0.0 <= self.w_rot_no_contact <= 1.0):
            raise ParameterError(
                f"w_rot_no_contact: need a weight in [0, 1], got {self.w_rot_no_contact!r}"
            )


@dataclass(frozen=True)
class SafetyOutput:
    """Result of :func:`safety_command`.

    Attributes:
        W: Diagonal of W, Eq. (33), shape (6,), [linear ×3, angular ×3], each in [0, 1].
        ydot_r: Reference velocity ẏ_r [v; ω], world axes at the contact point, (6,),
            [m/s] and [rad/s].
        signed_distance: d of the contact point to the region [m], negative inside; None
            when no region is set.
        tool_angle: θ = ∠(z_tool, −n) [rad] in [0, π]; None with no contact normal.
        outside_region: d > 0.
        outside_cone: θ > θ_r (False with no contact normal).
    """

    W: FloatArray
    ydot_r: FloatArray
    signed_distance: float | None
    tool_angle: float | None
    outside_region: bool
    outside_cone: bool

    def __post_init__(self) -> None:
        W = as_array(self.W, (6,), "W").copy()
        if not (float(W.min()) >= 0.0 and float(W.max()) <= 1.0):
            raise ParameterError(f"W: each weight must be in [0, 1], got {W}")
        ydot_r = as_array(self.ydot_r, (6,), "ydot_r").copy()
        W.setflags(write=False)
        ydot_r.setflags(write=False)
        object.__setattr__(self, "W", W)
        object.__setattr__(self, "ydot_r", ydot_r)

    @property
    def in_contact(self) -> bool:
        """Whether a contact normal was given (and so the cone applies)."""
        return self.tool_angle is not None


def _unit3(value: npt.ArrayLike, name: str) -> vec3.Vec3:
    """:func:`checked_unit_vector` as floats; the quick path for a (3,) float64 array."""
    if isinstance(value, np.ndarray) and value.shape == (3,) and value.dtype == np.float64:
        v = value.tolist()
        if all(map(math.isfinite, v)):
            norm = vec3.norm(v)  # checked_unit_vector's sqrt(v · v)
            if abs(norm - 1.0) <= UNIT_TOLERANCE:
                return (v[0] / norm, v[1] / norm, v[2] / norm)
    a, b, c = checked_unit_vector(value, name).tolist()  # the checks, and their errors
    return (a, b, c)


def _falling_smoothstep(s: float) -> float:
    """1 − (3s² − 2s³) with s clamped to [0, 1]: 1 for s ≤ 0, 0 for s ≥ 1, C¹."""
    s = min(max(s, 0.0), 1.0)
    return 1.0 - s * s * (3.0 - 2.0 * s)


def position_weight(d: float, params: SafetyParams) -> float:
    """Linear weight w_pos ∈ [0, 1] from the signed distance d [m] (module docstring)."""
    m = params.region_margin
    return _falling_smoothstep((d + m) / m)


def rotation_weight(theta: float, params: SafetyParams) -> float:
    """Angular weight w_rot ∈ [0, 1] from the tool angle θ [rad] (module docstring)."""
    m_a = params.angle_margin
    return _falling_smoothstep((theta - params.theta_r + m_a) / m_a)


def tool_angle(z_tool: npt.ArrayLike, n: npt.ArrayLike) -> float:
    """Angle θ between the tool axis and −n, in [0, π] [rad].

    Computed as atan2(|z × (−n)|, z · (−n)), accurate near 0 and π where acos is not.

    Args:
        z_tool: Tool axis (Z of {S2}, toward the tip), unit, world axes, (3,).
        n: Contact normal of Eq. (28), unit, out of the surface, world axes, (3,).

    Raises:
        ShapeError: If either is not a finite unit 3-vector.
    """
    return _tool_angle(_unit3(z_tool, "z_tool"), _unit3(n, "n"))


def _tool_angle(z: vec3.Vec3, n: vec3.Vec3) -> float:
    axis = vec3.cross(n, z)  # z × (−n)
    return math.atan2(math.sqrt(vec3.dot(axis, axis)), -vec3.dot(z, n))


def region_velocity(d: float, gradient: npt.ArrayLike, params: SafetyParams) -> FloatArray:
    """Linear part of ẏ_r: v_r = −min(k_region (d + m)₊, v_region_max) ∇d, [m/s], (3,).

    Args:
        d: Signed distance [m] of the contact point, negative inside.
        gradient: ∇d, the outward unit normal, (3,).
        params: Gains and limits.
    """
    g = as_array(gradient, (3,), "gradient").tolist()
    return np.array(_region_velocity(d, (g[0], g[1], g[2]), params))


def _region_velocity(d: float, g: vec3.Vec3, params: SafetyParams) -> vec3.Vec3:
    speed = min(params.k_region * max(d + params.region_margin, 0.0), params.v_region_max)
    if speed == 0.0:
        return (0.0, 0.0, 0.0)
    return (-speed * g[0], -speed * g[1], -speed * g[2])


def orientation_velocity(
    z_tool: npt.ArrayLike, n: npt.ArrayLike, params: SafetyParams
) -> FloatArray:
    """Angular part of ẏ_r: ω_r turning z_tool toward −n, [rad/s], world axes, (3,).

    Args:
        z_tool: Tool axis, unit, world axes, (3,).
        n: Contact normal of Eq. (28), unit, out of the surface, (3,).
        params: θ_r, margin, gain and limit.

    Raises:
        ShapeError: If either vector is not a finite unit 3-vector.
    """
    return np.array(_orientation_velocity(_unit3(z_tool, "z_tool"), _unit3(n, "n"), params))


def _orientation_velocity(z: vec3.Vec3, n: vec3.Vec3, params: SafetyParams) -> vec3.Vec3:
    axis = vec3.cross(n, z)  # z × (−n)
    sin_theta = math.sqrt(vec3.dot(axis, axis))
    cos_theta = -vec3.dot(z, n)
    theta = math.atan2(sin_theta, cos_theta)
    theta_on = max(params.theta_r - params.angle_margin, 0.0)
    speed = min(params.k_angle * max(theta - theta_on, 0.0), params.omega_max)
    if speed == 0.0:
        return (0.0, 0.0, 0.0)
    if sin_theta > _PARALLEL_TOLERANCE:
        return (
            speed * axis[0] / sin_theta,
            speed * axis[1] / sin_theta,
            speed * axis[2] / sin_theta,
        )
    if cos_theta > 0.0:  # aligned to rounding: nothing to turn
        return (0.0, 0.0, 0.0)
    a, b, c = (speed * unit_perpendicular(np.array(z))).tolist()  # antiparallel
    return (a, b, c)


def safety_command(
    p_contact: npt.ArrayLike,
    z_tool: npt.ArrayLike,
    normal: npt.ArrayLike | None,
    region: Region | None,
    params: SafetyParams,
) -> SafetyOutput:
    """W (Eq. 33) and ẏ_r for the current contact point, tool axis and contact normal.

    Args:
        p_contact: Contact point {C2} in the world frame [m], (3,).
        z_tool: Tool axis (Z of {S2}), unit, world axes, (3,).
        normal: Contact normal n of Eq. (28), unit, world axes, (3,); None out of contact.
        region: The safe region y_r; None for no region (w_pos = 1, no push back).
        params: Margins, gains and limits.

    Raises:
        ShapeError: If a vector has the wrong shape, is not finite, or is not unit.
    """
    p = as_vector(p_contact, 3, "p_contact")
    z = _unit3(z_tool, "z_tool")
    d: float | None
    v_r: vec3.Vec3 = (0.0, 0.0, 0.0)
    if region is None:
        d, w_pos = None, 1.0
    else:
        d, g = region.evaluate(p)
        w_pos = position_weight(d, params)
        g0, g1, g2 = g.tolist()
        v_r = _region_velocity(d, (g0, g1, g2), params)
    omega_r: vec3.Vec3 = (0.0, 0.0, 0.0)
    if normal is None:
        theta: float | None = None
        w_rot = params.w_rot_no_contact
        outside_cone = False
    else:
        n = _unit3(normal, "normal")
        theta = _tool_angle(z, n)
        w_rot = rotation_weight(theta, params)
        omega_r = _orientation_velocity(z, n, params)
        outside_cone = theta > params.theta_r
        if params.project_on_tangent:
            along = vec3.dot(n, v_r)
            v_r = (v_r[0] - n[0] * along, v_r[1] - n[1] * along, v_r[2] - n[2] * along)
    # Built from values checked above (weights in [0, 1] by construction), not re-checked.
    out = object.__new__(SafetyOutput)
    W = np.array([w_pos, w_pos, w_pos, w_rot, w_rot, w_rot])
    ydot_r = np.array([*v_r, *omega_r])
    W.setflags(write=False)
    ydot_r.setflags(write=False)
    for name, value in (
        ("W", W),
        ("ydot_r", ydot_r),
        ("signed_distance", d),
        ("tool_angle", theta),
        ("outside_region", d is not None and d > 0.0),
        ("outside_cone", outside_cone),
    ):
        object.__setattr__(out, name, value)
    return out


@nb.njit(
    nb.float64[::1](nb.float64[:], nb.float64[:], nb.float64[::1], nb.float64[::1]), cache=True
)
def blend(
    W: FloatArray, ydot_r: FloatArray, ydot_fh: FloatArray, ydot_fc: FloatArray
) -> FloatArray:  # pragma: no cover (compiled; tested through its wrappers)
    """ẏ = (I − W) ẏ_r + W ẏ_fh + ẏ_fc (Eq. 34), each (6,); nothing checked (the controller's
    tick calls it)."""
    out = np.empty(6)
    for i in range(6):
        w = W[i]
        out[i] = (1.0 - w) * ydot_r[i] + w * ydot_fh[i] + ydot_fc[i]
    return out


def tangential_velocity(
    W: npt.ArrayLike, ydot_r: npt.ArrayLike, ydot_fh: npt.ArrayLike
) -> FloatArray:
    """ẏ_t = (I − W) ẏ_r + W ẏ_fh, Eq. (35) (:func:`blend` with no force part).

    Args:
        W: Diagonal of W, (6,), each in [0, 1].
        ydot_r: Reference velocity, (6,).
        ydot_fh: Hand-guiding velocity of Eq. (31), (6,).

    Raises:
        ParameterError: If a weight is outside [0, 1].
    """
    return output_velocity(W, ydot_r, ydot_fh)


def output_velocity(
    W: npt.ArrayLike,
    ydot_r: npt.ArrayLike,
    ydot_fh: npt.ArrayLike,
    ydot_fc: npt.ArrayLike | None = None,
) -> FloatArray:
    """ẏ = (I − W) ẏ_r + W ẏ_fh + ẏ_fc, Eq. (34) (:func:`blend`).

    Args:
        W: Diagonal of W, (6,), each in [0, 1].
        ydot_r: Reference velocity, (6,).
        ydot_fh: Hand-guiding velocity of Eq. (31), (6,).
        ydot_fc: Contact-force velocity of Eq. (32), (6,); None (no contact) counts as zero.

    Raises:
        ParameterError: If a weight is outside [0, 1].
    """
    w = as_array(W, (6,), "W")
    if np.any(w < 0.0) or np.any(w > 1.0):
        raise ParameterError(f"W: each weight must be in [0, 1], got {w}")
    force = np.zeros(6) if ydot_fc is None else as_array(ydot_fc, (6,), "ydot_fc")
    return blend(
        np.array(w),  # copies: a frozen (read-only) array is not what the kernel is typed for
        np.array(as_array(ydot_r, (6,), "ydot_r")),
        np.array(as_array(ydot_fh, (6,), "ydot_fh")),
        np.array(force),
    )

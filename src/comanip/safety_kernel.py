"""The safety layer's tick compiled: W (Eq. 33), ẏ_r and the workspace's edge weight, one call.

The safety service's tick was a dozen Python calls into small compiled or numpy pieces: the
region's signed distance (:mod:`comanip.regions`), the weights and the reference of
:func:`comanip.safety.safety_command`, the curvature's feed-forward added to ω_r, the push the
person's handle wrench asks (Eq. 18, :func:`comanip.guiding.guide`, projected on the tangent
plane as Eq. 31), its joint velocity by the DLS of Eq. 20–21
(:func:`comanip.dls.solve_square`), the edge weight (:func:`comanip.edge_kernel.
edge_weight_kernel`) and the reference scaled with it (:func:`comanip.edges.scaled_reference`):
about 100 µs of call overhead a tick. :func:`safety_tick` does the same sequence in one call;
the normal's tracker (stateful, :mod:`comanip.normal_tracking`) stays in Python before it.

Inputs are float64 vectors with the layouts below; nothing is checked (the service passes a
decoded, checked message's values, the chain and parameters validated at configuration).
``tests/test_safety_kernel.py`` holds it to the Python functions to 1e-12 on random inputs,
each region kind, in and out of contact, near and at the edges.
"""

from __future__ import annotations

import math
from typing import Final

import numba as nb
import numpy as np

from . import edges
from ._typing import FloatArray
from .chain import Chain
from .dls import solve_square
from .edge_kernel import edge_weight_kernel
from .edges import EdgeParams
from .errors import ParameterError
from .guiding import GuidingParams, guide
from .model import RobotModel
from .regions import Annulus, Box, Region, Sphere
from .safety import SafetyParams

# Region vector ``g``: kind, then the kind's numbers.
G_KIND: Final = 0  # 0 none, 1 annulus, 2 box, 3 sphere
G_NONE, G_ANNULUS, G_BOX, G_SPHERE = 0.0, 1.0, 2.0, 3.0
# Annulus: axis point a (3), unit direction u (3), r_in, r_out, z_min, z_max, e_axis_normal (3)
GA_A, GA_U, GA_R_IN, GA_R_OUT, GA_Z_MIN, GA_Z_MAX, GA_E = 1, 4, 7, 8, 9, 10, 11
# Box: centre (3), half extents (3), R_world_box row-major (9)
GB_C, GB_H, GB_R = 1, 4, 7
# Sphere: centre (3), radius
GS_C, GS_R = 1, 4
G_SIZE: Final = 16

# Parameter vector ``s``.
S_REGION_MARGIN: Final = 0
S_K_REGION: Final = 1
S_V_REGION_MAX: Final = 2
S_THETA_R: Final = 3
S_ANGLE_MARGIN: Final = 4
S_K_ANGLE: Final = 5
S_OMEGA_MAX: Final = 6
S_PROJECT: Final = 7  # 1: v_r projected on the tangent plane in contact
S_W_ROT_NO_CONTACT: Final = 8
S_EDGES: Final = 9  # 1: the edge limits are on
S_DLS_M: Final = 10
S_DLS_LAMBDA_MAX: Final = 11
S_FORCE_DEADBAND: Final = 12
S_FORCE_CLAMP: Final = 13
S_TORQUE_DEADBAND: Final = 14
S_TORQUE_CLAMP: Final = 15
S_K_H: Final = 16  # 6
S_SIZE: Final = 22

# Inputs ``x``.
X_P: Final = 0  # contact point C2 [m] (3)
X_Z: Final = 3  # tool axis (3)
X_HAS_NORMAL: Final = 6
X_NORMAL: Final = 7  # (3), unit
X_HAS_RATE: Final = 10
X_RATE: Final = 11  # the normal's rate of turn, fed forward (3)
X_HAS_HANDLE: Final = 14
X_HANDLE: Final = 15  # the handle's wrench, world (6)
X_SIZE: Final = 21

# Outputs ``out``.
O_W: Final = 0  # (6): W times the edge weight
O_YDOT_R: Final = 6  # (6)
O_DISTANCE: Final = 12  # d [m], NaN with no region
O_ANGLE: Final = 13  # θ [rad], NaN out of contact
O_EDGE_WEIGHT: Final = 14
O_EDGE_LIMIT: Final = 15  # index into edge_kernel.LIMIT_NAMES, −1 for none
O_EDGE_MARGIN: Final = 16
O_SIZE: Final = 17

_AXIS_TOLERANCE: Final = 1e-12  # regions._AXIS_TOLERANCE
_PARALLEL_TOLERANCE: Final = 1e-12  # safety._PARALLEL_TOLERANCE


@nb.njit(cache=True)
def _region(g: FloatArray, p: FloatArray, grad: FloatArray) -> float:  # pragma: no cover
    """The signed distance of ``p`` and its gradient into ``grad`` (regions.*.evaluate)."""
    kind = g[G_KIND]
    if kind == G_SPHERE:
        x0, x1, x2 = p[0] - g[GS_C], p[1] - g[GS_C + 1], p[2] - g[GS_C + 2]
        r = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        if r >= _AXIS_TOLERANCE:
            grad[0], grad[1], grad[2] = x0 / r, x1 / r, x2 / r
        else:
            grad[0], grad[1], grad[2] = 0.0, 0.0, 1.0
        radius: float = g[GS_R]
        return r - radius
    if kind == G_BOX:
        xb = np.empty(3)
        for j in range(3):  # (p − c) @ R: R_box_world (p − c)
            xb[j] = (
                (p[0] - g[GB_C]) * g[GB_R + j]
                + (p[1] - g[GB_C + 1]) * g[GB_R + 3 + j]
                + (p[2] - g[GB_C + 2]) * g[GB_R + 6 + j]
            )
        sign = np.empty(3)
        q = np.empty(3)
        q_out = np.empty(3)
        for j in range(3):
            sign[j] = 1.0 if xb[j] >= 0.0 else -1.0
            q[j] = abs(xb[j]) - g[GB_H + j]
            q_out[j] = max(q[j], 0.0)
        outside = math.sqrt(q_out[0] * q_out[0] + q_out[1] * q_out[1] + q_out[2] * q_out[2])
        g_box = np.zeros(3)
        if outside > 0.0:
            distance = outside
            for j in range(3):
                g_box[j] = sign[j] * q_out[j] / outside
        else:
            k = 0
            for j in range(1, 3):
                if q[j] > q[k]:
                    k = j
            distance = q[k]
            g_box[k] = sign[k]
        for i in range(3):
            grad[i] = (
                g[GB_R + 3 * i] * g_box[0]
                + g[GB_R + 3 * i + 1] * g_box[1]
                + g[GB_R + 3 * i + 2] * g_box[2]
            )
        return distance
    # Annulus.
    x0, x1, x2 = p[0] - g[GA_A], p[1] - g[GA_A + 1], p[2] - g[GA_A + 2]
    u0, u1, u2 = g[GA_U], g[GA_U + 1], g[GA_U + 2]
    h = x0 * u0 + x1 * u1 + x2 * u2
    r0, r1, r2 = x0 - h * u0, x1 - h * u1, x2 - h * u2
    rho = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    if rho >= _AXIS_TOLERANCE:
        e0, e1, e2 = r0 / rho, r1 / rho, r2 / rho
    else:
        e0, e1, e2 = g[GA_E], g[GA_E + 1], g[GA_E + 2]
    q_rad = rho - g[GA_R_OUT]
    gr0, gr1, gr2 = e0, e1, e2
    r_in = g[GA_R_IN]
    if r_in > 0.0 and r_in - rho > q_rad:
        q_rad = r_in - rho
        gr0, gr1, gr2 = -e0, -e1, -e2
    q_ax = h - g[GA_Z_MAX]
    ga0, ga1, ga2 = u0, u1, u2
    if g[GA_Z_MIN] - h > q_ax:
        q_ax = g[GA_Z_MIN] - h
        ga0, ga1, ga2 = -u0, -u1, -u2
    if q_rad > 0.0 and q_ax > 0.0:
        distance = math.hypot(q_rad, q_ax)
        grad[0] = (q_rad * gr0 + q_ax * ga0) / distance
        grad[1] = (q_rad * gr1 + q_ax * ga1) / distance
        grad[2] = (q_rad * gr2 + q_ax * ga2) / distance
    elif q_rad >= q_ax:
        distance = q_rad
        grad[0], grad[1], grad[2] = gr0, gr1, gr2
    else:
        distance = q_ax
        grad[0], grad[1], grad[2] = ga0, ga1, ga2
    return distance


@nb.njit(cache=True)
def _unit(a: float, b: float, c: float) -> tuple[float, float, float]:  # pragma: no cover
    norm = math.sqrt((a * a + b * b) + c * c)
    if norm == 0.0:
        return a, b, c
    return a / norm, b / norm, c / norm


@nb.njit(cache=True)
def _falling_smoothstep(s: float) -> float:  # pragma: no cover (compiled)
    s = min(max(s, 0.0), 1.0)
    return 1.0 - s * s * (3.0 - 2.0 * s)


_SIGNATURE = nb.void(
    nb.float64[::1],
    nb.float64[::1],
    nb.float64[::1],
    nb.float64[::1],
    nb.float64[:, ::1],
    nb.float64[:, :, ::1],
    nb.float64[:, ::1],
    nb.float64[:, ::1],
    nb.float64[::1],
    nb.float64[::1],
    nb.float64[::1],
    nb.float64[::1],
)


@nb.njit(_SIGNATURE, cache=True)
def safety_tick(
    x: FloatArray,
    g: FloatArray,
    s: FloatArray,
    q: FloatArray,
    J: FloatArray,
    chain_R: FloatArray,
    chain_p: FloatArray,
    chain_axis: FloatArray,
    q_min: FloatArray,
    q_max: FloatArray,
    e: FloatArray,
    out: FloatArray,
) -> None:  # pragma: no cover (compiled; tested against the Python functions)
    """W, ẏ_r, d, θ and the edge weight into ``out`` (``O_*``) for the inputs ``x``
    (``X_*``), the region ``g`` (``G_*``), the parameters ``s`` (``S_*``), q and the contact
    Jacobian J (with the sag), the chain and joint limits and the edge parameters ``e``
    (:mod:`comanip.edge_kernel`)."""
    margin = s[S_REGION_MARGIN]
    v_r = np.zeros(3)
    if g[G_KIND] == G_NONE:
        d = math.nan
        w_pos = 1.0
    else:
        grad = np.empty(3)
        d = _region(g, x[X_P : X_P + 3], grad)
        w_pos = _falling_smoothstep((d + margin) / margin)
        speed = min(s[S_K_REGION] * max(d + margin, 0.0), s[S_V_REGION_MAX])
        if speed != 0.0:
            for i in range(3):
                v_r[i] = -speed * grad[i]
    omega = np.zeros(3)
    in_contact = x[X_HAS_NORMAL] != 0.0
    # Unit vectors divided by their norm, as safety._unit3 takes them (off by ~1e-16).
    n0, n1, n2 = _unit(x[X_NORMAL], x[X_NORMAL + 1], x[X_NORMAL + 2])
    if not in_contact:
        theta = math.nan
        w_rot = s[S_W_ROT_NO_CONTACT]
    else:
        z0, z1, z2 = _unit(x[X_Z], x[X_Z + 1], x[X_Z + 2])
        # axis = n × z (= z × (−n)), θ = atan2(|axis|, −z · n)
        a0, a1, a2 = n1 * z2 - n2 * z1, n2 * z0 - n0 * z2, n0 * z1 - n1 * z0
        sin_theta = math.sqrt((a0 * a0 + a1 * a1) + a2 * a2)
        cos_theta = -((z0 * n0 + z1 * n1) + z2 * n2)
        theta = math.atan2(sin_theta, cos_theta)
        m_a = s[S_ANGLE_MARGIN]
        w_rot = _falling_smoothstep((theta - s[S_THETA_R] + m_a) / m_a)
        theta_on = max(s[S_THETA_R] - m_a, 0.0)
        speed = min(s[S_K_ANGLE] * max(theta - theta_on, 0.0), s[S_OMEGA_MAX])
        if speed != 0.0:
            if sin_theta > _PARALLEL_TOLERANCE:
                omega[0] = speed * a0 / sin_theta
                omega[1] = speed * a1 / sin_theta
                omega[2] = speed * a2 / sin_theta
            elif cos_theta <= 0.0:  # antiparallel: about a fixed perpendicular of z
                k = 0
                if abs(z1) < abs(z0):
                    k = 1
                if abs(z2) < abs(z0 if k == 0 else z1):
                    k = 2
                e_k = np.zeros(3)
                e_k[k] = 1.0
                v0 = z1 * e_k[2] - z2 * e_k[1]
                v1 = z2 * e_k[0] - z0 * e_k[2]
                v2 = z0 * e_k[1] - z1 * e_k[0]
                size = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
                omega[0] = speed * (v0 / size)
                omega[1] = speed * (v1 / size)
                omega[2] = speed * (v2 / size)
        if s[S_PROJECT] != 0.0:
            along = (n0 * v_r[0] + n1 * v_r[1]) + n2 * v_r[2]
            v_r[0] -= n0 * along
            v_r[1] -= n1 * along
            v_r[2] -= n2 * along
    W = np.empty(6)
    ydot_r = np.empty(6)
    for i in range(3):
        W[i], W[3 + i] = w_pos, w_rot
        ydot_r[i], ydot_r[3 + i] = v_r[i], omega[i]
    if x[X_HAS_RATE] != 0.0:
        for i in range(3):
            ydot_r[3 + i] += x[X_RATE + i]
    weight, limit, at = 1.0, -1, math.nan
    if s[S_EDGES] != 0.0:
        push = np.zeros(6)
        if x[X_HAS_HANDLE] != 0.0:
            push = guide(
                x[X_HANDLE : X_HANDLE + 6],
                s[S_K_H : S_K_H + 6],
                s[S_FORCE_DEADBAND],
                s[S_FORCE_CLAMP],
                s[S_TORQUE_DEADBAND],
                s[S_TORQUE_CLAMP],
            )
            if in_contact:  # Eq. (31): in contact the push is on the tangent plane
                along = (n0 * push[0] + n1 * push[1]) + n2 * push[2]
                push[0] -= n0 * along
                push[1] -= n1 * along
                push[2] -= n2 * along
        ydot = np.empty(6)
        moving = False
        for i in range(6):
            ydot[i] = W[i] * push[i] + (1.0 - W[i]) * ydot_r[i]
            moving = moving or ydot[i] != 0.0
        if moving:
            qd_push, _ = solve_square(J, ydot, s[S_DLS_M], s[S_DLS_LAMBDA_MAX])
            weight, limit, at = edge_weight_kernel(
                q, qd_push, chain_R, chain_p, chain_axis, q_min, q_max, e
            )
    for i in range(6):
        out[O_W + i] = W[i] * weight
        r = ydot_r[i]
        if weight < 1.0:
            rest = 1.0 - weight * W[i]
            if rest > 0.0:
                r = weight * (1.0 - W[i]) / rest * ydot_r[i]
        out[O_YDOT_R + i] = r
    out[O_DISTANCE] = d
    out[O_ANGLE] = theta
    out[O_EDGE_WEIGHT] = weight
    out[O_EDGE_LIMIT] = limit
    out[O_EDGE_MARGIN] = at


def region_vector(region: Region | None) -> FloatArray:
    """The region ``g`` of :func:`safety_tick` (layout ``G_*``) for a :mod:`comanip.regions`
    region, or None for no region."""
    g = np.zeros(G_SIZE)
    if region is None:
        g[G_KIND] = G_NONE
    elif isinstance(region, Annulus):
        g[G_KIND] = G_ANNULUS
        g[GA_A : GA_A + 3], g[GA_U : GA_U + 3] = region._a, region._u
        g[GA_R_IN], g[GA_R_OUT] = region.r_in, region.r_out
        g[GA_Z_MIN], g[GA_Z_MAX] = region.z_min, region.z_max
        g[GA_E : GA_E + 3] = region._e_axis_normal
    elif isinstance(region, Box):
        g[G_KIND] = G_BOX
        g[GB_C : GB_C + 3], g[GB_H : GB_H + 3] = region._c, region._h
        g[GB_R : GB_R + 9] = np.asarray(region._R).ravel()
    elif isinstance(region, Sphere):
        g[G_KIND] = G_SPHERE
        g[GS_C : GS_C + 3], g[GS_R] = region._c, region.radius
    else:
        raise ParameterError(f"safety kernel: no compiled form of {type(region).__name__}")
    return g


def edge_arguments(
    chain: Chain, robot: RobotModel, params: EdgeParams
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """(chain_R, chain_p, chain_axis, q_min, q_max, e): :func:`safety_tick`'s arguments for the
    edges, on ``robot``'s chain (the one the tick's contact pass walks) and joint limits."""
    q_min = np.array(robot.q_min, dtype=np.float64)
    q_max = np.array(robot.q_max, dtype=np.float64)
    return (*chain.joints, q_min, q_max, edges._kernel_vector(params))


def parameter_vector(
    params: SafetyParams, edges_on: bool, edge_params: EdgeParams, guiding: GuidingParams
) -> FloatArray:
    """The parameters ``s`` of :func:`safety_tick` (layout ``S_*``)."""
    s = np.zeros(S_SIZE)
    s[S_REGION_MARGIN], s[S_K_REGION] = params.region_margin, params.k_region
    s[S_V_REGION_MAX], s[S_THETA_R] = params.v_region_max, params.theta_r
    s[S_ANGLE_MARGIN], s[S_K_ANGLE] = params.angle_margin, params.k_angle
    s[S_OMEGA_MAX] = params.omega_max
    s[S_PROJECT] = 1.0 if params.project_on_tangent else 0.0
    s[S_W_ROT_NO_CONTACT] = params.w_rot_no_contact
    s[S_EDGES] = 1.0 if edges_on else 0.0
    s[S_DLS_M], s[S_DLS_LAMBDA_MAX] = edge_params.dls_m, edge_params.dls_lambda_max
    s[S_FORCE_DEADBAND], s[S_FORCE_CLAMP] = guiding.force_deadband, guiding.force_clamp
    s[S_TORQUE_DEADBAND], s[S_TORQUE_CLAMP] = guiding.torque_deadband, guiding.torque_clamp
    s[S_K_H : S_K_H + 6] = guiding.K_h
    return s


__all__ = ["edge_arguments", "parameter_vector", "region_vector", "safety_tick"]

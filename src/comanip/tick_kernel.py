"""The controller's tick compiled with numba: contact kinematics, the hybrid law, DLS, limits.

The same equations as the reference path — :meth:`comanip.model.RobotModel.contact_kinematics`
(Eq. 1–5: sensor II's placement, δx of Eq. 2 with the weight's sag, the Jacobian of the
contact point) followed by :func:`comanip.control_law.joint_command` (Eq. 18, 28–34, 20–21
and the limits) — in one compiled call on float64 arrays, so that a tick costs microseconds
instead of the ~100 µs of Python calling into C for 3- and 6-vectors.

What differs from the reference is only how the linear algebra is evaluated, not what:

* forward kinematics walks the chain read once from the Pinocchio model (each joint's
  placement in its parent and its axis, sensor II's placement in joint 6), and the Jacobian of
  {S2} is ω_i = R_i a_i, v_i = ω_i × (p_S2 − p_i), as Pinocchio's ``LOCAL_WORLD_ALIGNED``;
* DLS factorizes J once (LU, partial pivoting): δ = |det J|; when δ > m it solves J q̇ = ẏ
  (Eq. 19), otherwise q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ ẏ (Eq. 20), which equals the reference's SVD form.

Nothing is checked here: the caller passes valid, finite inputs (decoded messages, a model
built from a checked tool description, parameters checked once). ``tests/test_tick_kernel.py``
holds it to the reference to 1e-9 on random inputs, in and out of contact, on both DLS
branches and at the UR5's singularities.

The kernel is compiled when this module is imported (explicit signatures, cached on disk by
numba), never in the middle of a tick.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Final

import numba as nb
import numpy as np

from ._typing import FloatArray
from .chain import Chain
from .control_law import ControlLawParams
from .dls import solve_square
from .errors import ParameterError
from .limits import limit_joints
from .model import RobotModel

#: Layout of the per-tick input vector ``x`` of :func:`tick`.
X_Q: Final = 0  # q [rad], 6
X_FS: Final = 6  # f_s, sensor II's axial force [N]
X_F: Final = 7  # f_tool, contact force, world axes [N], 3
X_FDOT: Final = 10  # its rate [N/s], 3
X_N: Final = 13  # the contact normal n, 3 (ignored unless X_HAS_N)
X_HAS_N: Final = 16  # 1.0 in contact (n given), 0.0 in free space
X_FH: Final = 17  # handle wrench, world axes [N, N·m], 6
X_W: Final = 23  # W, 6
X_YR: Final = 29  # ẏ_r, 6
X_QDP: Final = 35  # the previous command [rad/s], 6
X_DT: Final = 41  # the period [s]
X_LEVER_OFFSET: Final = 42  # measured minus nominal lever to C2 [m] (comanip.contact_point)
X_LIFT: Final = 43  # > 0 lifting off: retraction speed along n [m/s]; no n: no approach
X_SIZE: Final = 44

#: Layout of the constant parameter vector ``p`` (:func:`pack_params`).
P_KQ: Final = 0  # K_q, 6
P_KP: Final = 6  # K_p, 6
P_KD: Final = 12  # K_d, 6
P_KH: Final = 18  # K_h, 6
P_F_DB: Final = 24
P_F_CL: Final = 25
P_T_DB: Final = 26
P_T_CL: Final = 27
P_SETPOINT: Final = 28
P_APPROACH: Final = 29
P_KT: Final = 30
P_MAX_NORMAL: Final = 31
P_MAX_TCP: Final = 32
P_DLS_M: Final = 33
P_DLS_LMAX: Final = 34
P_QD_MAX: Final = 35
P_QDD_MAX: Final = 36
P_LENGTH: Final = 37  # tool length L [m]
P_KS: Final = 38  # spring stiffness k_s [N/m]
P_WEIGHT: Final = 39  # the tool's weight [N] (the sag)
P_TRAVEL: Final = 40  # spring travel [m]
P_SAG: Final = 41  # 1.0: δx includes the weight's sag (with_sag)
P_KENV: Final = 42  # the stiffest contact the force gain is scheduled for [N/m]; 0: none
P_SIZE: Final = 43


def pack_inputs(
    *,
    q: Sequence[float],
    f_s: float,
    f_tool: Sequence[float],
    f_tool_rate: Sequence[float],
    normal: Sequence[float] | None,
    handle: Sequence[float],
    W: Sequence[float],
    ydot_r: Sequence[float],
    qd_previous: Sequence[float],
    dt: float,
    lever_offset: float,
    lift_speed: float,
) -> FloatArray:
    """The per-tick input vector ``x`` of :func:`tick`, by name (layout ``X_*``).

    Args:
        q: Joint positions [rad], 6.
        f_s: Sensor II's axial force [N] (its z reading).
        f_tool: The contact force, world axes [N], 3.
        f_tool_rate: Its rate [N/s], 3.
        normal: The contact normal n (unit), or None in free space.
        handle: The handle wrench, world axes [N, N·m], 6.
        W: The safety weights (diagonal of W), 6.
        ydot_r: The safety reference velocity ẏ_r, 6.
        qd_previous: The previous command [rad/s], 6.
        dt: The period [s].
        lever_offset: Measured minus nominal lever to C2 [m] (:mod:`comanip.contact_point`).
        lift_speed: > 0 lifting off: the retraction speed along n [m/s]; 0 otherwise.
    """
    return np.array(
        (
            *q,
            f_s,
            *f_tool,
            *f_tool_rate,
            *(normal if normal is not None else _NO_NORMAL),
            0.0 if normal is None else 1.0,
            *handle,
            *W,
            *ydot_r,
            *qd_previous,
            dt,
            lever_offset,
            lift_speed,
        )
    )


_NO_NORMAL: Final = (0.0, 0.0, 0.0)


def pack_params(params: ControlLawParams, robot: RobotModel, with_sag: bool) -> FloatArray:
    """The constant vector ``p`` of :func:`tick` (layout ``P_*``)."""
    tool = robot.tool
    guiding = params.guiding
    p = np.zeros(P_SIZE)
    p[P_KQ : P_KQ + 6] = params.K_q
    p[P_KP : P_KP + 6] = params.force_gains.K_p
    p[P_KD : P_KD + 6] = params.force_gains.K_d
    p[P_KH : P_KH + 6] = guiding.K_h
    p[P_F_DB], p[P_F_CL] = guiding.force_deadband, guiding.force_clamp
    p[P_T_DB], p[P_T_CL] = guiding.torque_deadband, guiding.torque_clamp
    p[P_SETPOINT], p[P_APPROACH], p[P_KT] = params.setpoint, params.approach_speed, params.K_t
    p[P_MAX_NORMAL], p[P_MAX_TCP] = params.max_normal_speed, params.max_tcp_speed
    p[P_DLS_M], p[P_DLS_LMAX] = params.dls_m, params.dls_lambda_max
    p[P_QD_MAX], p[P_QDD_MAX] = params.qd_max, params.qdd_max
    p[P_LENGTH], p[P_KS] = tool.tool_length, tool.spring_stiffness
    p[P_WEIGHT], p[P_TRAVEL] = tool.weight_N, tool.spring_travel
    p[P_SAG] = 1.0 if with_sag else 0.0
    p[P_KENV] = params.stiffest_contact
    if not np.all(np.isfinite(p)):
        raise ParameterError("tick kernel: the parameters must be finite")
    return p


_F8 = nb.float64
_SIGNATURE = _F8[::1](
    _F8[::1], _F8[::1], _F8[:, :, ::1], _F8[:, ::1], _F8[:, ::1], _F8[:, ::1], _F8[::1]
)


@nb.njit(cache=True)
def _rotation(axis: FloatArray, angle: float, out: FloatArray) -> None:  # pragma: no cover
    """Rodrigues: the rotation by ``angle`` about the unit ``axis``, into ``out`` (3, 3)."""
    c, s = math.cos(angle), math.sin(angle)
    t = 1.0 - c
    x, y, z = axis[0], axis[1], axis[2]
    out[0, 0] = t * x * x + c
    out[0, 1] = t * x * y - s * z
    out[0, 2] = t * x * z + s * y
    out[1, 0] = t * x * y + s * z
    out[1, 1] = t * y * y + c
    out[1, 2] = t * y * z - s * x
    out[2, 0] = t * x * z - s * y
    out[2, 1] = t * y * z + s * x
    out[2, 2] = t * z * z + c


@nb.njit(cache=True)
def _mv3(A: FloatArray, v: FloatArray) -> FloatArray:  # pragma: no cover
    """A v for a (3, 3) A (numba's ``@`` would need SciPy's BLAS)."""
    out = np.empty(3)
    for i in range(3):
        out[i] = A[i, 0] * v[0] + A[i, 1] * v[1] + A[i, 2] * v[2]
    return out


@nb.njit(cache=True)
def _mm3(A: FloatArray, B: FloatArray) -> FloatArray:  # pragma: no cover
    """A B for (3, 3) matrices."""
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
    return out


@nb.njit(_SIGNATURE, cache=True)
def tick(
    x: FloatArray,
    p: FloatArray,
    chain_R: FloatArray,
    chain_p: FloatArray,
    chain_axis: FloatArray,
    R_s2: FloatArray,
    p_s2: FloatArray,
) -> FloatArray:  # pragma: no cover (compiled; tested against the reference)
    """One controller tick: q̇ [rad/s], shape (6,), from the inputs ``x`` (layout ``X_*``)."""
    # -- forward kinematics and the Jacobian of {S2} (LOCAL_WORLD_ALIGNED) -------------------
    R = np.eye(3)
    pos = np.zeros(3)
    joint_p = np.zeros((6, 3))
    joint_w = np.zeros((6, 3))
    Rq = np.zeros((3, 3))
    # Scalar loops only, no array expressions: numba compiles those far more slowly.
    for i in range(6):
        step = _mv3(R, chain_p[i])
        for k in range(3):
            pos[k] += step[k]
            joint_p[i, k] = pos[k]
        R = _mm3(R, chain_R[i])
        w = _mv3(R, chain_axis[i])
        for k in range(3):
            joint_w[i, k] = w[k]
        _rotation(chain_axis[i], x[X_Q + i], Rq)
        R = _mm3(R, Rq)
    offset = _mv3(R, p_s2)
    z = np.empty(3)  # the tool axis: Z of {S2}
    for k in range(3):
        z[k] = R[k, 0] * R_s2[0, 2] + R[k, 1] * R_s2[1, 2] + R[k, 2] * R_s2[2, 2]
    # δx of Eq. (2): the axial force, plus the tool's weight when with_sag.
    k_s = p[P_KS]
    sag = max(p[P_WEIGHT] * (1.0 + z[2]), 0.0) / k_s if p[P_SAG] > 0.0 else 0.0
    delta_x = min(abs(abs(x[X_FS]) + sag * k_s) / k_s, p[P_TRAVEL])
    # The contact point C2 on the tool axis at L − δx (Eq. 3, 5), corrected by the lever the
    # contact torque measures (0 without a measurement): v_C2 = ω_i × (p_C2 − p_i).
    lever = p[P_LENGTH] - delta_x + x[X_LEVER_OFFSET]
    p_C2 = np.empty(3)
    for k in range(3):
        p_C2[k] = pos[k] + offset[k] + z[k] * lever
    J = np.zeros((6, 6))
    for i in range(6):
        w0, w1, w2 = joint_w[i, 0], joint_w[i, 1], joint_w[i, 2]
        r0, r1, r2 = p_C2[0] - joint_p[i, 0], p_C2[1] - joint_p[i, 1], p_C2[2] - joint_p[i, 2]
        J[0, i] = w1 * r2 - w2 * r1
        J[1, i] = w2 * r0 - w0 * r2
        J[2, i] = w0 * r1 - w1 * r0
        J[3, i], J[4, i], J[5, i] = w0, w1, w2
    # -- Eq. (18): hand guiding, with deadband and clamp ------------------------------------
    fh = X_FH
    norm_f = math.sqrt(x[fh] * x[fh] + x[fh + 1] * x[fh + 1] + x[fh + 2] * x[fh + 2])
    norm_t = math.sqrt(x[fh + 3] * x[fh + 3] + x[fh + 4] * x[fh + 4] + x[fh + 5] * x[fh + 5])
    a = 0.0 if norm_f <= p[P_F_DB] else (min(norm_f, p[P_F_CL]) - p[P_F_DB]) / norm_f
    b = 0.0 if norm_t <= p[P_T_DB] else (min(norm_t, p[P_T_CL]) - p[P_T_DB]) / norm_t
    ydot_h = np.empty(6)
    ydot_fh = np.empty(6)
    for i in range(6):
        ydot_h[i] = p[P_KH + i] * (x[fh + i] * (a if i < 3 else b))
        ydot_fh[i] = ydot_h[i]
    ydot_fc = np.zeros(6)
    if x[X_HAS_N] == 0.0:  # free space: P_p = I, the approach along the tool axis
        approach = p[P_APPROACH] if x[X_LIFT] <= 0.0 else 0.0  # none after a lift
        for i in range(3):
            ydot_fc[i] = approach * z[i]
    else:
        n = np.empty(3)
        size = math.sqrt(x[X_N] ** 2 + x[X_N + 1] ** 2 + x[X_N + 2] ** 2)
        for i in range(3):
            n[i] = x[X_N + i] / size  # Eq. (28)
        across = n[0] * ydot_h[0] + n[1] * ydot_h[1] + n[2] * ydot_h[2]
        lifting = x[X_LIFT] > 0.0  # letting go: no projection, no pressing (control_law)
        for i in range(3):  # Eq. (31): ẏ_fh = P_p ẏ_h
            ydot_fh[i] = ydot_h[i] if lifting else ydot_h[i] - n[i] * across
        # Eq. (32) with H linear: [n nᵀ (K_p C₁₁ (f_t − f_d n) + K_d C₁₁ ḟ_t); 0],
        # C₁₁ e = J_v K_q⁻¹ J_vᵀ e.
        f0, f1, f2 = x[X_F], x[X_F + 1], x[X_F + 2]
        d0, d1, d2 = x[X_FDOT], x[X_FDOT + 1], x[X_FDOT + 2]
        fd = p[P_SETPOINT]
        e0, e1, e2 = f0 - fd * n[0], f1 - fd * n[1], f2 - fd * n[2]
        u = np.empty(6)
        u_rate = np.empty(6)
        for j in range(6):
            u[j] = (J[0, j] * e0 + J[1, j] * e1 + J[2, j] * e2) / p[P_KQ + j]
            u_rate[j] = (J[0, j] * d0 + J[1, j] * d1 + J[2, j] * d2) / p[P_KQ + j]
        v = np.empty(3)
        for i in range(3):
            c = 0.0
            c_rate = 0.0
            for j in range(6):
                c += J[i, j] * u[j]
                c_rate += J[i, j] * u_rate[j]
            v[i] = p[P_KP + i] * c + p[P_KD + i] * c_rate
        along = n[0] * v[0] + n[1] * v[1] + n[2] * v[2]
        if p[P_KENV] > 0.0:  # the gain scheduled on the compliance along n (force_part)
            cos_a = -(z[0] * n[0] + z[1] * n[1] + z[2] * n[2])
            ratio = k_s / p[P_KENV]
            along *= (cos_a * cos_a + ratio) / (1.0 + ratio)
        for i in range(3):
            v[i] = n[i] * along
        speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        if speed > p[P_MAX_NORMAL]:
            k = p[P_MAX_NORMAL] / speed
            for i in range(3):
                v[i] = v[i] * k
        f_n = n[0] * f0 + n[1] * f1 + n[2] * f2
        for i in range(3):
            ydot_fc[i] = v[i]
            if p[P_KT] > 0.0:  # the tangential yield, K_t (I − n nᵀ) f_t
                ydot_fc[i] += p[P_KT] * (x[X_F + i] - n[i] * f_n)
            if lifting:
                ydot_fc[i] = x[X_LIFT] * n[i]
    # -- Eq. (34) and the TCP speed cap ------------------------------------------------------
    ydot = np.empty(6)
    for i in range(6):
        w_i = x[X_W + i]
        ydot[i] = (1.0 - w_i) * x[X_YR + i] + w_i * ydot_fh[i] + ydot_fc[i]
    tcp = math.sqrt(ydot[0] * ydot[0] + ydot[1] * ydot[1] + ydot[2] * ydot[2])
    if tcp > p[P_MAX_TCP]:
        k = p[P_MAX_TCP] / tcp
        for i in range(3):
            ydot[i] = ydot[i] * k
    # -- DLS (comanip.dls), then the joint limits (comanip.limits) --------------------------
    qd, _ = solve_square(J, ydot, p[P_DLS_M], p[P_DLS_LMAX])
    limit_joints(qd, x[X_QDP : X_QDP + 6], x[X_DT], p[P_QD_MAX], p[P_QDD_MAX])
    return qd


class TickKernel:
    """:func:`tick` bound to one robot and one set of gains.

    Args:
        robot: The model (its chain and tool).
        params: The law's parameters.
        with_sag: δx includes the tool's weight (as the controller's kinematics do).
    """

    def __init__(self, robot: RobotModel, params: ControlLawParams, with_sag: bool = True) -> None:
        chain = Chain.from_model(robot)
        self._args = (
            pack_params(params, robot, with_sag),
            chain.R,
            chain.p,
            chain.axis,
            chain.R_s2,
            chain.p_s2,
        )

    def __call__(self, x: FloatArray) -> FloatArray:
        """q̇ for the inputs ``x`` (float64, shape (43,), layout ``X_*``)."""
        qd: FloatArray = tick(x, *self._args)
        return qd


__all__ = ["X_SIZE", "TickKernel", "pack_inputs", "pack_params", "tick"]

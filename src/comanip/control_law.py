"""The hybrid position/impedance/force law of Fig. 3, from measured wrenches to joint speeds.

One call of :func:`joint_command` is one tick of the controller:

1. the contact normal n (Eq. 28) from the tool force, or none out of contact;
2. the projections P_f, P_p (Eq. 29–30);
3. force control along n, ẏ_fc (Eq. 32), its speed along n capped;
4. hand guiding across n, ẏ_fh = P_p K_h f_h (Eq. 31);
5. the safety blend ẏ = (I − W) ẏ_r + W ẏ_fh + ẏ_fc (Eq. 34), its TCP speed capped;
6. damped least squares q̇ = (JᵀJ + λ²I)⁻¹ Jᵀ ẏ (Eq. 20–21), then joint speed and acceleration
   limits that keep the direction (:mod:`comanip.limits`).

Out of contact there is nothing to force-control: ẏ_fc = 0, unless ``approach_speed`` > 0, in
which case the tool advances along its own axis at that speed to find the unknown surface (the
paper's experiment 2, where no person guides the arm).

:func:`law` is the law, compiled: one call on the tick's named vectors
(:mod:`comanip.tick_layout`), composed of each equation's own compiled core —
:func:`comanip.guiding.guide` (Eq. 18), :func:`comanip.hybrid.project_across` (Eq. 31),
:func:`comanip.force_control.normal_speed` (Eq. 32), :func:`comanip.safety.blend` (Eq. 34),
:func:`comanip.limits.cap_norm`, :func:`comanip.dls.solve_square` (Eq. 19–21) and
:func:`comanip.limits.limit_joints`. :func:`joint_command` is its checked wrapper, and the
controller's tick (:mod:`comanip.tick_kernel`) is the contact kinematics followed by the same
:func:`law`: the reference and the fast path are one code. The tests hold each core to the
paper's matrices (P_f, P_p, C_y, W).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from comanip import gains
from comanip._typing import FloatArray, as_array, checked_unit_vector
from comanip.dls import solve_square
from comanip.errors import ParameterError
from comanip.force_control import ForceGains, normal_speed
from comanip.guiding import GuidingParams, guide
from comanip.hybrid import project_across
from comanip.limits import cap_norm, limit_joints
from comanip.safety import blend
from comanip.tick_layout import (
    P_APPROACH,
    P_DLS_LMAX,
    P_DLS_M,
    P_F_CL,
    P_F_DB,
    P_KD,
    P_KENV,
    P_KH,
    P_KP,
    P_KQ,
    P_KS,
    P_KT,
    P_MAX_NORMAL,
    P_MAX_TCP,
    P_QD_MAX,
    P_QDD_MAX,
    P_SIZE,
    P_T_CL,
    P_T_DB,
    X_DT,
    X_F,
    X_FDOT,
    X_FH,
    X_HAS_N,
    X_LIFT,
    X_N,
    X_PROBE,
    X_QDP,
    X_SETPOINT,
    X_W,
    X_YR,
    Vector,
    pack_inputs,
)

Vec6 = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class ControlLawParams:
    """Gains and limits of the controller.

    Attributes:
        K_q: Joint drive gains of Eq. (9), (6,), [N·m·s/rad] > 0; they set C_r (Eq. 13).
        force_gains: K_p, K_d of Eq. (17).
        guiding: K_h, deadbands and clamps of Eq. (18).
        setpoint: Contact force magnitude f_d [N].
        dls_m: Manipulability threshold m of Eq. (21).
        dls_lambda_max: λ_max of Eq. (21).
        approach_speed: Out of contact, speed along the tool axis [m/s]; 0 disables.
        K_t: Tangential contact admittance [m/(N·s)] >= 0: in contact the tip yields to the
            tangential part of the contact force, ẏ += K_t (I − n nᵀ) f_t (not in the paper;
            see :func:`force_part`). 0 disables.
        stiffest_contact: The stiffest contact k_e the force gain is scheduled for [N/m]
            >= 0 (not in the paper; :func:`compliance_schedule`); 0 disables.
        spring_stiffness: The tool spring's k_s for that schedule [N/m] (the compiled tick
            takes the model's).
        max_normal_speed: Largest speed along the normal in contact [m/s] (design: 0.02).
        max_tcp_speed: Largest linear speed of the contact point [m/s] (design: 0.25).
        qd_max: Joint speed limit [rad/s] (design: 1.0).
        qdd_max: Joint acceleration limit [rad/s²] (design: 2.0).
    """

    K_q: Vec6
    force_gains: ForceGains
    guiding: GuidingParams
    setpoint: float
    dls_m: float = gains.DLS_M
    dls_lambda_max: float = gains.DLS_LAMBDA_MAX
    approach_speed: float = 0.0
    K_t: float = gains.K_T
    stiffest_contact: float = 0.0
    spring_stiffness: float = 0.0
    max_normal_speed: float = gains.MAX_NORMAL_SPEED
    max_tcp_speed: float = gains.MAX_TCP_SPEED
    qd_max: float = gains.QD_MAX
    qdd_max: float = gains.QDD_MAX

    def __post_init__(self) -> None:
        K = np.asarray(self.K_q, dtype=np.float64)
        if K.shape != (6,) or not np.all(np.isfinite(K)) or np.any(K <= 0.0):
            raise ParameterError(f"K_q: need 6 finite gains > 0, got {self.K_q!r}")
        if not (math.isfinite(self.setpoint) and self.setpoint >= 0.0):
            raise ParameterError(f"setpoint must be finite and >= 0 N, got {self.setpoint!r}")
        if not (math.isfinite(self.approach_speed) and self.approach_speed >= 0.0):
            raise ParameterError(f"approach_speed must be >= 0 m/s, got {self.approach_speed!r}")
        if not (math.isfinite(self.stiffest_contact) and self.stiffest_contact >= 0.0):
            raise ParameterError(
                f"stiffest_contact must be >= 0 N/m, got {self.stiffest_contact!r}"
            )
        if not (math.isfinite(self.K_t) and self.K_t >= 0.0):
            raise ParameterError(f"K_t must be finite and >= 0 m/(N·s), got {self.K_t!r}")
        for name in ("dls_m", "dls_lambda_max", "max_normal_speed", "max_tcp_speed", "qd_max"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.qdd_max) and self.qdd_max > 0.0):
            raise ParameterError(f"qdd_max must be finite and > 0, got {self.qdd_max!r}")


class ControlInputs(NamedTuple):
    """What one tick of the law needs, all in world axes.

    Attributes:
        J: Contact-point Jacobian (6, 6), rows [v; ω].
        z_tool: Unit tool axis (z of {S2}), (3,).
        f_tool: Filtered contact force of the surface on the tool [N], (3,).
        fdot_tool: Its derivative from the filter [N/s], (3,).
        normal: Contact normal n (out of the surface) or None out of contact.
        f_handle: Handle wrench applied by the person [N, N·m], (6,).
        W: Diagonal of the weight matrix of Eq. (33), (6,).
        ydot_r: Reference velocity of Eq. (34) [m/s, rad/s], (6,).
        qd_previous: The previous joint command [rad/s], (6,).
        dt: Time since the previous command [s].
        lift_speed: In contact, > 0 while the person lifts the tool off
            (:mod:`comanip.lift_off`): no pressing, the tool retracts along n at this speed
            [m/s] and the person's push is not projected (P_p = I); 0: Eq. (31)–(32). Out of
            contact, > 0 after a lift: no approach.
        setpoint: This tick's contact force setpoint [N] (:mod:`comanip.touch`); None: the
            parameters' f_d.
        probe: The probe's stroke velocity [m/s], (3,) (:mod:`comanip.probe`), added to the
            guiding velocity in contact before Eq. (31); None: no stroke.

    Vectors are arrays or sequences of floats (a message's tuples, as they are).
    """

    J: FloatArray
    z_tool: Vector
    f_tool: Vector
    fdot_tool: Vector
    normal: Vector | None
    f_handle: Vector
    W: Vector
    ydot_r: Vector
    qd_previous: Vector
    dt: float
    lift_speed: float = 0.0
    setpoint: float | None = None
    probe: Vector | None = None


class ControlOutput(NamedTuple):
    """One tick's result and its parts, for logging and tests."""

    qd: FloatArray  # (6,) the joint command [rad/s], after limits
    ydot: FloatArray  # (6,) Eq. (34) after the TCP cap
    ydot_fc: FloatArray  # (6,) force part, Eq. (32)
    ydot_fh: FloatArray  # (6,) hand-guiding part, Eq. (31)
    damping_squared: float  # λ² of Eq. (21)


_F8 = nb.float64


@nb.njit(_F8(_F8, _F8, _F8), cache=True)
def compliance_schedule(cos_angle: float, spring_stiffness: float, stiffest: float) -> float:
    """The force gain's scale at an angle α between the tool axis and the normal (cos α).

    The force loop of Eq. (32) turns a force error into a speed along n; the force answers
    that speed through the stiffness along n of the spring and the contact in series. The
    spring (k_s, one DOF along the tool axis) gives along n only its cos² α share, the
    contact (k_e) all of it: 1/k_n = cos² α / k_s + 1/k_e. The loop's gain is k_n times the
    commanded admittance, so the tool spring's loop, tuned at α = 0, becomes up to k_e/k_s
    times faster — 500 times on a stiff part — as the normal leaves the tool's axis, and
    rings up against the loop's delays. Scaling the admittance by k_n(0)/k_n(α),

        s(α) = (cos² α + k_s/k_e) / (1 + k_s/k_e),

    keeps the loop's gain at its α = 0 value for any contact up to k_e (softer ones are
    slower, never faster). With ``stiffest`` = 0 there is no schedule (s = 1).
    """
    if stiffest <= 0.0:
        return 1.0
    ratio = spring_stiffness / stiffest
    return (cos_angle * cos_angle + ratio) / (1.0 + ratio)


def pack_params(params: ControlLawParams, spring_stiffness: float) -> FloatArray:
    """The law's constant vector ``p`` (layout ``P_*`` of :mod:`comanip.tick_layout`).

    Args:
        params: The checked gains and limits.
        spring_stiffness: The tool spring's k_s for the force gain's schedule [N/m].
    """
    guiding = params.guiding
    p = np.zeros(P_SIZE)
    p[P_KQ : P_KQ + 6] = params.K_q
    p[P_KP : P_KP + 6] = params.force_gains.K_p
    p[P_KD : P_KD + 6] = params.force_gains.K_d
    p[P_KH : P_KH + 6] = guiding.K_h
    p[P_F_DB], p[P_F_CL] = guiding.force_deadband, guiding.force_clamp
    p[P_T_DB], p[P_T_CL] = guiding.torque_deadband, guiding.torque_clamp
    p[P_APPROACH], p[P_KT] = params.approach_speed, params.K_t
    p[P_MAX_NORMAL], p[P_MAX_TCP] = params.max_normal_speed, params.max_tcp_speed
    p[P_DLS_M], p[P_DLS_LMAX] = params.dls_m, params.dls_lambda_max
    p[P_QD_MAX], p[P_QDD_MAX] = params.qd_max, params.qdd_max
    p[P_KS], p[P_KENV] = spring_stiffness, params.stiffest_contact
    if not np.all(np.isfinite(p)):
        raise ParameterError("control law: the parameters must be finite")
    return p


_LAW_SIGNATURE = (
    "Tuple((float64[::1], float64[::1], float64[::1], float64[::1], float64))"
    "(float64[::1], float64[::1], float64[:, ::1], float64[::1])"
)


@nb.njit(_LAW_SIGNATURE, cache=True)
def law(
    x: FloatArray, p: FloatArray, J: FloatArray, z: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]:  # pragma: no cover
    """One tick of the hybrid law on the inputs ``x`` and parameters ``p``
    (:mod:`comanip.tick_layout`), the contact point's Jacobian ``J`` and the tool axis ``z``.

    Returns:
        q̇ after the limits, ẏ of Eq. (34) after the TCP cap, ẏ_fc (Eq. 32), ẏ_fh (Eq. 31),
        and λ² of Eq. (21). Nothing is checked: :func:`joint_command` is the checked call.
    """
    ydot_h = guide(  # Eq. (18)
        x[X_FH : X_FH + 6], p[P_KH : P_KH + 6], p[P_F_DB], p[P_F_CL], p[P_T_DB], p[P_T_CL]
    )
    ydot_fh = ydot_h.copy()
    ydot_fc = np.zeros(6)
    lifting = x[X_LIFT] > 0.0
    if x[X_HAS_N] == 0.0:  # free space: P_p = I, the approach along the tool axis
        approach = p[P_APPROACH] if not lifting else 0.0  # none after a lift
        for i in range(3):
            ydot_fc[i] = approach * z[i]
    else:
        n = np.empty(3)
        size = math.sqrt(x[X_N] ** 2 + x[X_N + 1] ** 2 + x[X_N + 2] ** 2)
        for i in range(3):
            n[i] = x[X_N + i] / size  # Eq. (28)
        f = x[X_F : X_F + 3]
        if lifting:  # letting go: retract along n, no pressing, no projection
            for i in range(3):
                ydot_fc[i] = x[X_LIFT] * n[i]
        else:
            for i in range(3):  # the probe's stroke slides as a push would (comanip.probe)
                ydot_fh[i] += x[X_PROBE + i]
            project_across(ydot_fh, n)  # Eq. (31)
            along = normal_speed(  # Eq. (32)
                J,
                p[P_KQ : P_KQ + 6],
                p[P_KP : P_KP + 6],
                p[P_KD : P_KD + 6],
                f,
                x[X_FDOT : X_FDOT + 3],
                n,
                x[X_SETPOINT],
            )
            cos_angle = -(z[0] * n[0] + z[1] * n[1] + z[2] * n[2])
            along *= compliance_schedule(cos_angle, p[P_KS], p[P_KENV])
            for i in range(3):
                ydot_fc[i] = n[i] * along
            cap_norm(ydot_fc[:3], p[P_MAX_NORMAL])
            if p[P_KT] > 0.0:  # the tangential yield, K_t (I − n nᵀ) f_t
                f_n = n[0] * f[0] + n[1] * f[1] + n[2] * f[2]
                for i in range(3):
                    ydot_fc[i] += p[P_KT] * (f[i] - n[i] * f_n)
    ydot = blend(x[X_W : X_W + 6], x[X_YR : X_YR + 6], ydot_fh, ydot_fc)  # Eq. (34)
    cap_norm(ydot[:3], p[P_MAX_TCP])
    qd, lam2 = solve_square(J, ydot, p[P_DLS_M], p[P_DLS_LMAX])  # Eq. (19)–(21)
    limit_joints(qd, x[X_QDP : X_QDP + 6], x[X_DT], p[P_QD_MAX], p[P_QDD_MAX])
    return qd, ydot, ydot_fc, ydot_fh, lam2


def joint_command(inputs: ControlInputs, params: ControlLawParams) -> ControlOutput:
    """One tick of the hybrid law, checked: Eq. (18), (28)–(34), then (19)–(21) and the limits.

    Every input is checked (shapes, finite values, a unit normal, weights in [0, 1], dt > 0),
    then :func:`law` runs, the controller's own code.

    Args:
        inputs: Measurements and the safety service's W and ẏ_r.
        params: Gains and limits.

    Returns:
        The joint command and its parts.
    """
    J = np.array(as_array(inputs.J, (6, 6), "J"), order="C")  # a writable copy, as typed
    W = as_array(inputs.W, (6,), "W")
    if np.any(W < 0.0) or np.any(W > 1.0):
        raise ParameterError(f"W: each weight must be in [0, 1], got {W}")
    if not (math.isfinite(inputs.dt) and inputs.dt > 0.0):
        raise ParameterError(f"dt must be finite and > 0, got {inputs.dt!r}")
    if not (math.isfinite(inputs.lift_speed) and inputs.lift_speed >= 0.0):
        raise ParameterError(f"lift_speed must be finite and >= 0, got {inputs.lift_speed!r}")
    if inputs.setpoint is not None and not (
        math.isfinite(inputs.setpoint) and inputs.setpoint >= 0.0
    ):
        raise ParameterError(f"setpoint must be finite and >= 0 N, got {inputs.setpoint!r}")
    normal = None if inputs.normal is None else checked_unit_vector(inputs.normal, "normal")
    x = pack_inputs(
        q=(0.0,) * 6,
        f_s=0.0,
        f_tool=as_array(inputs.f_tool, (3,), "f_tool"),
        f_tool_rate=as_array(inputs.fdot_tool, (3,), "fdot_tool"),
        normal=normal,
        handle=as_array(inputs.f_handle, (6,), "f_handle"),
        W=W,
        ydot_r=as_array(inputs.ydot_r, (6,), "ydot_r"),
        qd_previous=as_array(inputs.qd_previous, (6,), "qd_previous"),
        dt=float(inputs.dt),
        lever_offset=0.0,
        lift_speed=float(inputs.lift_speed),
        setpoint=params.setpoint if inputs.setpoint is None else float(inputs.setpoint),
        probe=None if inputs.probe is None else as_array(inputs.probe, (3,), "probe"),
    )
    z = np.array(as_array(inputs.z_tool, (3,), "z_tool"))
    qd, ydot, ydot_fc, ydot_fh, lam2 = law(x, pack_params(params, params.spring_stiffness), J, z)
    return ControlOutput(qd, ydot, ydot_fc, ydot_fh, lam2)

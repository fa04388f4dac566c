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

:func:`joint_command` is the reference: equation by equation, matrices formed, every input
checked. The controller's per-tick path is :mod:`comanip.tick_kernel`: the contact kinematics
and this law compiled into one call, held equal to the reference to 1e-9 by
tests/test_tick_kernel.py; docs/performance.md says what it bought.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from comanip import dls, gains, hybrid, limits
from comanip._typing import FloatArray, as_array
from comanip.compliance import H_LINEAR, robot_compliance, system_compliance
from comanip.errors import ParameterError
from comanip.force_control import ForceGains, force_velocity
from comanip.guiding import GuidingParams, guiding_velocity
from comanip.safety import output_velocity

Vec6 = tuple[float, float, float, float, float, float]
#: A vector: a float64 array or a sequence of floats.
Vector = FloatArray | Sequence[float]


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


class ControlOutput(NamedTuple):
    """One tick's result and its parts, for logging and tests."""

    qd: FloatArray  # (6,) the joint command [rad/s], after limits
    ydot: FloatArray  # (6,) Eq. (34) after the TCP cap
    ydot_fc: FloatArray  # (6,) force part, Eq. (32)
    ydot_fh: FloatArray  # (6,) hand-guiding part, Eq. (31)
    damping_squared: float  # λ² of Eq. (21)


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


def force_part(inputs: ControlInputs, params: ControlLawParams, P_f: FloatArray) -> FloatArray:
    """ẏ_fc: Eq. (32) in contact (normal speed capped), the approach out of contact.

    In contact, ``K_t`` adds a tangential yield to the contact force. A friction force stuck
    in the contact tilts the measured force, hence the normal of Eq. (28), by up to atan(μ); the
    tool then aligns with the tilted force and the stuck force stays. Yielding along it relaxes
    the stuck part; while sliding it only slows the tip by K_t μ |f|.
    """
    if inputs.normal is None:
        ydot_fc = np.zeros(6)
        if inputs.lift_speed <= 0.0:
            ydot_fc[:3] = params.approach_speed * np.asarray(inputs.z_tool)
        return ydot_fc
    if inputs.lift_speed > 0.0:  # letting go: retract along n, no pressing
        ydot_fc = np.zeros(6)
        ydot_fc[:3] = inputs.lift_speed * np.asarray(inputs.normal)
        return ydot_fc
    C_y = system_compliance(robot_compliance(inputs.J, params.K_q), H_LINEAR)
    ydot_fc = force_velocity(
        P_f,
        C_y,
        params.force_gains,
        inputs.f_tool,
        inputs.fdot_tool,
        inputs.normal,
        params.setpoint,
    )
    if params.stiffest_contact > 0.0:
        cos_angle = -float(np.asarray(inputs.z_tool) @ np.asarray(inputs.normal))
        ydot_fc[:3] *= compliance_schedule(
            cos_angle, params.spring_stiffness, params.stiffest_contact
        )
    ydot_fc[:3] = limits.scale_to_norm(ydot_fc[:3], params.max_normal_speed)
    if params.K_t > 0.0:
        n = np.asarray(inputs.normal)
        f_tool = np.asarray(inputs.f_tool)
        f_tangential = f_tool - n * float(n @ f_tool)
        ydot_fc[:3] += params.K_t * f_tangential
    return ydot_fc


def joint_command(inputs: ControlInputs, params: ControlLawParams) -> ControlOutput:
    """One tick of the hybrid law: Eq. (28)–(34), then Eq. (20) and the limits.

    Equation by equation, with the projections and compliances as matrices, every input
    checked. The controller's per-tick path is :func:`comanip.tick_kernel.tick`, the same law.

    Args:
        inputs: Measurements and the safety service's W and ẏ_r.
        params: Gains and limits.

    Returns:
        The joint command and its parts.
    """
    J = as_array(inputs.J, (6, 6), "J")
    W = as_array(inputs.W, (6,), "W")
    ydot_r = as_array(inputs.ydot_r, (6,), "ydot_r")
    if inputs.normal is None:
        P_f, P_p = hybrid.free_space_projections()
    else:
        P_f, P_p = hybrid.projections(inputs.normal)
    ydot_fc = force_part(inputs, params, P_f)
    if inputs.lift_speed > 0.0:
        P_p = np.eye(6)
    ydot_fh = hybrid.guided_velocity(P_p, guiding_velocity(inputs.f_handle, params.guiding))
    ydot = output_velocity(W, ydot_r, ydot_fh, ydot_fc)
    ydot[:3] = limits.scale_to_norm(ydot[:3], params.max_tcp_speed)
    solution = dls.damped_least_squares(J, ydot, params.dls_m, params.dls_lambda_max)
    qd = limits.limit_joint_velocity(
        solution.qd, inputs.qd_previous, inputs.dt, params.qd_max, params.qdd_max
    )
    return ControlOutput(qd, ydot, ydot_fc, ydot_fh, solution.damping_squared)

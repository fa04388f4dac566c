"""The edges of the UR5's workspace as soft limits of the safety layer (§5.2, Eq. 33).

A person pulling the tool past the arm's reach drives the elbow through its stretched
singularity; Eq. (21)'s damping keeps the joint speeds bounded there but not the tool on the
person's line (issue 12: the tip dived 9 cm). Here the edges become limits the person feels,
as the safe region is, computed on the services' nominal model only.

**The limits**, each a margin h(q) ≥ 0 on the safe side with its joint-space gradient ∇h:

* ``elbow``: |sin q₃| − sin(elbow_min) — the arm stretched (q₃ = 0, the reach) or folded
  (q₃ = ±π); the UR5's det J holds the factor sin q₃ (:mod:`comanip.model`).
* ``wrist``: |sin q₅| − sin(wrist_min) — the axes of joints 4 and 6 aligned.
* ``shoulder``: |ρ| − shoulder_min [m], ρ = (p_w − p₁) · n the distance of the wrist point p_w
  (where the axes of joints 5 and 6 meet: joint 6's origin) from the plane through joint 1's
  axis parallel to joint 2's axis (n = unit(a₂ × z₁)); ρ is det J's third factor, up to sign.
  ∇ρ = nᵀ J_w + ((p_w − p₁) · (z₁ × n)) e₁, J_w the linear Jacobian of p_w (n turns with q₁).
* ``joint_<i>_min`` / ``joint_<i>_max``: q_i − (q_min,i + margin), (q_max,i − margin) − q_i, the
  URDF's position limits.
* ``manipulability``: δ − δ_min, δ = |det J| (any point on the flange: the point's shift is a
  unit-triangular factor). With det J = s₃ s₅ a₂ a₃ ρ', ∇δ = δ (cot q₃ e₃ + cot q₅ e₅ + ∇ρ/ρ),
  checked against finite differences in the tests. It binds where the limits above are all near
  at once.

**The weight.** The person's push asks ẏ_fh (Eq. 31); the joints would move q̇_p = J⁻¹ ẏ_fh
(DLS, Eq. 20, equal to J⁻¹ away from the singularities the limits keep the arm from), so each
margin would change at ḣ_p = ∇h · q̇_p. The edge weight is the largest w ≤ 1 that keeps every
margin falling no faster than ``rate`` times itself (a control barrier, Ames et al. 2019):

    w_edge = min(1, minᵢ over ḣ_p,i < 0 of rate · max(hᵢ, 0) / (−ḣ_p,i))

(a closing rate −ḣ_p,i of at most 1e-12 counts as none: the rounding of a gradient entry that
is zero by the chain's structure must not stop a push on a crossed margin dead)

and W of Eq. (33) is multiplied by w_edge on all six axes. One scalar on all axes scales the
whole push: the tool keeps moving exactly along the line the person pushes (motion only where
pushed), slower and slower as a margin closes, h(t) ≥ h(0) e^(−rate·t) — it stops short of the
limit and never crosses it. A push that opens every margin (ḣ_p ≥ 0) is free (w_edge = 1): the
person walks the tool back from the edge at once, nothing holds it there. No reference
velocity is added (ẏ_r unchanged): pushing back along a limit's gradient would move the tool
across the person's line (the region's sliding; the reach's gradient points up and out, so its
push-back would lower the tool), and after the person lets go the arm is at rest at once.

Because the arm stops while the person's hand goes on, the handle force rises: the person
feels the edge as a wall. What is not covered: the contact force loop ẏ_fc and the approach of
experiment 2 are added after W and are not scaled (the safety layer does not own them).
"""

from __future__ import annotations

import functools
import math
import weakref
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from comanip import vec3
from comanip._typing import FloatArray, as_array
from comanip.chain import Chain
from comanip.dls import damped_least_squares
from comanip.edge_kernel import (
    CLOSING_FLOOR,
    E_ELBOW_MIN,
    E_JOINT_MARGIN,
    E_MANIPULABILITY_MIN,
    E_RATE,
    E_SHOULDER_MIN,
    E_SIZE,
    E_WRIST_MIN,
    ELBOW,
    LIMIT_NAMES,
    SINGULAR_TOLERANCE,
    WRIST,
    edge_weight_kernel,
)
from comanip.errors import ParameterError
from comanip.kinematics import joint_vector
from comanip.model import RobotModel
from comanip.ur5 import NUM_JOINTS

WRIST_JOINT_ID = 6  # Pinocchio's id of joint 6: its origin is the wrist point


@dataclass(frozen=True)
class EdgeParams:
    """Where the edges are and how fast the arm may close on them.

    Attributes:
        elbow_min: Smallest |q₃| from 0 and from ±π [rad], in (0, π/2).
        wrist_min: Smallest |q₅| from 0 and from ±π [rad], in (0, π/2).
        shoulder_min: Smallest distance of the wrist point from the plane through joint 1's
            axis parallel to joint 2's axis [m], > 0.
        joint_margin: Distance kept from each URDF joint position limit [rad], >= 0.
        manipulability_min: Floor δ_min of δ = |det J| [m³], > 0.
        rate: Largest rate [1/s] at which a margin may close, per unit of itself, > 0.
        dls_m: Eq. (21)'s m for predicting the push's joint motion (the controller's).
        dls_lambda_max: Eq. (21)'s λ_max for the same.
    """

    elbow_min: float = math.radians(15.0)
    wrist_min: float = math.radians(15.0)
    shoulder_min: float = 0.05
    joint_margin: float = math.radians(5.0)
    manipulability_min: float = 2e-3
    rate: float = 2.0
    dls_m: float = 1e-3
    dls_lambda_max: float = 0.05

    def __post_init__(self) -> None:
        for name in ("elbow_min", "wrist_min"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value < math.pi / 2.0):
                raise ParameterError(f"{name}: need an angle in (0, π/2) rad, got {value!r}")
        for name in ("shoulder_min", "manipulability_min", "rate", "dls_m", "dls_lambda_max"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name}: need a finite value > 0, got {value!r}")
        if not (math.isfinite(self.joint_margin) and self.joint_margin >= 0.0):
            raise ParameterError(f"joint_margin: need a finite angle >= 0, got {self.joint_margin}")


class EdgeMargin(NamedTuple):
    """One limit: its name, its margin h (≥ 0 on the safe side) and ∇h over q, shape (6,)."""

    name: str
    margin: float
    gradient: FloatArray


class EdgeWeight(NamedTuple):
    """The result of :func:`edge_weight`.

    Attributes:
        weight: w_edge ∈ [0, 1] multiplying W (1: no edge in the way of the push).
        limit: The limit that sets it (None when w_edge = 1).
        margin: That limit's margin h (NaN when None).
    """

    weight: float
    limit: str | None
    margin: float


class ShoulderDistance(NamedTuple):
    """ρ, the wrist point's signed distance from joint 1's plane [m], its ∇ over q, and
    |det J| of the arm, from one kinematics pass."""

    rho: float
    gradient: FloatArray
    manipulability: float


def shoulder_distance(robot: RobotModel, q: npt.ArrayLike) -> ShoulderDistance:
    """ρ = (p_w − p₁) · n and ∇ρ (module docstring), with δ = |det J| at the same q.

    The algebra is on floats (:mod:`comanip.vec3`, the same bits as numpy's: nᵀ J_w is a
    vector times a matrix, which numpy sums in order too; a₂ = R₂ e_k is R₂'s column k, the
    products with 0 and 1 being exact); J_w's determinant stays numpy's.

    Args:
        robot: The services' nominal model.
        q: Joint positions [rad], (6,).
    """
    q_arr = joint_vector(q, "q")
    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, q_arr)
    J_w = pin.getJointJacobian(model, data, WRIST_JOINT_ID, pin.LOCAL_WORLD_ALIGNED)
    oMi = data.oMi
    joint_1 = oMi[1]
    p1 = joint_1.translation.tolist()
    z1 = joint_1.rotation[:, 2].tolist()
    R2, k = oMi[2].rotation, _axis_index(robot, 2)
    a2 = (R2[:, k] if k is not None else R2 @ _joint_axis(robot, 2)).tolist()
    n_raw = vec3.cross(a2, z1)
    size = vec3.norm(n_raw)
    n0, n1, n2 = n_raw[0] / size, n_raw[1] / size, n_raw[2] / size
    p_w = oMi[WRIST_JOINT_ID].translation.tolist()
    r = (p_w[0] - p1[0], p_w[1] - p1[1], p_w[2] - p1[2])
    row0, row1, row2 = J_w[:3].tolist()
    gradient = [n0 * a + n1 * b + n2 * c for a, b, c in zip(row0, row1, row2, strict=True)]
    gradient[0] += vec3.dot(r, vec3.cross(z1, (n0, n1, n2)))
    rho = vec3.dot(r, (n0, n1, n2))
    return ShoulderDistance(rho, np.array(gradient), abs(float(np.linalg.det(J_w))))


def _axis_index(robot: RobotModel, joint_id: int) -> int | None:
    """k when the joint turns about its own e_k (RX, RY, RZ), else None."""
    axis = _joint_axis(robot, joint_id).tolist()
    return axis.index(1.0) if sorted(axis) == [0.0, 0.0, 1.0] else None


def _joint_axis(robot: RobotModel, joint_id: int) -> FloatArray:
    """The rotation axis of a revolute joint in its own frame (unit), read once per model."""
    key = (id(robot.model), joint_id)
    axis = _JOINT_AXES.get(key)
    if axis is None:
        axis = _read_joint_axis(robot, joint_id)
        _JOINT_AXES[key] = axis
    return axis


def _read_joint_axis(robot: RobotModel, joint_id: int) -> FloatArray:
    joint = robot.model.joints[joint_id]
    name = joint.shortname()
    axes = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
    if name in axes:
        axis = np.zeros(3)
        axis[axes[name]] = 1.0
    else:
        a = np.asarray(joint.extract().axis, dtype=np.float64)
        axis = a / np.linalg.norm(a)
    axis.setflags(write=False)
    return axis


#: The joint axes read so far, by (id of the Pinocchio model, joint id); models are built
#: once per service and never change their joints.
_JOINT_AXES: dict[tuple[int, int], FloatArray] = {}


def _unit_vector(i: int) -> FloatArray:
    e = np.zeros(NUM_JOINTS)
    e[i] = 1.0
    return e


#: e_i and −e_i of joint space, read-only: the joint limits' gradients.
_UNIT = tuple(_unit_vector(i) for i in range(NUM_JOINTS))
_MINUS_UNIT = tuple(-e for e in _UNIT)
#: (joint_<i>_min, joint_<i>_max) per joint, as the kernel names them.
_JOINT_NAMES = tuple(zip(LIMIT_NAMES[3:15:2], LIMIT_NAMES[4:15:2], strict=True))


def edge_margins(robot: RobotModel, q: npt.ArrayLike, params: EdgeParams) -> list[EdgeMargin]:
    """Every limit's margin and gradient at q (module docstring), on the nominal model.

    Args:
        robot: The services' nominal model (its URDF limits and geometry).
        q: Joint positions [rad], (6,).
        params: Where the edges are.
    """
    q_arr = joint_vector(q, "q")
    q_list = q_arr.tolist()
    margins: list[EdgeMargin] = []
    q3, q5 = q_list[ELBOW], q_list[WRIST]
    s3, s5 = math.sin(q3), math.sin(q5)
    c3, c5 = math.cos(q3), math.cos(q5)
    for name, i, s, c, floor in (
        ("elbow", ELBOW, s3, c3, params.elbow_min),
        ("wrist", WRIST, s5, c5, params.wrist_min),
    ):
        sign = 1.0 if s >= 0.0 else -1.0
        gradient = np.zeros(NUM_JOINTS)
        gradient[i] = sign * c  # sign · cos q_i · e_i, as (sign · cos) times e_i gives
        margins.append(EdgeMargin(name, abs(s) - math.sin(floor), gradient))
    shoulder = shoulder_distance(robot, q_arr)
    sign = 1.0 if shoulder.rho >= 0.0 else -1.0
    margins.append(
        EdgeMargin("shoulder", abs(shoulder.rho) - params.shoulder_min, sign * shoulder.gradient)
    )
    q_min, q_max, margin = robot.q_min.tolist(), robot.q_max.tolist(), params.joint_margin
    for i in range(NUM_JOINTS):
        low = q_min[i] + margin
        high = q_max[i] - margin
        name_min, name_max = _JOINT_NAMES[i]
        margins.append(EdgeMargin(name_min, q_list[i] - low, _UNIT[i]))
        margins.append(EdgeMargin(name_max, high - q_list[i], _MINUS_UNIT[i]))
    delta = shoulder.manipulability
    rho = shoulder.rho
    if min(abs(s3), abs(s5), abs(rho)) > SINGULAR_TOLERANCE:
        # δ (cot q₃ e₃ + cot q₅ e₅ + ∇ρ / ρ), element by element in numpy's order.
        g = shoulder.gradient.tolist()
        cot3, cot5 = c3 / s3, c5 / s5
        log_gradient = [0.0 + 0.0 + g_i / rho for g_i in g]
        log_gradient[ELBOW] = cot3 + 0.0 + g[ELBOW] / rho
        log_gradient[WRIST] = 0.0 + cot5 + g[WRIST] / rho
        gradient = np.array([delta * v for v in log_gradient])
    else:  # at a singularity δ = 0 is a minimum: no direction lowers it further
        gradient = np.zeros(NUM_JOINTS)
    margins.append(EdgeMargin("manipulability", delta - params.manipulability_min, gradient))
    return margins


def push_joint_velocity(
    J: npt.ArrayLike, ydot_push: npt.ArrayLike, params: EdgeParams, *, check: bool = True
) -> FloatArray:
    """q̇ the push ẏ_fh would ask of the joints: DLS of Eq. (20)–(21), as the controller.
    ``check=False``: J is the model's (6, 6) float64 array and ẏ finite floats (see
    :func:`~comanip.dls.damped_least_squares`)."""
    m, lambda_max = params.dls_m, params.dls_lambda_max
    return damped_least_squares(J, ydot_push, m, lambda_max, check=check).qd


def edge_weight(
    margins: list[EdgeMargin], qd_push: npt.ArrayLike, params: EdgeParams
) -> EdgeWeight:
    """w_edge = min(1, min over closing margins of rate · h₊ / (−∇h · q̇_p)).

    Args:
        margins: :func:`edge_margins` at the current q.
        qd_push: The joint velocity the person's push asks [rad/s], (6,).
        params: The closing rate.
    """
    qd = joint_vector(qd_push, "qd_push").tolist()
    weight, limit, margin = 1.0, None, math.nan
    for m in margins:
        closing = -vec3.dot6(m.gradient.tolist(), qd)  # ∇h · q̇ summed as numpy's @ sums it
        if closing <= CLOSING_FLOOR:  # rounding of a zero gradient entry is no closing
            continue
        w = min(1.0, params.rate * max(m.margin, 0.0) / closing)
        if w < weight:
            weight, limit, margin = w, m.name, m.margin
    return EdgeWeight(weight, limit, margin)


def edge_weight_at(
    robot: RobotModel, q: npt.ArrayLike, qd_push: npt.ArrayLike, params: EdgeParams
) -> EdgeWeight:
    """``edge_weight(edge_margins(robot, q, params), qd_push, params)`` without building the
    fifteen margins, compiled (:func:`comanip.edge_kernel.edge_weight_kernel`, on the model's
    chain): the safety layer's tick. Equal to the margins' weight to rounding (1e-12).
    """
    q_arr = np.ascontiguousarray(joint_vector(q, "q"))
    qd = np.ascontiguousarray(joint_vector(qd_push, "qd_push"))
    chain, q_min, q_max = _chain_of(robot)
    weight, index, margin = edge_weight_kernel(
        q_arr, qd, chain.R, chain.p, chain.axis, q_min, q_max, _kernel_vector(params)
    )
    return EdgeWeight(weight, None if index < 0 else LIMIT_NAMES[index], margin)


@functools.lru_cache(maxsize=16)
def _kernel_vector(params: EdgeParams) -> FloatArray:
    """The kernel's parameter vector (layout ``E_*``), built once per (frozen) params; not
    to be written (numba's signature takes a writable array)."""
    e = np.empty(E_SIZE)
    e[E_ELBOW_MIN], e[E_WRIST_MIN] = params.elbow_min, params.wrist_min
    e[E_SHOULDER_MIN], e[E_JOINT_MARGIN] = params.shoulder_min, params.joint_margin
    e[E_MANIPULABILITY_MIN], e[E_RATE] = params.manipulability_min, params.rate
    return e


def _chain_of(robot: RobotModel) -> tuple[Chain, FloatArray, FloatArray]:
    """The model's chain and joint limits, read once per model."""
    found = _CHAINS.get(robot)
    if found is None:
        found = (
            Chain.from_model(robot),
            np.array(robot.q_min, dtype=np.float64),
            np.array(robot.q_max, dtype=np.float64),
        )
        _CHAINS[robot] = found
    return found


#: Each live model's chain and limits (weakly held: a model that goes away takes its entry).
_CHAINS: weakref.WeakKeyDictionary[RobotModel, tuple[Chain, FloatArray, FloatArray]] = (
    weakref.WeakKeyDictionary()
)


def scaled_reference(W: npt.ArrayLike, ydot_r: npt.ArrayLike, weight: float) -> FloatArray:
    """ẏ_r' with (I − w W) ẏ_r' = w (I − W) ẏ_r: the reference scaled with the push.

    Eq. (34)'s safety part (I − W) ẏ_r + W ẏ_fh is what the safety layer commands; scaling W
    alone by w_edge would hand the reference the share the push gives up. With W' = w W and
    this ẏ_r' the whole part is w times the unscaled one, so the tool's turning to the cone
    (and the curvature's feed-forward) stops at an edge as the push does. Per axis,
    ẏ_r,i' = w (1 − W_i) / (1 − w W_i) ẏ_r,i (ẏ_r,i where w W_i = 1: then 1 − W_i = 0 too).

    Args:
        W: Eq. (33)'s diagonal before the edge, (6,), each in [0, 1].
        ydot_r: The reference velocity [m/s, rad/s], (6,).
        weight: w_edge ∈ [0, 1].
    """
    W_arr = as_array(W, (6,), "W")
    ydot = as_array(ydot_r, (6,), "ydot_r")
    if not 0.0 <= weight <= 1.0:
        raise ParameterError(f"weight: need w_edge in [0, 1], got {weight!r}")
    out = ydot.copy()
    for i in range(6):
        rest = 1.0 - weight * W_arr[i]
        if rest > 0.0:
            out[i] = weight * (1.0 - W_arr[i]) / rest * ydot[i]
    return out

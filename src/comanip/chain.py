"""The arm's kinematic chain as arrays, and the contact point's Jacobian from it (Eq. 1–5),
compiled.

:class:`Chain` reads the chain once from the Pinocchio model: each joint's placement in its
parent and its axis, and sensor II's placement on the last joint. :func:`contact_pass`
walks it by hand in one compiled call: sensor II's placement (Eq. 1), δx of Eq. (2) with the
tool's weight, the contact point C2 at L − δx on the tool axis (Eq. 3) and its Jacobian
(Eq. 4–5), as :meth:`comanip.model.RobotModel.contact_kinematics` gives them through
Pinocchio (``LOCAL_WORLD_ALIGNED``): ω_i = R_i a_i, v_i = ω_i × (p_C2 − p_i). The two are the
model and its compiled walk, held equal to 1e-9 by ``tests/test_tick_kernel.py``; the services
other than the controller use the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numba as nb
import numpy as np

from ._typing import FloatArray
from .errors import ParameterError
from .model import RobotModel
from .ur5 import FRAME_S2, NUM_JOINTS

_AXES: Final = {
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
}


@dataclass(frozen=True)
class Chain:
    """The arm's kinematic chain as arrays, read once from the Pinocchio model.

    Attributes:
        R: Each joint's placement rotation in its parent joint's frame, (6, 3, 3).
        p: Each joint's placement translation in its parent's frame [m], (6, 3).
        axis: Each joint's rotation axis in its own frame (unit), (6, 3).
        R_s2: Sensor II's placement rotation in joint 6's frame, (3, 3).
        p_s2: Its translation [m], (3,).
    """

    R: FloatArray
    p: FloatArray
    axis: FloatArray
    R_s2: FloatArray
    p_s2: FloatArray

    @property
    def joints(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(R, p, axis): the arguments of :func:`walk` after q."""
        return self.R, self.p, self.axis

    @classmethod
    def from_model(cls, robot: RobotModel) -> Chain:
        """The chain of ``robot``: six revolute joints in series, sensor II on the last.

        Raises:
            ParameterError: If the model is not such a chain.
        """
        model = robot.model
        if model.njoints != NUM_JOINTS + 1:
            raise ParameterError(f"tick kernel: {model.njoints - 1} joints, expected 6")
        R = np.zeros((NUM_JOINTS, 3, 3))
        p = np.zeros((NUM_JOINTS, 3))
        axis = np.zeros((NUM_JOINTS, 3))
        for i in range(1, NUM_JOINTS + 1):
            if model.parents[i] != i - 1:
                raise ParameterError("tick kernel: the joints must form one serial chain")
            joint = model.joints[i]
            name = joint.shortname()
            if name == "JointModelRevoluteUnaligned":
                a = np.asarray(joint.extract().axis, dtype=np.float64)
            elif name in _AXES:
                a = np.array(_AXES[name])
            else:
                raise ParameterError(f"tick kernel: joint {i} is a {name}, not revolute")
            placement = model.jointPlacements[i]
            R[i - 1] = placement.rotation
            p[i - 1] = placement.translation
            axis[i - 1] = a / np.linalg.norm(a)
        R_s2, p_s2 = frame_on_last_joint(robot, FRAME_S2)
        return cls(
            np.ascontiguousarray(R), np.ascontiguousarray(p), np.ascontiguousarray(axis), R_s2, p_s2
        )


def frame_on_last_joint(robot: RobotModel, name: str) -> tuple[FloatArray, FloatArray]:
    """The placement (R (3, 3), p (3,)) of frame ``name`` in the last joint's frame.

    Raises:
        ParameterError: If the frame does not sit on the last joint.
    """
    model = robot.model
    frame = model.frames[model.getFrameId(name)]
    if frame.parentJoint != NUM_JOINTS:
        raise ParameterError(f"chain: frame {name} must sit on the last joint")
    placement = frame.placement
    return (
        np.ascontiguousarray(placement.rotation, dtype=np.float64),
        np.ascontiguousarray(placement.translation, dtype=np.float64),
    )


#: Layout of the tool vector ``k`` of :func:`contact_pass` (:meth:`Chain.tool_vector`).
K_LENGTH: Final = 0  # tool length L [m]
K_KS: Final = 1  # spring stiffness k_s [N/m]
K_WEIGHT: Final = 2  # the tool's weight [N] (the sag)
K_TRAVEL: Final = 3  # spring travel [m]
K_SAG: Final = 4  # 1.0: δx includes the weight's sag
K_SIZE: Final = 5


def tool_vector(robot: RobotModel, with_sag: bool) -> FloatArray:
    """The vector ``k`` of :func:`contact_pass` for ``robot``'s tool (layout ``K_*``)."""
    tool = robot.tool
    k = np.zeros(K_SIZE)
    k[K_LENGTH], k[K_KS] = tool.tool_length, tool.spring_stiffness
    k[K_WEIGHT], k[K_TRAVEL] = tool.weight_N, tool.spring_travel
    k[K_SAG] = 1.0 if with_sag else 0.0
    return k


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


@nb.njit(cache=True)
def walk(
    q: FloatArray, chain_R: FloatArray, chain_p: FloatArray, chain_axis: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:  # pragma: no cover
    """The chain's forward kinematics at q: the last joint's rotation and origin, each joint's
    origin (6, 3) and axis (6, 3) in world axes, and joint 1's frame Z in world axes.

    The one walk of the chain, for the contact Jacobian here and the workspace's edges
    (:mod:`comanip.edge_kernel`).
    """
    R = np.eye(3)
    pos = np.zeros(3)
    joint_p = np.zeros((6, 3))
    joint_w = np.zeros((6, 3))
    z1 = np.zeros(3)
    Rq = np.zeros((3, 3))
    # Scalar loops only, no array expressions: numba compiles those far more slowly.
    for i in range(6):
        step = _mv3(R, chain_p[i])
        for j in range(3):
            pos[j] += step[j]
            joint_p[i, j] = pos[j]
        R = _mm3(R, chain_R[i])
        w = _mv3(R, chain_axis[i])
        for j in range(3):
            joint_w[i, j] = w[j]
        _rotation(chain_axis[i], q[i], Rq)
        R = _mm3(R, Rq)
        if i == 0:
            for j in range(3):
                z1[j] = R[j, 2]
    return R, pos, joint_p, joint_w, z1


@nb.njit(cache=True)
def point_jacobian(
    joint_p: FloatArray, joint_w: FloatArray, point: FloatArray
) -> FloatArray:  # pragma: no cover (compiled; tested through its callers)
    """The Jacobian (6, 6), rows [v; ω], world axes, of a point moving with the last joint:
    column i is [ω_i × (point − p_i); ω_i] for the joint origins and axes of :func:`walk`."""
    J = np.zeros((6, 6))
    for i in range(6):
        w0, w1, w2 = joint_w[i, 0], joint_w[i, 1], joint_w[i, 2]
        r0, r1, r2 = point[0] - joint_p[i, 0], point[1] - joint_p[i, 1], point[2] - joint_p[i, 2]
        J[0, i] = w1 * r2 - w2 * r1
        J[1, i] = w2 * r0 - w0 * r2
        J[2, i] = w0 * r1 - w1 * r0
        J[3, i], J[4, i], J[5, i] = w0, w1, w2
    return J


_PASS_SIGNATURE = (
    "Tuple((float64[:, ::1], float64[::1], float64[::1]))(float64[:], float64, float64,"
    " float64[:, :, ::1], float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[::1],"
    " float64[::1])"
)


@nb.njit(_PASS_SIGNATURE, cache=True)
def contact_pass(
    q: FloatArray,
    f_s: float,
    lever_offset: float,
    chain_R: FloatArray,
    chain_p: FloatArray,
    chain_axis: FloatArray,
    R_s2: FloatArray,
    p_s2: FloatArray,
    k: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:  # pragma: no cover (compiled)
    """The contact point's Jacobian J (6, 6), rows [v; ω], world axes, the tool axis z and the
    contact point C2 [m] (3,): :meth:`comanip.model.RobotModel.contact_pass` walked by hand.

    Args:
        q: Joint positions [rad], 6.
        f_s: Sensor II's axial force [N] (δx of Eq. 2).
        lever_offset: Measured minus nominal lever to C2 [m] (:mod:`comanip.contact_point`).
        chain_R, chain_p, chain_axis, R_s2, p_s2: The :class:`Chain`.
        k: The tool (:func:`tool_vector`).

    Nothing is checked: the caller passes finite inputs and a chain read by :class:`Chain`.
    """
    R, pos, joint_p, joint_w, _ = walk(q, chain_R, chain_p, chain_axis)
    offset = _mv3(R, p_s2)
    z = np.empty(3)  # the tool axis: Z of {S2}
    for j in range(3):
        z[j] = R[j, 0] * R_s2[0, 2] + R[j, 1] * R_s2[1, 2] + R[j, 2] * R_s2[2, 2]
    # δx of Eq. (2): the axial force, plus the tool's weight when with_sag.
    k_s = k[K_KS]
    sag = max(k[K_WEIGHT] * (1.0 + z[2]), 0.0) / k_s if k[K_SAG] > 0.0 else 0.0
    delta_x = min(abs(abs(f_s) + sag * k_s) / k_s, k[K_TRAVEL])
    # The contact point C2 on the tool axis at L − δx (Eq. 3, 5), corrected by the lever the
    # contact torque measures (0 without a measurement): v_C2 = ω_i × (p_C2 − p_i).
    lever = k[K_LENGTH] - delta_x + lever_offset
    p_C2 = np.empty(3)
    for j in range(3):
        p_C2[j] = pos[j] + offset[j] + z[j] * lever
    return point_jacobian(joint_p, joint_w, p_C2), z, p_C2


@nb.njit(cache=True)
def _placed(
    R: FloatArray, pos: FloatArray, R_f: FloatArray, p_f: FloatArray
) -> FloatArray:  # pragma: no cover (compiled)
    """The world placement (4, 4) of a frame at (R_f, p_f) on a joint at (R, pos)."""
    T = np.zeros((4, 4))
    Rw = _mm3(R, R_f)
    offset = _mv3(R, p_f)
    for i in range(3):
        for j in range(3):
            T[i, j] = Rw[i, j]
        T[i, 3] = pos[i] + offset[i]
    T[3, 3] = 1.0
    return T


_FRAMES_SIGNATURE = (
    "Tuple((float64[:, ::1], float64[:, ::1]))(float64[:], float64[:, :, ::1], float64[:, ::1],"
    " float64[:, ::1], float64[:, ::1], float64[::1], float64[:, ::1], float64[::1])"
)


@nb.njit(_FRAMES_SIGNATURE, cache=True)
def two_frames(
    q: FloatArray,
    chain_R: FloatArray,
    chain_p: FloatArray,
    chain_axis: FloatArray,
    R_a: FloatArray,
    p_a: FloatArray,
    R_b: FloatArray,
    p_b: FloatArray,
) -> tuple[FloatArray, FloatArray]:  # pragma: no cover (compiled; tested against the model)
    """The world placements (4, 4) of two frames on the last joint at q (sensor_io's two
    sensors, :meth:`comanip.model.RobotModel.sensor_placements`), from one walk."""
    R, pos, _, _, _ = walk(q, chain_R, chain_p, chain_axis)
    return _placed(R, pos, R_a, p_a), _placed(R, pos, R_b, p_b)

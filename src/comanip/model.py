"""The UR5 with the end structure of Fig. 1 in Pinocchio: kinematics and Jacobians, Eq. (1)–(6).

The arm is the UR5 URDF of ``example-robot-data``; the frames of :mod:`comanip.tool` are added to
it as operational frames on the wrist 3 joint:

* ``S1``, ``S2``: sensor I (handle) and sensor II (tool), at ``T_tool0_S1`` and ``T_tool0_S2``;
* ``C1``: the handle, at ``T_tool0_S1 T_S1_C1``;
* ``C2_unloaded``: the tool tip with the spring unloaded, L along the Z axis of ``S2``.

The contact point {C2} moves with the spring, so it is not a Pinocchio frame: it is computed from
``S2`` with Eq. (3) at the current deflection δx.

World frame {W}: the URDF's ``base_link``, Z up. It is the UR controller's ``base`` frame (the one
of the DH parameters and of the pendant) turned by π about Z: ``T_world_tool0(q) = R_z(π)
T_DH(q)`` with the same joint angles, so x and y of a pose read on the pendant change sign here.
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from comanip._typing import FloatArray, as_array, frozen
from comanip.errors import ModelError, ParameterError
from comanip.kinematics import ContactKinematics, Kinematics, _read_only, joint_vector
from comanip.spring import (
    T_S2_C2,
    _block_diagonal,
    spring_compliance,
    spring_deflection,
    spring_deflection_rate,
)
from comanip.tool import STANDARD_GRAVITY, ToolDescription
from comanip.ur5 import (
    FLANGE_FRAME,
    FRAME_C1,
    FRAME_C2_UNLOADED,
    FRAME_S1,
    FRAME_S2,
    NUM_JOINTS,
    WRIST_3_JOINT,
    ur5_urdf_path,
)


class RobotModel:
    """The UR5 plus the end structure, with one reused ``pin.Data``.

    Every method overwrites the same ``pin.Data``, so an instance is cheap to call at the control
    rate but NOT thread-safe: give each thread its own :class:`RobotModel`.

    Attributes:
        model: The Pinocchio model with the frames S1, S2, C1, C2_unloaded, and, unless disabled,
            the masses of handle and tool added to the wrist 3 body.
        data: The working data of ``model``.
        tool: The end structure the frames were built from.
        q_min, q_max: Joint position limits from the URDF, [rad], shape (6,).
        qd_max: Joint speed limits from the URDF, [rad/s], shape (6,).
        tau_max: Joint torque limits from the URDF, [N·m], shape (6,).
    """

    def __init__(
        self, arm: pin.Model, tool: ToolDescription, *, add_tool_inertia: bool = True
    ) -> None:
        """Add the end structure to a copy of ``arm``.

        Args:
            arm: A UR5 Pinocchio model with a ``wrist_3_joint`` joint and a ``tool0`` frame.
            tool: The end structure.
            add_tool_inertia: Add handle and tool as point masses at their centres of mass to the
                wrist 3 body (for dynamics and the sim); the kinematics do not depend on it.

        Raises:
            ModelError: If ``arm`` is not a 6-joint arm with those names.
        """
        if arm.nq != NUM_JOINTS or arm.nv != NUM_JOINTS:
            raise ModelError(f"expected a {NUM_JOINTS}-joint arm, got nq={arm.nq}, nv={arm.nv}")
        if not arm.existJointName(WRIST_3_JOINT) or not arm.existFrame(FLANGE_FRAME):
            raise ModelError(
                f"the arm model needs a joint {WRIST_3_JOINT!r} and a frame {FLANGE_FRAME!r}"
            )
        model = pin.Model(arm)
        joint_id = model.getJointId(WRIST_3_JOINT)
        flange_id = model.getFrameId(FLANGE_FRAME)
        if model.frames[flange_id].parentJoint != joint_id:
            raise ModelError(f"frame {FLANGE_FRAME!r} is not carried by {WRIST_3_JOINT!r}")
        placement_joint_tool0 = model.frames[flange_id].placement
        placement_tool0_S1 = pin.SE3(tool.T_tool0_S1)
        placement_tool0_S2 = pin.SE3(tool.T_tool0_S2)
        no_inertia = pin.Inertia.Zero()
        point_mass = np.zeros((3, 3))
        handle_inertia, tool_inertia = no_inertia, no_inertia
        if add_tool_inertia:
            handle_inertia = pin.Inertia(tool.handle_mass, np.array(tool.handle_com), point_mass)
            tool_inertia = pin.Inertia(tool.tool_mass, np.array(tool.tool_com), point_mass)
        frames = (
            (FRAME_S1, placement_tool0_S1, handle_inertia),
            (FRAME_S2, placement_tool0_S2, tool_inertia),
            (FRAME_C1, placement_tool0_S1 * pin.SE3(tool.T_S1_C1), no_inertia),
            (FRAME_C2_UNLOADED, placement_tool0_S2 * pin.SE3(tool.T_S2_C2_unloaded), no_inertia),
        )
        for name, placement_tool0_frame, inertia in frames:
            model.addFrame(
                pin.Frame(
                    name,
                    joint_id,
                    flange_id,
                    placement_joint_tool0 * placement_tool0_frame,
                    pin.FrameType.OP_FRAME,
                    inertia,
                ),
                True,
            )
        # One value of g for the whole library (the URDF parser's default is 9.81).
        model.gravity = pin.Motion(np.array([0.0, 0.0, -STANDARD_GRAVITY]), np.zeros(3))
        self.model = model
        self.data = model.createData()
        self.tool = tool
        self._frame_ids = {
            name: model.getFrameId(name)
            for name in (FLANGE_FRAME, FRAME_S1, FRAME_S2, FRAME_C1, FRAME_C2_UNLOADED)
        }
        self.q_min = _read_only(model.lowerPositionLimit, (NUM_JOINTS,), "lowerPositionLimit")
        self.q_max = _read_only(model.upperPositionLimit, (NUM_JOINTS,), "upperPositionLimit")
        self.qd_max = _read_only(model.velocityLimit, (NUM_JOINTS,), "velocityLimit")
        self.tau_max = _read_only(model.effortLimit, (NUM_JOINTS,), "effortLimit")
        # The tool's numbers the per-tick kinematics read (ToolDescription is frozen).
        self._k_s = tool.spring_stiffness
        self._weight_N = tool.weight_N
        self._spring_travel = tool.spring_travel
        self._tool_length = tool.tool_length

    @classmethod
    def from_urdf(
        cls,
        tool: ToolDescription,
        urdf_path: pathlib.Path | None = None,
        *,
        add_tool_inertia: bool = True,
    ) -> RobotModel:
        """Load the UR5 URDF and add the end structure.

        Args:
            tool: The end structure.
            urdf_path: The URDF; default: the one of example-robot-data (:func:`ur5_urdf_path`).
            add_tool_inertia: See :meth:`__init__`.

        Raises:
            ModelError: If the URDF is missing, unreadable, or not a UR5-like arm.
        """
        path = ur5_urdf_path() if urdf_path is None else pathlib.Path(urdf_path)
        if not path.is_file():
            raise ModelError(f"URDF not found: {path}")
        try:
            arm = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"cannot build a model from {path}: {exc}") from exc
        return cls(arm, tool, add_tool_inertia=add_tool_inertia)

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names accepted by :meth:`frame_jacobian` and :meth:`frame_placement`."""
        return tuple(self._frame_ids)

    def _frame_id(self, frame_name: str) -> int:
        try:
            return int(self._frame_ids[frame_name])
        except KeyError:
            raise ModelError(
                f"unknown frame {frame_name!r}; known: {', '.join(self._frame_ids)}"
            ) from None

    def _check_delta_x(self, delta_x: float) -> float:
        if not (math.isfinite(delta_x) and 0.0 <= delta_x <= self.tool.spring_travel):
            raise ParameterError(
                f"delta_x: must be in [0, spring_travel = {self.tool.spring_travel}] m, "
                f"got {delta_x}"
            )
        return float(delta_x)

    def forward(self, q: npt.ArrayLike, f_s: float = 0.0, with_sag: bool = False) -> Kinematics:
        """Forward kinematics of the end structure, Eq. (1)–(4).

        Args:
            q: Joint positions, [rad], shape (6,).
            f_s: Axial spring force read by sensor II, [N]; sets δx by Eq. (2), clipped to the
                spring travel.
            with_sag: Add the compression by the tool's own weight
                (:func:`weight_sag`) to δx: what the services do; off, Eq. (2) as printed
                (and :meth:`contact_velocity`, Eq. 5, is its exact derivative).

        Returns:
            The placements of tool0, S1, S2, C1 and C2 in the world.
        """
        q_arr = joint_vector(q, "q")
        model, data, ids = self.model, self.data, self._frame_ids
        pin.forwardKinematics(model, data, q_arr)
        T_world_tool0, T_world_S1, T_world_S2, T_world_C1 = (
            frozen(pin.updateFramePlacement(model, data, ids[name]).homogeneous)
            for name in (FLANGE_FRAME, FRAME_S1, FRAME_S2, FRAME_C1)
        )
        delta_x = self._deflection(f_s, float(T_world_S2[2, 2]), with_sag)
        T_world_C2 = T_world_S2 @ T_S2_C2(delta_x, self.tool.tool_length)
        return Kinematics(
            T_world_tool0=T_world_tool0,
            T_world_S1=T_world_S1,
            T_world_S2=T_world_S2,
            T_world_C1=T_world_C1,
            T_world_C2=frozen(T_world_C2),
            delta_x=delta_x,
        )

    def sensor_placements(self, q: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(T_world_S1, T_world_S2), read-only (4, 4): what sensor_io needs of :meth:`forward`,
        the same arrays to the bit, without the other frames and δx."""
        q_arr = joint_vector(q, "q")
        model, data, ids = self.model, self.data, self._frame_ids
        pin.forwardKinematics(model, data, q_arr)
        T_world_S1 = frozen(pin.updateFramePlacement(model, data, ids[FRAME_S1]).homogeneous)
        T_world_S2 = frozen(pin.updateFramePlacement(model, data, ids[FRAME_S2]).homogeneous)
        return T_world_S1, T_world_S2

    def contact_kinematics(
        self, q: npt.ArrayLike, f_s: float = 0.0, with_sag: bool = False
    ) -> ContactKinematics:
        """The contact Jacobian, sensor II's orientation and δx, in one kinematics pass.

        The same as ``kin = forward(q, f_s, with_sag)`` followed by
        ``contact_jacobian(q, kin.delta_x)``, for the price of one: the joint Jacobians'
        pass computes the joint placements too, so sensor II's placement, the sag and δx
        (Eq. 2), and the lever to the contact point (Eq. 5) all come from it.

        Args:
            q: Joint positions, [rad], shape (6,).
            f_s: Axial spring force read by sensor II, [N] (Eq. 2).
            with_sag: Add the compression by the tool's weight (see :meth:`forward`).
        """
        q_arr = joint_vector(q, "q")
        J, placement_world_S2 = self._jacobian_and_placement(q_arr, self._frame_ids[FRAME_S2])
        # .homogeneous is a fresh array; .rotation would be a view into the placement.
        R_world_S2 = placement_world_S2.homogeneous[:3, :3]
        z = R_world_S2[:, 2].tolist()
        delta_x = self._deflection(f_s, z[2], with_sag)
        J = self._lever_to_contact(J, z, delta_x)
        return ContactKinematics(J, R_world_S2, (z[0], z[1], z[2]), delta_x)

    def contact_pass(
        self, q: npt.ArrayLike, f_s: float = 0.0, with_sag: bool = False
    ) -> tuple[ContactKinematics, FloatArray]:
        """:meth:`contact_kinematics` and the contact point C2 of :meth:`forward` [m], (3,),
        from one kinematics pass (the safety layer's tick): the same bits as the two calls,
        since the Jacobians' pass places the joints as ``forwardKinematics`` does and C2 is
        the same product on the same arrays."""
        q_arr = joint_vector(q, "q")
        J, placement_world_S2 = self._jacobian_and_placement(q_arr, self._frame_ids[FRAME_S2])
        T_world_S2 = frozen(placement_world_S2.homogeneous)  # as forward() holds it
        R_world_S2 = placement_world_S2.homogeneous[:3, :3]
        z = R_world_S2[:, 2].tolist()
        delta_x = self._deflection(f_s, z[2], with_sag)
        T_world_C2 = T_world_S2 @ T_S2_C2(delta_x, self.tool.tool_length)
        J = self._lever_to_contact(J, z, delta_x)
        kinematics = ContactKinematics(J, R_world_S2, (z[0], z[1], z[2]), delta_x)
        return kinematics, T_world_C2[:3, 3]

    def _deflection(self, f_s: float, R_22: float, with_sag: bool) -> float:
        """δx of Eq. (2) for the axial force f_s plus, with_sag, the weight's (R_22 = u_z).

        :func:`spring_deflection` of ``|f_s| + k_s weight_sag`` on the tool's numbers read once.
        """
        if not math.isfinite(f_s):
            raise ParameterError(f"f_s: must be finite, got {f_s}")
        k_s = self._k_s
        sag = max(self._weight_N * (1.0 + R_22), 0.0) / k_s if with_sag else 0.0
        return min(abs(abs(f_s) + sag * k_s) / k_s, self._spring_travel)

    def frame_placement(self, q: npt.ArrayLike, frame_name: str) -> FloatArray:
        """Placement T_world_frame of one of :attr:`frame_names`, shape (4, 4)."""
        q_arr = as_array(q, (NUM_JOINTS,), "q")
        frame_id = self._frame_id(frame_name)
        pin.forwardKinematics(self.model, self.data, q_arr)
        T = pin.updateFramePlacement(self.model, self.data, frame_id).homogeneous
        return np.asarray(T, dtype=np.float64)

    def frame_jacobian(self, q: npt.ArrayLike, frame_name: str) -> FloatArray:
        """Jacobian of a frame origin in world axes (``LOCAL_WORLD_ALIGNED``).

        Args:
            q: Joint positions, [rad], shape (6,).
            frame_name: One of :attr:`frame_names`.

        Returns:
            J with rows [v; ω] of the frame origin in world axes, shape (6, 6).
        """
        q_arr = as_array(q, (NUM_JOINTS,), "q")
        J, _ = self._jacobian_and_placement(q_arr, self._frame_id(frame_name))
        return J

    def _jacobian_and_placement(self, q: FloatArray, frame_id: int) -> tuple[FloatArray, pin.SE3]:
        # One pass for the joint placements and this frame's Jacobian (it updates the frame's
        # placement too, which updateFramePlacement then returns).
        J = pin.computeFrameJacobian(self.model, self.data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
        placement = pin.updateFramePlacement(self.model, self.data, frame_id)
        return np.asarray(J, dtype=np.float64), placement

    def _contact_jacobian_and_R(
        self, q: FloatArray, delta_x: float
    ) -> tuple[FloatArray, FloatArray]:
        J, placement_world_S2 = self._jacobian_and_placement(q, self._frame_ids[FRAME_S2])
        R_world_S2 = np.asarray(placement_world_S2.rotation, dtype=np.float64)
        J = self._lever_to_contact(J, R_world_S2[:, 2].tolist(), delta_x)
        return J, R_world_S2

    def _lever_to_contact(self, J: FloatArray, z: Sequence[float], delta_x: float) -> FloatArray:
        """Sensor II's Jacobian ``J`` (overwritten) moved to the contact point C2, Eq. (5).

        Rigid lever S2 → C2: v_C2 = v_S2 + ω × r = v_S2 − [r]× ω, with r = z (L − δx) and z
        the tool axis (Z of {S2}, world axes, as floats).
        """
        d = self._tool_length - delta_x
        rx, ry, rz = z[0] * d, z[1] * d, z[2] * d
        r_cross = np.array(((0.0, -rz, ry), (rz, 0.0, -rx), (-ry, rx, 0.0)))  # [r]×
        J[:3, :] -= r_cross.dot(J[3:, :])  # .dot: a third of @'s call overhead here
        return J

    def contact_jacobian(self, q: npt.ArrayLike, delta_x: float = 0.0) -> FloatArray:
        """Jacobian J_q of the contact point {C2} at a fixed spring compression, Eq. (5).

        Args:
            q: Joint positions, [rad], shape (6,).
            delta_x: Spring compression δx, [m], in [0, spring_travel].

        Returns:
            J_q with rows [v; ω] of C2 in world axes (``LOCAL_WORLD_ALIGNED``), shape (6, 6).
        """
        q_arr = joint_vector(q, "q")
        J, _ = self._contact_jacobian_and_R(q_arr, self._check_delta_x(delta_x))
        return J

    def contact_velocity(
        self, q: npt.ArrayLike, qd: npt.ArrayLike, f_s: float, f_s_dot: float
    ) -> FloatArray:
        """Twist of the contact point, ẏ = J_q q̇ + T_v K_s ḟ_s, Eq. (5)–(6).

        Sign: C2 sits at L − δx on the Z axis of {S2} (Eq. 3), so the tip moves along −Z of
        {S2} at dδx/dt. Eq. (5) is implemented with the rate of the spring force signed along +Z
        of {S2}, ḟ = −k_s dδx/dt, which equals the sensor's ḟ_s when compression reads negative
        (the tool pushing on sensor II along −Z); the result is the exact time derivative of
        :meth:`forward` either way, because δx depends on |f_s| only.

        Args:
            q: Joint positions, [rad], shape (6,).
            qd: Joint speeds, [rad/s], shape (6,).
            f_s: Axial spring force, [N].
            f_s_dot: Its rate, [N/s].

        Returns:
            ẏ = [v; ω] of C2 in world axes, [m/s] and [rad/s], shape (6,).
        """
        q_arr = as_array(q, (NUM_JOINTS,), "q")
        qd_arr = as_array(qd, (NUM_JOINTS,), "qd")
        delta_x = spring_deflection(f_s, self.tool)
        delta_x_dot = spring_deflection_rate(f_s, f_s_dot, self.tool)
        J_q, R_world_S2 = self._contact_jacobian_and_R(q_arr, delta_x)
        f_dot_S2 = np.array([0.0, 0.0, -self.tool.spring_stiffness * delta_x_dot, 0.0, 0.0, 0.0])
        K_s = spring_compliance(self.tool.spring_stiffness)
        ydot = J_q @ qd_arr + _block_diagonal(R_world_S2) @ (K_s @ f_dot_S2)
        return np.asarray(ydot, dtype=np.float64)

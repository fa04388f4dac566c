"""The end structure of Fig. 1: two F/T sensors, a handle, and a tool behind a 1-DOF spring.

One :class:`ToolDescription` feeds both the controller's Pinocchio model and the MuJoCo sim, so
the two cannot disagree about where the sensors, the handle and the tool tip are.

Frames (Fig. 1, Fig. 2), all mounted rigidly on the UR flange frame ``tool0``:

* {S1} sensor I, between the flange and the handle; {C1} the handle, fixed in {S1}.
* {S2} sensor II, between the flange and the tool. The tool (the spring plus the tip, everything
  beyond sensor II) slides along the Z axis of {S2}; unloaded, its tip {C2} is at distance L on
  that axis (Eq. 3). The Z axes of {S1} and {S2} are perpendicular (§2 of the paper).

Orientations are URDF roll-pitch-yaw: ``R = R_z(yaw) R_y(pitch) R_x(roll)`` (fixed axes X, Y, Z),
the convention of ``pinocchio.rpy.rpyToMatrix`` and of MuJoCo's ``euler="xyz"`` extrinsic form.

The defaults describe a plausible rig for the paper's experiments (two SRI sensors of 200 N range,
a light handle on the side, a 0.4 kg probe 0.15 m long on a 2000 N/m spring); the paper gives
none of these numbers except the sensor range, so measure your own and override them.
"""

from __future__ import annotations

import math
from typing import Self

import numpy as np
import pinocchio as pin
from pydantic import BaseModel, ConfigDict, Field, model_validator

from comanip._typing import FloatArray

#: Standard acceleration of gravity, [m/s²] (CGPM 1901), used for weights G = m g (Eq. 23).
STANDARD_GRAVITY = 9.80665

#: Largest |z_S1 · z_S2| accepted as "perpendicular" (unit vectors, so this is |cos| of the angle:
#: 1e-6 is about 0.2 arc-seconds off 90°, far below any machining tolerance yet above round-off).
PERPENDICULARITY_TOLERANCE = 1e-6

Vector3 = tuple[float, float, float]
_FROZEN = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


def rpy_to_matrix(rpy: Vector3) -> FloatArray:
    """Rotation matrix of URDF roll-pitch-yaw angles, R = R_z(yaw) R_y(pitch) R_x(roll).

    Args:
        rpy: (roll, pitch, yaw) in [rad].

    Returns:
        The rotation, shape (3, 3) (Pinocchio's ``rpy.rpyToMatrix``).
    """
    roll, pitch, yaw = rpy
    R: FloatArray = pin.rpy.rpyToMatrix(float(roll), float(pitch), float(yaw))
    return R


#: Below this |cos(pitch)| an orientation counts as gimbal-locked in :func:`matrix_to_rpy`.
GIMBAL_LOCK_COS = 1e-9


def matrix_to_rpy(R: FloatArray) -> Vector3:
    """URDF roll-pitch-yaw of a rotation matrix, the inverse of :func:`rpy_to_matrix`.

    At gimbal lock (pitch ±90°) roll and yaw turn about one axis; yaw is taken as 0.

    Args:
        R: A rotation matrix, shape (3, 3).

    Returns:
        (roll, pitch, yaw) in [rad], pitch in [−π/2, π/2].
    """
    cos_pitch = math.hypot(float(R[0, 0]), float(R[1, 0]))
    pitch = math.atan2(-float(R[2, 0]), cos_pitch)
    if cos_pitch < GIMBAL_LOCK_COS:
        sign = 1.0 if pitch > 0.0 else -1.0
        return (math.atan2(sign * float(R[0, 1]), float(R[1, 1])), pitch, 0.0)
    roll = math.atan2(float(R[2, 1]), float(R[2, 2]))
    yaw = math.atan2(float(R[1, 0]), float(R[0, 0]))
    return (roll, pitch, yaw)


class Pose(BaseModel):
    """A rigid placement of a child frame in a parent frame: T_parent_child."""

    model_config = _FROZEN

    xyz: Vector3 = Field(
        default=(0.0, 0.0, 0.0),
        description="Origin of the child frame in parent coordinates, [m].",
    )
    rpy: Vector3 = Field(
        default=(0.0, 0.0, 0.0),
        description="Orientation of the child frame as URDF roll, pitch, yaw, [rad] "
        "(R = R_z(yaw) R_y(pitch) R_x(roll)).",
    )

    def rotation(self) -> FloatArray:
        """R_parent_child, shape (3, 3)."""
        return rpy_to_matrix(self.rpy)

    def translation(self) -> FloatArray:
        """p_parent_child, the child origin in parent coordinates, [m], shape (3,)."""
        return np.array(self.xyz, dtype=np.float64)

    def homogeneous(self) -> FloatArray:
        """T_parent_child as a homogeneous matrix, shape (4, 4)."""
        T = np.eye(4)
        T[:3, :3] = self.rotation()
        T[:3, 3] = self.translation()
        return T


class SensorSpec(BaseModel):
    """Measuring range of a 6-axis force/torque sensor (the same on each of its three axes)."""

    model_config = _FROZEN

    force_range: float = Field(
        default=200.0, gt=0.0, description="Rated force per axis, [N] (§6: SRI sensor, 200 N)."
    )
    torque_range: float = Field(default=10.0, gt=0.0, description="Rated torque per axis, [N·m].")


class ToolDescription(BaseModel):
    """Geometry, inertia and spring of the end structure of Fig. 1 (all SI, frames in the docstring
    of :mod:`comanip.tool`).

    Raises (on construction, as pydantic ``ValidationError``, a ``ValueError``):
        If the Z axes of the two sensors are not perpendicular, if a mass, length or stiffness is
        not positive, or if the spring travel is not shorter than the tool.
    """

    model_config = _FROZEN

    handle_sensor_mount: Pose = Field(
        default=Pose(xyz=(0.06, 0.0, 0.03), rpy=(0.0, math.pi / 2.0, 0.0)),
        description="T_tool0_S1: sensor I (handle sensor) on the flange. Default: on the side, "
        "its Z axis along +X of tool0.",
    )
    tool_sensor_mount: Pose = Field(
        default=Pose(xyz=(0.0, 0.0, 0.04)),
        description="T_tool0_S2: sensor II (tool sensor) on the flange. Default: coaxial with the "
        "flange, 0.04 m out (adapter plus sensor body), so the tool points along tool0's Z.",
    )
    handle_frame: Pose = Field(
        default=Pose(xyz=(0.0, 0.0, 0.08)),
        description="T_S1_C1: the handle frame {C1} in sensor I, where the operator grips.",
    )
    handle_mass: float = Field(
        default=0.2, ge=0.0, description="Mass of the handle beyond sensor I, [kg]."
    )
    handle_com: Vector3 = Field(
        default=(0.0, 0.0, 0.05),
        description="Centre of mass of the handle in {S1} coordinates, [m].",
    )
    tool_mass: float = Field(
        default=0.4,
        ge=0.0,
        description="Mass of everything beyond sensor II (spring and tip), [kg]; G = m g (Eq. 23).",
    )
    tool_com: Vector3 = Field(
        default=(0.0, 0.0, 0.07),
        description="Centre of mass of the tool in {S2} coordinates, [m]; r of Eq. 24–25.",
    )
    tool_length: float = Field(
        default=0.15,
        gt=0.0,
        description="L: distance of the unloaded tip {C2} from the origin of {S2} along its Z "
        "axis, [m] (Eq. 3).",
    )
    spring_stiffness: float = Field(
        default=2000.0, gt=0.0, description="k_s: stiffness of the 1-DOF spring, [N/m] (Eq. 2)."
    )
    tip_radius: float = Field(
        default=0.0025,
        ge=0.0,
        le=0.02,
        description="Radius of the ball at the tool's tip, [m]; 0 for a point. The tip {C2} is "
        "the ball's foremost point on the axis; a force on the ball acts through its centre.",
    )
    spring_travel: float = Field(
        default=0.02,
        gt=0.0,
        description="Largest compression of the spring before it hits its stop, [m]; the "
        "deflection δx of Eq. 2 is clipped to it. Must be shorter than L.",
    )
    handle_sensor: SensorSpec = Field(
        default=SensorSpec(), description="Range of sensor I (handle)."
    )
    tool_sensor: SensorSpec = Field(default=SensorSpec(), description="Range of sensor II (tool).")

    @model_validator(mode="after")
    def _check_geometry(self) -> Self:
        z_S1 = self.handle_sensor_mount.rotation()[:, 2]
        z_S2 = self.tool_sensor_mount.rotation()[:, 2]
        cos_angle = float(z_S1 @ z_S2)
        if abs(cos_angle) > PERPENDICULARITY_TOLERANCE:
            angle_deg = math.degrees(math.acos(max(-1.0, min(1.0, cos_angle))))
            raise ValueError(
                "the Z axes of sensor I (handle_sensor_mount) and sensor II (tool_sensor_mount) "
                f"must be perpendicular (|z_S1 · z_S2| ≤ {PERPENDICULARITY_TOLERANCE}), "
                f"got z_S1 · z_S2 = {cos_angle:.3g} (angle {angle_deg:.4f}°)"
            )
        if self.spring_travel >= self.tool_length:
            raise ValueError(
                f"spring_travel ({self.spring_travel} m) must be shorter than tool_length "
                f"L ({self.tool_length} m): the tip cannot pass behind sensor II"
            )
        return self

    @classmethod
    def default(cls) -> ToolDescription:
        """The default rig described in the module docstring."""
        return cls()

    # The paper's symbols, read-only views of the fields above. Plain properties rather than
    # pydantic computed fields so that ``model_dump()`` round-trips through ``extra="forbid"``.

    @property
    def L(self) -> float:
        """Unloaded tool length L, [m] (Eq. 3)."""
        return self.tool_length

    @property
    def k_s(self) -> float:
        """Spring stiffness k_s, [N/m] (Eq. 2)."""
        return self.spring_stiffness

    @property
    def weight_N(self) -> float:
        """Weight G of the tool beyond sensor II, [N] (Eq. 23), with standard gravity."""
        return self.tool_mass * STANDARD_GRAVITY

    @property
    def handle_weight_N(self) -> float:
        """Weight of the handle beyond sensor I, [N], with standard gravity."""
        return self.handle_mass * STANDARD_GRAVITY

    @property
    def max_spring_force(self) -> float:
        """Axial force that fully compresses the spring, k_s · travel, [N]."""
        return self.spring_stiffness * self.spring_travel

    @property
    def T_tool0_S1(self) -> FloatArray:
        """Sensor I in the flange frame, shape (4, 4)."""
        return self.handle_sensor_mount.homogeneous()

    @property
    def T_tool0_S2(self) -> FloatArray:
        """Sensor II in the flange frame, shape (4, 4)."""
        return self.tool_sensor_mount.homogeneous()

    @property
    def T_S1_C1(self) -> FloatArray:
        """Handle frame in sensor I, shape (4, 4)."""
        return self.handle_frame.homogeneous()

    @property
    def T_S2_C2_unloaded(self) -> FloatArray:
        """Unloaded tip in sensor II (Eq. 3 with δx = 0), shape (4, 4)."""
        T = np.eye(4)
        T[2, 3] = self.tool_length
        return T

"""Scenarios: everything about a simulated run that the controller is not told.

A :class:`Scenario` describes the world of one simulated run: the surface (unknown to the
controller), the nominal tool description the services are configured with and how the real rig
departs from it (:class:`Rig`, :func:`true_tool`), the arm's speedJ tracking (:class:`Arm`),
the sensors' offsets, drift, noise, gains, cross-talk and resolution, the initial pose and
misalignment, the simulated operator, and the settings handed to the control services (force
setpoint, safe region, θ_r). It is validated by
pydantic and read from TOML; every field is documented in ``docs/scenarios.md``.

Only pure data lives here: the sim builds MuJoCo from it, the experiment runner derives the
services' settings from it.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from comanip.scenario_operator import Operator
from comanip.scenario_surface import Surface
from comanip.tool import Pose, ToolDescription, matrix_to_rpy

Vector3 = tuple[float, float, float]
Vector6 = tuple[float, float, float, float, float, float]
_STRICT = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

#: Largest relative departure of the world from the nominal description [-]: beyond 50 % the
#: "nominal" description is not a description of that rig at all.
MAX_RELATIVE_TOLERANCE = 0.5


def _relative_error(description: str) -> Any:
    """A field of the world's relative departure from the nominal rig: 0 (none) by default,
    within ±:data:`MAX_RELATIVE_TOLERANCE`."""
    return Field(
        0.0, ge=-MAX_RELATIVE_TOLERANCE, le=MAX_RELATIVE_TOLERANCE, description=description
    )


#: Largest mounting offset [m] and rotation [deg] of a sensor, and centre-of-mass offset [m],
#: that is still an error of the nominal rig rather than another rig.
MAX_MOUNT_OFFSET_M = 0.01
MAX_MOUNT_ROTATION_DEG = 10.0
MAX_COM_OFFSET_M = 0.05

#: The UR5 joint angles [rad] where every default scenario starts: tool pointing straight down,
#: well away from singularities (comanip.ur5.Q_HOME).
Q_START: Vector6 = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)


class SensorModel(BaseModel):
    """How one simulated F/T sensor departs from the truth (§4: f = f₀ + f_g + f_c)."""

    model_config = _STRICT

    offset: Vector6 = Field(
        (0.0,) * 6, description="Zero-drift offset [f₀; τ₀] at t = 0, sensor frame [N, N·m]."
    )
    drift_rate: Vector6 = Field(
        (0.0,) * 6,
        description="Slow linear drift of the offset, [N/s, N·m/s] (temperature, §4).",
    )
    noise_force: float = Field(
        0.05, ge=0.0, description="Standard deviation of white force noise per axis [N]."
    )
    noise_torque: float = Field(
        0.002, ge=0.0, description="Standard deviation of white torque noise per axis [N·m]."
    )
    rate_hz: float = Field(200.0, gt=0.0, le=10000.0, description="Sample rate [Hz] (paper: 200).")
    gain_error: Vector6 = Field(
        (0.0,) * 6,
        description="Relative gain error per channel [-]: channel i reads (1 + gain_error_i) times "
        "its true value (calibration uncertainty of the sensor's matrix).",
    )
    cross_talk: tuple[Vector6, Vector6, Vector6, Vector6, Vector6, Vector6] = Field(
        ((0.0,) * 6,) * 6,
        description="Cross-axis coupling [-], as datasheets give it: a full-scale load on channel "
        "j reads cross_talk[i][j] of channel i's full scale on channel i (diagonal ignored; "
        "use gain_error).",
    )
    resolution_force: float = Field(
        0.0, ge=0.0, le=10.0, description="Quantisation step of a force channel [N]; 0: none."
    )
    resolution_torque: float = Field(
        0.0, ge=0.0, le=1.0, description="Quantisation step of a torque channel [N·m]; 0: none."
    )

    @model_validator(mode="after")
    def _bounded_errors(self) -> SensorModel:
        for i, gain in enumerate(self.gain_error):
            if abs(gain) > MAX_RELATIVE_TOLERANCE:
                raise ValueError(
                    f"gain_error[{i}] = {gain}: a gain error over "
                    f"{MAX_RELATIVE_TOLERANCE:.0%} is not a sensor"
                )
        for i, row in enumerate(self.cross_talk):
            for j, value in enumerate(row):
                if i != j and abs(value) > MAX_RELATIVE_TOLERANCE:
                    raise ValueError(
                        f"cross_talk[{i}][{j}] = {value}: coupling over "
                        f"{MAX_RELATIVE_TOLERANCE:.0%} is not a sensor"
                    )
        return self


class Region(BaseModel):
    """The safe region handed to the safety service (experiment 4: an annulus)."""

    model_config = _STRICT

    type: Literal["annulus", "box", "sphere", "none"] = Field("none", description="Shape.")
    centre: Vector3 | None = Field(
        None, description="Axis point / centre, world [m]; None: the contact point at the start."
    )
    axis: Vector3 = Field((0.0, 0.0, 1.0), description="Annulus axis direction, world.")
    r_in: float = Field(0.03, ge=0.0, description="Annulus inner radius [m].")
    r_out: float = Field(0.09, gt=0.0, description="Annulus outer radius, or sphere radius [m].")
    half_extents: Vector3 = Field((0.1, 0.1, 0.1), description="Box half extents [m].")

    @model_validator(mode="after")
    def _radii(self) -> Region:
        if self.type == "annulus" and not self.r_out > self.r_in:
            raise ValueError(f"r_out ({self.r_out}) must exceed r_in ({self.r_in})")
        return self


class MountError(BaseModel):
    """How a sensor sits on the flange against its nominal mount (machining, assembly).

    The true mount is T_tool0_S = T_nominal · T_error: the error is expressed in the nominal
    sensor frame, a translation ``xyz`` and a rotation R(``rpy_deg``) (URDF roll-pitch-yaw).
    """

    model_config = _STRICT

    xyz: Vector3 = Field(
        (0.0, 0.0, 0.0), description="Offset of the sensor origin, nominal sensor frame [m]."
    )
    rpy_deg: Vector3 = Field(
        (0.0, 0.0, 0.0), description="Rotation error, roll-pitch-yaw in the nominal frame [deg]."
    )

    @model_validator(mode="after")
    def _bounded(self) -> MountError:
        if max(abs(v) for v in self.xyz) > MAX_MOUNT_OFFSET_M:
            raise ValueError(f"xyz {self.xyz}: over {MAX_MOUNT_OFFSET_M} m is not a mounting error")
        if max(abs(v) for v in self.rpy_deg) > MAX_MOUNT_ROTATION_DEG:
            raise ValueError(
                f"rpy_deg {self.rpy_deg}: over {MAX_MOUNT_ROTATION_DEG}° is not a mounting error"
            )
        return self


class Rig(BaseModel):
    """How the lab's end structure departs from the nominal :class:`ToolDescription`.

    The services are configured with the nominal description (``Scenario.tool``, what a lab
    writes from drawings and datasheets); the sim builds the rig that is really there,
    :func:`true_tool` of the two. No service ever reads this. All zero (the default) is a rig
    built exactly to its drawings, which unit tests of the physics use; the experiments'
    default scenarios never are (``docs/scenarios.md``).
    """

    model_config = _STRICT

    tool_mass_rel: float = _relative_error(
        "Relative error of the tool's mass: true = nominal (1 + value) [-]."
    )
    tool_com_offset: Vector3 = Field(
        (0.0, 0.0, 0.0), description="True minus nominal tool centre of mass, in {S2} [m]."
    )
    handle_mass_rel: float = _relative_error("Relative error of the handle's mass [-].")
    handle_com_offset: Vector3 = Field(
        (0.0, 0.0, 0.0), description="True minus nominal handle centre of mass, in {S1} [m]."
    )
    tool_length_offset: float = Field(
        0.0, ge=-0.02, le=0.02, description="True minus nominal tool length L [m]."
    )
    spring_stiffness_rel: float = _relative_error("Relative error of the spring stiffness k_s [-].")
    spring_damping_ratio: float = Field(
        1.0,
        gt=0.0,
        le=10.0,
        description="Damping ratio of the tool on its spring [-] (the nominal model has none).",
    )
    tool_sensor_mount: MountError = Field(
        default_factory=MountError, description="Sensor II's mounting error."
    )
    handle_sensor_mount: MountError = Field(
        default_factory=MountError, description="Sensor I's mounting error."
    )

    @model_validator(mode="after")
    def _bounded_offsets(self) -> Rig:
        for name in ("tool_com_offset", "handle_com_offset"):
            value = getattr(self, name)
            if max(abs(v) for v in value) > MAX_COM_OFFSET_M:
                raise ValueError(f"{name} {value}: over {MAX_COM_OFFSET_M} m is another tool")
        return self


class Arm(BaseModel):
    """How the arm executes ``speedJ`` beyond the acceleration and speed limits."""

    model_config = _STRICT

    speedj_delay_s: float = Field(
        0.0,
        ge=0.0,
        le=0.05,
        description="Dead time from a command's arrival to the arm acting on it [s] (the UR "
        "takes a command at its next control cycle).",
    )
    speedj_time_constant_s: float = Field(
        0.0,
        ge=0.0,
        le=0.1,
        description="First-order lag of the joint velocity reference behind the command [s].",
    )


def true_tool(nominal: ToolDescription, rig: Rig) -> ToolDescription:
    """The end structure that is really there: the nominal description with the rig's errors.

    The result is built without the nominal model's perpendicularity check: a real rig's sensor
    axes are perpendicular only to its mounting tolerance. Only the sim may use it.

    Args:
        nominal: What the services are configured with.
        rig: How the rig departs from it.

    Returns:
        The true description (masses, centres of mass, L, k_s, sensor mounts).
    """

    def mounted(pose: Pose, error: MountError) -> Pose:
        T = (
            pose.homogeneous()
            @ Pose(xyz=error.xyz, rpy=tuple(math.radians(a) for a in error.rpy_deg)).homogeneous()
        )
        return Pose(xyz=tuple(T[:3, 3].tolist()), rpy=matrix_to_rpy(T[:3, :3]))

    def shifted(a: Vector3, b: Vector3) -> Vector3:
        return (a[0] + b[0], a[1] + b[1], a[2] + b[2])

    fields = dict(nominal)
    fields.update(
        tool_mass=nominal.tool_mass * (1.0 + rig.tool_mass_rel),
        tool_com=shifted(nominal.tool_com, rig.tool_com_offset),
        handle_mass=nominal.handle_mass * (1.0 + rig.handle_mass_rel),
        handle_com=shifted(nominal.handle_com, rig.handle_com_offset),
        tool_length=nominal.tool_length + rig.tool_length_offset,
        spring_stiffness=nominal.spring_stiffness * (1.0 + rig.spring_stiffness_rel),
        tool_sensor_mount=mounted(nominal.tool_sensor_mount, rig.tool_sensor_mount),
        handle_sensor_mount=mounted(nominal.handle_sensor_mount, rig.handle_sensor_mount),
    )
    return ToolDescription.model_construct(**fields)


class Task(BaseModel):
    """What the control services are told: the only part of a scenario they may know."""

    model_config = _STRICT

    force_setpoint: float = Field(
        6.0, ge=5.0, le=20.0, description="Contact force setpoint f_d [N] (design: 5–20 N)."
    )
    theta_r_deg: float = Field(
        0.0, ge=0.0, lt=90.0, description="Safe cone half-angle θ_r about the normal [deg]."
    )
    region: Region = Field(default_factory=Region, description="Safe region.")
    approach: bool = Field(
        False,
        description="Out of contact, move along the tool axis toward the (unknown) surface "
        "(experiment 2, no person).",
    )
    edge_limits: bool = Field(
        True,
        description="The safety service's soft limits at the workspace's edges (reach, wrist, "
        "shoulder, joint limits, manipulability; comanip.edges); false: Eq. 21's DLS alone.",
    )


class Scenario(BaseModel):
    """One simulated run."""

    model_config = _STRICT

    name: str = Field("custom", description="Label written into the report.")
    duration_s: float = Field(10.0, gt=0.0, le=600.0, description="Simulated time [s].")
    robot_rate_hz: Annotated[float, Field(gt=0.0, le=1000.0)] = Field(
        125.0, description="Robot control rate [Hz]: 125 CB3, 500 e-Series."
    )
    physics_dt: float = Field(
        0.001, gt=0.0, le=0.002, description="MuJoCo time step [s] (a divisor of the periods)."
    )
    seed: int = Field(
        0, ge=0, description="Seed of the sensors' noise and of the simulated person (own streams)."
    )
    q0: Vector6 = Field(Q_START, description="Initial joint angles [rad].")
    misalignment_deg: float = Field(
        0.0, ge=0.0, le=45.0, description="Initial tilt of the tool axis from straight down [deg]."
    )
    tool: ToolDescription = Field(
        default_factory=ToolDescription.default,
        description="The nominal end structure: the description the services are configured "
        "with (the sim builds :func:`true_tool` of it and ``rig``).",
    )
    rig: Rig = Field(
        default_factory=Rig, description="How the real end structure departs from ``tool``."
    )
    arm: Arm = Field(default_factory=Arm, description="How the arm tracks speedJ.")
    surface: Surface = Field(default_factory=Surface, description="The unknown environment.")
    handle_sensor: SensorModel = Field(
        default_factory=SensorModel, description="Sensor I (handle) imperfections."
    )
    tool_sensor: SensorModel = Field(
        default_factory=SensorModel, description="Sensor II (tool) imperfections."
    )
    operator: Operator = Field(default_factory=Operator, description="The simulated person.")
    task: Task = Field(default_factory=Task, description="What the controller is told.")

    @model_validator(mode="after")
    def _rates(self) -> Scenario:
        ticks = (1.0 / self.robot_rate_hz) / self.physics_dt
        if abs(ticks - round(ticks)) > 1e-6 or round(ticks) < 1:
            raise ValueError(
                f"physics_dt ({self.physics_dt} s) must divide the robot period "
                f"({1.0 / self.robot_rate_hz} s)"
            )
        return self


def _rotation_angle_deg(rpy_deg: Vector3) -> float:
    R = Pose(rpy=tuple(math.radians(a) for a in rpy_deg)).rotation()
    cos_angle = max(-1.0, min(1.0, 0.5 * (float(R.trace()) - 1.0)))
    return math.degrees(math.acos(cos_angle))


def world_deviation(scenario: Scenario) -> dict[str, float]:
    """How far the scenario's world is from the nominal description the services get.

    One figure per kind of error, each zero for a rig built exactly to its drawings (what
    metrics.json records as ``world_vs_nominal``): relative errors in %, lengths in mm, angles
    in degrees (a mount's rotation error as one angle), the sensors' largest gain error and
    cross-talk in %, the arm's delay and lag in ms.
    """
    rig, arm = scenario.rig, scenario.arm

    def norm_mm(v: Vector3) -> float:
        return 1000.0 * math.sqrt(sum(x * x for x in v))

    def largest(values: tuple[float, ...]) -> float:
        return 100.0 * max(abs(v) for v in values)

    def coupling(model: SensorModel) -> float:
        return 100.0 * max(
            abs(v) for i, row in enumerate(model.cross_talk) for j, v in enumerate(row) if i != j
        )

    return {
        "tool_mass_pct": 100.0 * rig.tool_mass_rel,
        "tool_com_mm": norm_mm(rig.tool_com_offset),
        "handle_mass_pct": 100.0 * rig.handle_mass_rel,
        "handle_com_mm": norm_mm(rig.handle_com_offset),
        "tool_length_mm": 1000.0 * rig.tool_length_offset,
        "spring_stiffness_pct": 100.0 * rig.spring_stiffness_rel,
        "tool_sensor_mount_deg": _rotation_angle_deg(rig.tool_sensor_mount.rpy_deg),
        "tool_sensor_mount_mm": norm_mm(rig.tool_sensor_mount.xyz),
        "handle_sensor_mount_deg": _rotation_angle_deg(rig.handle_sensor_mount.rpy_deg),
        "handle_sensor_mount_mm": norm_mm(rig.handle_sensor_mount.xyz),
        "tool_sensor_gain_pct": largest(scenario.tool_sensor.gain_error),
        "tool_sensor_cross_talk_pct": coupling(scenario.tool_sensor),
        "handle_sensor_gain_pct": largest(scenario.handle_sensor.gain_error),
        "handle_sensor_cross_talk_pct": coupling(scenario.handle_sensor),
        "speedj_delay_ms": 1000.0 * arm.speedj_delay_s,
        "speedj_lag_ms": 1000.0 * arm.speedj_time_constant_s,
    }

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
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from comanip.tool import Pose, ToolDescription, matrix_to_rpy

Vector3 = tuple[float, float, float]
Vector6 = tuple[float, float, float, float, float, float]
_STRICT = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

#: Largest relative departure of the world from the nominal description [-]: beyond 50 % the
#: "nominal" description is not a description of that rig at all.
MAX_RELATIVE_TOLERANCE = 0.5

#: Largest mounting offset [m] and rotation [deg] of a sensor, and centre-of-mass offset [m],
#: that is still an error of the nominal rig rather than another rig.
MAX_MOUNT_OFFSET_M = 0.01
MAX_MOUNT_ROTATION_DEG = 10.0
MAX_COM_OFFSET_M = 0.05

#: The UR5 joint angles [rad] where every default scenario starts: tool pointing straight down,
#: well away from singularities (comanip.model.Q_HOME).
Q_START: Vector6 = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)


class Bump(BaseModel):
    """A small sphere on the surface, of its own material: a stiff obstacle in the tool's way
    (the contact-force ceiling's test)."""

    model_config = _STRICT

    position: Vector3 = Field(description="Centre of the bump's sphere, world frame [m].")
    radius: float = Field(0.005, gt=0.0, le=0.05, description="Radius of the bump [m].")
    stiffness: float = Field(
        1e5, gt=0.0, le=1e7, description="Contact stiffness of the bump's material [N/m]."
    )
    damping: float | None = Field(
        None, ge=0.0, le=1e5, description="Its damping [N·s/m]; None: critically damped."
    )


SurfaceType = Literal["plane", "cylinder", "sphere", "bowl", "trough", "waves", "none"]


class Surface(BaseModel):
    """The environment the tool touches; unknown to the controller.

    A ``plane`` passes through ``position`` with its normal tilted by ``angle_deg`` from world +z
    about world ``tilt_axis``; with ``extent`` it is a square plate of that half-width, whose
    edges the tool can slide off. A ``cylinder`` (axis along world ``tilt_axis``) or a
    ``sphere`` of ``radius`` is centred at ``position``; the tool touches its outside. A
    ``bowl`` is the inside of that sphere and a ``trough`` the inside of that cylinder (their
    bottom ``radius`` below ``position``); ``waves`` a free-form height field through
    ``position``, z = A (sin(2π x/λ) + ½ sin(2π (0.6 x + 0.8 y)/(0.7 λ) + 1)) of
    ``wave_amplitude`` A and ``wave_length`` λ in coordinates from ``position``. Bowl, trough
    and waves are MuJoCo height fields of half-width ``extent``. ``none`` is free space.
    """

    model_config = _STRICT

    type: SurfaceType = Field("plane", description="Shape of the surface.")
    position: Vector3 = Field(
        (0.49, 0.11, 0.20),
        description="A point on the plane, or the centre of a cylinder/sphere, world frame [m].",
    )
    angle_deg: float = Field(
        0.0, ge=-60.0, le=60.0, description="Tilt of the plane's normal from world +z [deg]."
    )
    tilt_axis: Literal["x", "y"] = Field(
        "y", description="World axis the plane is tilted about; the cylinder's axis."
    )
    radius: float = Field(
        0.3, gt=0.0, description="Radius of a cylinder, sphere, bowl or trough [m]."
    )
    extent: float | None = Field(
        None,
        gt=0.0,
        le=1.0,
        description="Half-width of a finite plane (a plate with edges), or of a height field "
        "(bowl, trough, waves; default 0.15 m, a bowl's at most 0.95 radius) [m]; None: an "
        "infinite plane.",
    )
    wave_amplitude: float = Field(
        0.01, gt=0.0, le=0.05, description="Amplitude A of the waves' height field [m]."
    )
    wave_length: float = Field(
        0.15, ge=0.02, le=1.0, description="Wavelength λ of the waves' height field [m]."
    )
    bumps: tuple[Bump, ...] = Field(
        (), description="Small stiff spheres on the surface ([[surface.bumps]] tables)."
    )
    friction: float = Field(
        0.1,
        ge=0.0,
        le=2.0,
        description="Kinetic (sliding) Coulomb friction coefficient tool/surface μ_k [-].",
    )
    friction_static: float | None = Field(
        None,
        ge=0.0,
        le=2.0,
        description="Static (sticking) friction coefficient μ_s ≥ μ_k [-]: the tip sticks "
        "until the tangential force exceeds μ_s times the normal force, then slides at μ_k "
        "(stick-slip); None: μ_s = μ_k.",
    )
    stiffness: float | None = Field(
        None,
        gt=0.0,
        le=1e7,
        description="Contact stiffness of the surface material [N/m]; None: the stiffest MuJoCo "
        "contact at this time step (about 8e4 N/m for the default tool, see docs/sim.md).",
    )
    damping: float | None = Field(
        None,
        ge=0.0,
        le=1e5,
        description="Contact damping of the surface material [N·s/m]; None: critically damped "
        "for the tool on the contact (with ``stiffness``) or MuJoCo's (without).",
    )
    remove_at_s: float | None = Field(
        None,
        gt=0.0,
        description="Sim time at which the surface vanishes, as if pulled away mid-contact "
        "(the contact-loss test) [s]; None: never.",
    )

    @model_validator(mode="after")
    def _static_friction(self) -> Surface:
        if self.friction_static is not None and self.friction_static < self.friction:
            raise ValueError(
                f"friction_static ({self.friction_static}) must be at least the kinetic "
                f"friction ({self.friction})"
            )
        return self

    @property
    def mu_static(self) -> float:
        """μ_s: ``friction_static``, or ``friction`` when it is None."""
        return self.friction if self.friction_static is None else self.friction_static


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


#: Highest frequency of the person's tremor band [Hz]: physiological tremor is at 8–12 Hz and a
#: person's voluntary motion below ~10 Hz; 50 Hz keeps the band far below the physics step's
#: Nyquist frequency (250 Hz at the largest physics_dt).
MAX_TREMOR_HZ = 50.0
#: Highest frequency of the slow wander of the hand's impedance [Hz]: slow against the tremor
#: and the hand's own motion (co-contraction changes over seconds).
MAX_IMPEDANCE_WANDER_HZ = 2.0


def _band(value: tuple[float, float], name: str, high_limit: float, closed: bool) -> None:
    low, high = value
    top_ok = high <= high_limit if closed else high < high_limit
    if not (0.0 < low < high and top_ok):
        bound = "≤" if closed else "<"
        raise ValueError(
            f"{name}: must be (low, high) with 0 < low < high {bound} {high_limit:g} Hz, "
            f"got {value}"
        )


class Operator(BaseModel):
    """The simulated person: a hand pulling the handle grip so the watched point follows a path.

    The target moves along ``path`` at ``speed`` starting at ``start_s``; the hand holds the grip,
    a point ``grip_offset`` from the handle frame {C1}, so a pull also twists the handle about the
    sensor (the force/torque coupling of §6, experiment 3). The person corrects what they saw
    ``reaction_delay_s`` ago, trembles at 8–12 Hz, stiffens and relaxes the arm slowly, and
    cannot push harder than ``max_force_N``; they know nothing of the safe region or the
    robot's weights (``services/sim/operator.py``).
    """

    model_config = _STRICT

    path: Literal["none", "circle", "line", "back_and_forth"] = Field(
        "none", description="Path of the hand's target; none: the hand is off the handle."
    )
    centre: Vector3 | None = Field(
        None,
        description="Circle centre, line start, or back-and-forth midpoint, world [m] (with "
        "anchor = start: from the contact point at the start); None: that contact point.",
    )
    anchor: Literal["world", "start"] = Field(
        "world",
        description="What centre is measured from: world: the world's origin; start: the "
        "tool tip where the person takes hold (the real one: the person sees the tool).",
    )
    radius: float = Field(0.05, gt=0.0, description="Circle radius [m].")
    direction: Vector3 = Field(
        (1.0, 0.0, 0.0), description="Line / back-and-forth direction, world (normalised)."
    )
    length: float = Field(
        0.1, gt=0.0, description="Line length, or half-amplitude of back-and-forth [m]."
    )
    speed: float = Field(0.02, gt=0.0, le=0.25, description="Target speed along the path [m/s].")
    start_s: float = Field(1.0, ge=0.0, description="When the hand starts moving [s].")
    stiffness: float = Field(
        400.0,
        gt=0.0,
        description="Hand stiffness toward the target, its mean over the run (it wanders by "
        "impedance_variation) [N/m] (arm-held grip).",
    )
    damping: float = Field(
        20.0,
        ge=0.0,
        description="Hand damping, its mean over the run (it wanders with the stiffness) [N·s/m].",
    )
    grip_offset: Vector3 = Field(
        (0.0, 0.0, 0.03),
        description="Where the hand holds, from the handle frame {C1}, in {C1} [m].",
    )
    vertical: bool = Field(
        False,
        description="The hand corrects the height too (a 3-D spring): a person guiding in free "
        "space holds the height they see. False: horizontally only (contact tasks, where "
        "the force control keeps the tool on the surface).",
    )
    watch: Literal["tip", "grip"] = Field(
        "tip",
        description="What the person steers by eye: tip: the spring pulls the grip by the tool "
        "tip's error to the path (the paper's visual feedback, §6 exp. 3); grip: toward the "
        "path carried by the start grip-to-tip offset, blind to the tool turning.",
    )
    reaction_delay_s: float = Field(
        0.2,
        ge=0.0,
        le=1.0,
        description="Reaction delay: the hand corrects the watched point's error to the path "
        "as the person saw the tool this long ago (the path, the intention, is not delayed); "
        "rounded to whole physics steps [s] (people: 0.15–0.25 s).",
    )
    tremor_N: float = Field(
        0.3,
        ge=0.0,
        le=5.0,
        description="Physiological tremor of the hand force: its RMS per world axis, on all "
        "three axes [N] (a few tenths of a newton).",
    )
    tremor_band_hz: tuple[float, float] = Field(
        (8.0, 12.0),
        description="Band (low, high) of the tremor, 0 < low < high < 50 Hz; physiological "
        "tremor is at 8–12 Hz [Hz].",
    )
    impedance_variation: float = Field(
        0.3,
        ge=0.0,
        lt=1.0,
        description="How far the hand's stiffness and damping wander from their means over "
        "the run, as a fraction: both scale by 1 + a·m(t), |m| ≤ 1, m slow (co-contraction) "
        "[-].",
    )
    impedance_band_hz: tuple[float, float] = Field(
        (0.1, 0.5),
        description="Band (low, high) of that slow wander, 0 < low < high ≤ 2 Hz [Hz].",
    )
    max_force_N: float = Field(
        60.0,
        gt=0.0,
        le=300.0,
        description="Largest hand force a person applies: |f| of spring and tremor together is "
        "scaled down to it, its direction kept [N] (a brief one-handed push: 50–100 N).",
    )
    release_s: float | None = Field(
        None,
        gt=0.0,
        description="When the person lets go of the handle: from then on the hand applies no "
        "force, tremor included [s]; None: never (the workspace-edge runs stop pulling).",
    )

    @field_validator("tremor_band_hz")
    @classmethod
    def _tremor_band(cls, value: tuple[float, float]) -> tuple[float, float]:
        _band(value, "tremor_band_hz", MAX_TREMOR_HZ, closed=False)
        return value

    @field_validator("impedance_band_hz")
    @classmethod
    def _impedance_band(cls, value: tuple[float, float]) -> tuple[float, float]:
        _band(value, "impedance_band_hz", MAX_IMPEDANCE_WANDER_HZ, closed=True)
        return value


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

    tool_mass_rel: float = Field(
        0.0,
        ge=-MAX_RELATIVE_TOLERANCE,
        le=MAX_RELATIVE_TOLERANCE,
        description="Relative error of the tool's mass: true = nominal (1 + value) [-].",
    )
    tool_com_offset: Vector3 = Field(
        (0.0, 0.0, 0.0), description="True minus nominal tool centre of mass, in {S2} [m]."
    )
    handle_mass_rel: float = Field(
        0.0,
        ge=-MAX_RELATIVE_TOLERANCE,
        le=MAX_RELATIVE_TOLERANCE,
        description="Relative error of the handle's mass [-].",
    )
    handle_com_offset: Vector3 = Field(
        (0.0, 0.0, 0.0), description="True minus nominal handle centre of mass, in {S1} [m]."
    )
    tool_length_offset: float = Field(
        0.0, ge=-0.02, le=0.02, description="True minus nominal tool length L [m]."
    )
    spring_stiffness_rel: float = Field(
        0.0,
        ge=-MAX_RELATIVE_TOLERANCE,
        le=MAX_RELATIVE_TOLERANCE,
        description="Relative error of the spring stiffness k_s [-].",
    )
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

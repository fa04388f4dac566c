"""The MuJoCo world of the sim: the UR5 of the controller's URDF, the end structure of Fig. 1 and
the unknown surface, built from one :class:`~comanip.scenario.Scenario`.

The arm comes from the same URDF as :class:`comanip.model.RobotModel` (``ur5_urdf_path()``), with
every mesh dropped (only the tool tip collides; the links need no geometry for the physics) and
``fusestatic`` off so that ``tool0`` survives as a body. On ``tool0`` the end structure is added
from the :class:`~comanip.tool.ToolDescription`:

* body ``sensor_I`` at ``T_tool0_S1`` with the site ``S1`` (sensor I, the handle sensor), and its
  child ``handle`` at ``T_S1_C1`` (site ``C1``, the grip site ``grip``) carrying the handle mass;
* body ``sensor_II`` at ``T_tool0_S2`` with the site ``S2`` (sensor II, the tool sensor), and its
  child ``tool`` on the slide joint ``spring`` along Z of {S2}, carrying the tool mass, the tip
  sphere geom ``tip`` and the site ``tip`` at the tip point C2 (Eq. 3).

The sensor bodies are massless and welded to ``tool0``, so MuJoCo's ``force``/``torque`` sensors on
their sites measure exactly the wrench that passes through each sensor (the load side's subtree).

The spring. The slide coordinate s is the tool's displacement along +Z of {S2}; the compression is
δx = −s, limited to [0, spring_travel]. The spring's rest position is set so that, with the tool
pointing straight down and nothing touching it, the tool hangs at s = 0 (tip at L): the spring
carries the tool's weight there. Then Eq. 2 holds exactly in that pose, k_s δx = F for an axial
contact force F, and tilted by θ the spring is compressed by G (1 − cos θ) / k_s more (0.11 mm at
19° for the default tool). Damping makes the tool on its spring critically damped.

The arm is driven like a UR servo: per joint a position actuator (stiffness K_p) and a velocity
actuator (damping K_d, integrated implicitly) track a reference position and velocity
(:mod:`.core`); the arm links are gravity-compensated (MuJoCo ``gravcomp``), the end structure is
not, so the sensors feel its weight. Gains are set from the joint-space inertia at q0 for a
critically damped servo of :data:`SERVO_BANDWIDTH_HZ`.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray
from comanip.errors import ModelError
from comanip.scenario import Scenario, true_tool
from comanip.scenario_surface import Surface
from comanip.tool import STANDARD_GRAVITY, ToolDescription
from comanip.ur5 import FLANGE_FRAME, NUM_JOINTS, ur5_urdf_path

from .surface import (
    CONTACT_DAMPRATIO,
    CONTACT_TIMECONST_STEPS,
    GEOM_SURFACE,
    TOOL_MIN_MASS,
    _quat,
    add_surface,
    surface_rotation,
)

#: The arm's joints, in the order of q (the URDF's and comanip.model's).
ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
BODY_SENSOR_I = "sensor_I"
BODY_HANDLE = "handle"
BODY_SENSOR_II = "sensor_II"
BODY_TOOL = "tool"
SITE_S1 = "S1"
SITE_S2 = "S2"
SITE_C1 = "C1"
SITE_GRIP = "grip"
SITE_TIP = "tip"
JOINT_SPRING = "spring"
GEOM_TIP = "tip"
SENSOR_NAMES = ("S1_force", "S1_torque", "S2_force", "S2_torque")

#: Radius of the tip sphere of the default tool, [m] (``ToolDescription.tip_radius``). Its
#: centre sits at L − r on the tool axis, so the sphere's foremost point is the tip {C2} of Eq. 3.
TIP_RADIUS = 0.0025
#: Smallest radius MuJoCo is given for the tip sphere, [m] (a "point" tip of radius 0).
MIN_TIP_RADIUS = 1e-4
#: Bandwidth of the joint servos, [Hz]: ω = 2π·50 rad/s, ω·dt = 0.31 at dt = 1 ms, well inside
#: the stability limit of the explicit position gain (≈ 2).
SERVO_BANDWIDTH_HZ = 50.0
#: Damping ratio of the joint servos, [-].
SERVO_DAMPING_RATIO = 1.0
#: Rotational inertia given to the tool on its slide, [kg·m²] per axis. comanip.model treats the
#: tool as a point mass; MuJoCo needs a positive inertia for a moving body, and 1e-9 kg·m² (a
#: 0.4 kg ball of 0.08 mm radius) changes no torque above 1e-8 N·m at the arm's accelerations.
TOOL_POINT_INERTIA = 1e-9
#: Collision bits: the tip collides with the surface and nothing else (no other geom exists).
TIP_CONTYPE, TIP_CONAFFINITY = 1, 0


@dataclass(frozen=True)
class World:
    """A compiled MuJoCo model of one scenario and the indices the sim reads it by.

    Attributes:
        model: The compiled model (gravity −STANDARD_GRAVITY on Z, implicitfast, physics_dt).
        tool: The true end structure it was built from (:func:`comanip.scenario.true_tool`
            of the nominal description and the rig), not what the services are told.
        surface: The surface it was built from.
        arm_qpos: qpos addresses of the six arm joints, in the order of q, shape (6,).
        arm_dof: qvel addresses of the six arm joints, shape (6,).
        spring_qpos: qpos address of the slide joint (s = −δx).
        spring_dof: qvel address of the slide joint.
        spring_ref: Spring rest position s_ref = −G / k_s, [m] (see the module docstring).
        spring_damping: Viscous damping of the slide, [N·s/m].
        qd_max: Joint speed limits from the URDF, [rad/s], shape (6,).
        kp: Position gains of the servos, [N·m/rad], shape (6,).
        kd: Velocity gains of the servos, [N·m·s/rad], shape (6,).
        body_handle, body_tool, body_sensor_I, body_sensor_II, body_flange: Body ids.
        site_S1, site_S2, site_C1, site_grip, site_tip: Site ids.
        geom_tip: Geom id of the tip sphere; geom_surface: of the surface, or −1 for none.
        R_world_surface: :func:`surface_rotation` of the surface, shape (3, 3).
        sensor_adr: sensordata addresses of S1 force, S1 torque, S2 force, S2 torque.
    """

    model: mujoco.MjModel
    tool: ToolDescription
    surface: Surface
    arm_qpos: npt.NDArray[np.intp]
    arm_dof: npt.NDArray[np.intp]
    spring_qpos: int
    spring_dof: int
    spring_ref: float
    spring_damping: float
    qd_max: FloatArray
    kp: FloatArray
    kd: FloatArray
    body_handle: int
    body_tool: int
    body_sensor_I: int
    body_sensor_II: int
    body_flange: int
    site_S1: int
    site_S2: int
    site_C1: int
    site_grip: int
    site_tip: int
    geom_tip: int
    geom_surface: int
    R_world_surface: FloatArray
    sensor_adr: tuple[int, int, int, int]

    @property
    def dt(self) -> float:
        """Physics time step, [s]."""
        return float(self.model.opt.timestep)


def _urdf_text() -> str:
    """The UR5 URDF with every visual and collision element dropped and fusestatic off."""
    path = ur5_urdf_path()
    try:
        text = path.read_text()
    except OSError as exc:
        raise ModelError(f"cannot read the UR5 URDF {path}: {exc}") from exc
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.DOTALL)
    text = re.sub(r"<collision>.*?</collision>", "", text, flags=re.DOTALL)
    text, count = re.subn(
        r"(<robot\b[^>]*>)",
        r'\1<mujoco><compiler fusestatic="false" discardvisual="true"/></mujoco>',
        text,
        count=1,
    )
    if count != 1:
        raise ModelError(f"no <robot> element in {path}")
    return text


def urdf_speed_limits(urdf_text: str) -> FloatArray:
    """Joint speed limits of the arm joints (``<limit velocity=...>``), [rad/s], shape (6,)."""
    root = ET.fromstring(urdf_text)
    limits = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if limit is not None and "velocity" in limit.attrib:
            limits[joint.attrib["name"]] = float(limit.attrib["velocity"])
    try:
        return np.array([limits[name] for name in ARM_JOINTS])
    except KeyError as exc:
        raise ModelError(f"the URDF has no velocity limit for joint {exc}") from None


def tip_radius(tool: ToolDescription) -> float:
    """The radius of the tip sphere the sim builds, [m]: the tool's, at least MIN_TIP_RADIUS."""
    return max(tool.tip_radius, MIN_TIP_RADIUS)


def _add_end_structure(spec: mujoco.MjSpec, tool: ToolDescription, scenario: Scenario) -> float:
    """Sensor bodies, handle, spring-mounted tool and sensors on tool0; returns the damping."""
    flange = spec.body(FLANGE_FRAME)
    if flange is None:
        raise ModelError(f"the URDF has no body {FLANGE_FRAME!r} (fusestatic must be off)")
    mount_I, mount_II = tool.handle_sensor_mount, tool.tool_sensor_mount
    sensor_I = flange.add_body(
        name=BODY_SENSOR_I, pos=mount_I.translation(), quat=_quat(mount_I.rotation())
    )
    sensor_I.add_site(name=SITE_S1)
    handle = sensor_I.add_body(
        name=BODY_HANDLE,
        pos=tool.handle_frame.translation(),
        quat=_quat(tool.handle_frame.rotation()),
    )
    # A point mass at the handle's centre of mass (given in {S1}), as in comanip.model.
    R_S1_C1 = tool.handle_frame.rotation()
    handle.explicitinertial = True
    handle.mass = tool.handle_mass
    handle.ipos = R_S1_C1.T @ (np.array(tool.handle_com) - tool.handle_frame.translation())
    handle.inertia = np.zeros(3)
    handle.add_site(name=SITE_C1)
    handle.add_site(name=SITE_GRIP, pos=np.array(scenario.operator.grip_offset))

    sensor_II = flange.add_body(
        name=BODY_SENSOR_II, pos=mount_II.translation(), quat=_quat(mount_II.rotation())
    )
    sensor_II.add_site(name=SITE_S2)
    moving = sensor_II.add_body(name=BODY_TOOL)
    moving.explicitinertial = True
    moving.mass = max(tool.tool_mass, TOOL_MIN_MASS)
    moving.ipos = np.array(tool.tool_com)
    moving.inertia = np.full(3, TOOL_POINT_INERTIA)
    k_s = tool.spring_stiffness
    ratio = scenario.rig.spring_damping_ratio
    damping = 2.0 * ratio * math.sqrt(k_s * max(tool.tool_mass, TOOL_MIN_MASS))
    spring = moving.add_joint(name=JOINT_SPRING, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    spring.stiffness = [k_s, 0.0, 0.0]
    spring.springref = -tool.weight_N / k_s
    spring.damping = [damping, 0.0, 0.0]
    spring.range = [-tool.spring_travel, 0.0]
    spring.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    friction = scenario.surface.friction
    moving.add_geom(
        name=GEOM_TIP,
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[tip_radius(tool), 0.0, 0.0],
        pos=[0.0, 0.0, tool.tool_length - tip_radius(tool)],
        contype=TIP_CONTYPE,
        conaffinity=TIP_CONAFFINITY,
        condim=3 if scenario.surface.mu_static > 0.0 else 1,
        friction=[friction, 0.0, 0.0],
        mass=0.0,
        solref=[CONTACT_TIMECONST_STEPS * scenario.physics_dt, CONTACT_DAMPRATIO],
    )
    moving.add_site(name=SITE_TIP, pos=[0.0, 0.0, tool.tool_length])
    for name in SENSOR_NAMES:
        site, kind = name.split("_")
        sensor_type = (
            mujoco.mjtSensor.mjSENS_FORCE if kind == "force" else mujoco.mjtSensor.mjSENS_TORQUE
        )
        spec.add_sensor(name=name, type=sensor_type, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=site)
    return damping


def _add_servos(spec: mujoco.MjSpec) -> None:
    """Position then velocity actuators on the arm joints; gains are set after compiling."""
    for joint in ARM_JOINTS:
        position = spec.add_actuator(name=f"{joint}_position", target=joint)
        position.trntype = mujoco.mjtTrn.mjTRN_JOINT
        position.set_to_position(kp=1.0)
    for joint in ARM_JOINTS:
        velocity = spec.add_actuator(name=f"{joint}_velocity", target=joint)
        velocity.trntype = mujoco.mjtTrn.mjTRN_JOINT
        velocity.set_to_velocity(kv=1.0)


def _servo_gains(
    model: mujoco.MjModel, q: FloatArray, arm_qpos: np.ndarray
) -> tuple[FloatArray, FloatArray]:
    """K_p = M_ii ω², K_d = 2 ζ M_ii ω from the joint-space inertia diagonal at q."""
    data = mujoco.MjData(model)
    data.qpos[arm_qpos] = q
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    omega = 2.0 * math.pi * SERVO_BANDWIDTH_HZ
    inertia = np.diag(M)[: len(arm_qpos)]
    return inertia * omega**2, 2.0 * SERVO_DAMPING_RATIO * inertia * omega


def build_world(scenario: Scenario, q_gains: FloatArray | None = None) -> World:
    """Build and compile the MuJoCo model of a scenario.

    Args:
        scenario: The run: its tool, surface, physics_dt and operator grip offset are used.
        q_gains: Joint angles at which the servo gains are computed from the inertia, [rad],
            shape (6,); default ``scenario.q0``.

    Returns:
        The compiled world.

    Raises:
        ModelError: If the URDF cannot be read or lacks the expected joints and bodies.
    """
    urdf_text = _urdf_text()
    spec = mujoco.MjSpec.from_string(urdf_text)
    spec.option.gravity = [0.0, 0.0, -STANDARD_GRAVITY]
    spec.option.timestep = scenario.physics_dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    # Gravity-compensate the arm links (the UR's own controller does), not the end structure.
    arm_bodies = [body for body in spec.bodies if body.name != "world"]
    for body in arm_bodies:
        body.gravcomp = 1.0
    tool = true_tool(scenario.tool, scenario.rig)
    damping = _add_end_structure(spec, tool, scenario)
    add_surface(spec, scenario.surface, tool, scenario.physics_dt)
    _add_servos(spec)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise ModelError(f"MuJoCo cannot compile the sim world: {exc}") from exc

    def ident(kind: mujoco.mjtObj, name: str) -> int:
        index = mujoco.mj_name2id(model, kind, name)
        if index < 0:
            raise ModelError(f"the sim world has no {kind.name} {name!r}")
        return int(index)

    joints = [ident(mujoco.mjtObj.mjOBJ_JOINT, name) for name in ARM_JOINTS]
    arm_qpos = np.array([model.jnt_qposadr[j] for j in joints], dtype=np.intp)
    arm_dof = np.array([model.jnt_dofadr[j] for j in joints], dtype=np.intp)
    spring_id = ident(mujoco.mjtObj.mjOBJ_JOINT, JOINT_SPRING)
    q_for_gains = np.array(scenario.q0 if q_gains is None else q_gains, dtype=np.float64)
    kp, kd = _servo_gains(model, q_for_gains, arm_qpos)
    for i in range(NUM_JOINTS):
        position, velocity = i, NUM_JOINTS + i
        model.actuator_gainprm[position, 0] = kp[i]
        model.actuator_biasprm[position, 1] = -kp[i]
        model.actuator_gainprm[velocity, 0] = kd[i]
        model.actuator_biasprm[velocity, 2] = -kd[i]
    sensor_adr = tuple(
        int(model.sensor_adr[ident(mujoco.mjtObj.mjOBJ_SENSOR, name)]) for name in SENSOR_NAMES
    )
    return World(
        model=model,
        tool=tool,
        surface=scenario.surface,
        arm_qpos=arm_qpos,
        arm_dof=arm_dof,
        spring_qpos=int(model.jnt_qposadr[spring_id]),
        spring_dof=int(model.jnt_dofadr[spring_id]),
        spring_ref=-tool.weight_N / tool.spring_stiffness,
        spring_damping=damping,
        qd_max=urdf_speed_limits(urdf_text),
        kp=kp,
        kd=kd,
        body_handle=ident(mujoco.mjtObj.mjOBJ_BODY, BODY_HANDLE),
        body_tool=ident(mujoco.mjtObj.mjOBJ_BODY, BODY_TOOL),
        body_sensor_I=ident(mujoco.mjtObj.mjOBJ_BODY, BODY_SENSOR_I),
        body_sensor_II=ident(mujoco.mjtObj.mjOBJ_BODY, BODY_SENSOR_II),
        body_flange=ident(mujoco.mjtObj.mjOBJ_BODY, FLANGE_FRAME),
        site_S1=ident(mujoco.mjtObj.mjOBJ_SITE, SITE_S1),
        site_S2=ident(mujoco.mjtObj.mjOBJ_SITE, SITE_S2),
        site_C1=ident(mujoco.mjtObj.mjOBJ_SITE, SITE_C1),
        site_grip=ident(mujoco.mjtObj.mjOBJ_SITE, SITE_GRIP),
        site_tip=ident(mujoco.mjtObj.mjOBJ_SITE, SITE_TIP),
        geom_tip=ident(mujoco.mjtObj.mjOBJ_GEOM, GEOM_TIP),
        geom_surface=(
            -1 if scenario.surface.type == "none" else ident(mujoco.mjtObj.mjOBJ_GEOM, GEOM_SURFACE)
        ),
        R_world_surface=surface_rotation(scenario.surface),
        sensor_adr=(sensor_adr[0], sensor_adr[1], sensor_adr[2], sensor_adr[3]),
    )

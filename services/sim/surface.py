"""The unknown surface in the sim's world: its pose, the distance of a point to it, its MuJoCo
geom and the contact's solref (the surface's own material, or MuJoCo's stiffest recommended).
The geometry of height fields, plates and bumps is :mod:`.shapes`'.
"""

from __future__ import annotations

import math
from typing import Protocol

import mujoco
import numpy as np
import pinocchio as pin

from comanip._typing import FloatArray
from comanip.scenario_surface import Surface
from comanip.tool import ToolDescription

from . import shapes


class SurfaceWorld(Protocol):
    """What the surface's run-time changes need of :class:`.world.World` (named here, not
    imported: the world builds its surface from this module)."""

    @property
    def model(self) -> mujoco.MjModel: ...

    @property
    def geom_surface(self) -> int: ...

    @property
    def site_tip(self) -> int: ...


#: Contact time constant of the tip, in physics steps: MuJoCo's recommended stiffest setting
#: (solref timeconst = 2 dt); with the 0.4 kg tool the contact is ≈ 8e4 N/m, 40× the spring
#: (0.12 mm of penetration at 10 N).
CONTACT_TIMECONST_STEPS = 2.0
#: Contact damping ratio (solref dampratio), [-].
CONTACT_DAMPRATIO = 1.0
#: Half-length of the surface cylinder along its axis, [m] (long enough to be infinite here).
CYLINDER_HALF_LENGTH = 2.0
#: Collision bits of the surface: it collides with the tip (the tip's are in :mod:`.world`).
SURFACE_CONTYPE, SURFACE_CONAFFINITY = 0, 1
#: Names of the surface's geoms and height field in the MuJoCo model.
GEOM_SURFACE = "surface"
GEOM_BUMP = "bump"
HFIELD_SURFACE = "surface"
#: Smallest mass of the tool on its slide, [kg]: MuJoCo cannot move a massless body, so a
#: ``tool_mass`` of 0 is simulated as 1 mg (a weight of 1e-5 N, far below any sensor's noise).
TOOL_MIN_MASS = 1e-6

_TILT_AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0])}


def _quat(R: FloatArray) -> FloatArray:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).ravel())
    return q


def _exp3(rotation_vector: FloatArray) -> FloatArray:
    """The rotation matrix of a rotation vector θ u (Pinocchio's ``exp3``), shape (3, 3)."""
    R: FloatArray = pin.exp3(rotation_vector)
    return R


def surface_rotation(surface: Surface) -> FloatArray:
    """R_world_surface: a plane's normal (or a cylinder's axis) is its Z column, shape (3, 3).

    A plane's normal is world +Z tilted by ``angle_deg`` about world ``tilt_axis``; a cylinder's
    axis is world ``tilt_axis``.
    """
    axis = _TILT_AXES[surface.tilt_axis]
    if surface.type in shapes.HFIELD_TYPES:
        return np.eye(3)  # a height field is built in world axes
    if surface.type == "cylinder":
        # Turn Z onto the cylinder axis: −90° about X maps Z to Y; +90° about Y maps Z to X.
        other = np.array([0.0, 0.0, 1.0])
        about = np.cross(other, axis)
        return _exp3(about / np.linalg.norm(about) * (math.pi / 2.0))
    return _exp3(axis * math.radians(surface.angle_deg))


def surface_distance(
    surface: Surface, point: FloatArray, R_world_surface: FloatArray | None = None
) -> tuple[FloatArray, float] | None:
    """Outward unit normal at the surface point nearest to ``point``, and the signed distance.

    Args:
        surface: The surface (its analytic shape; the MuJoCo geom is built from the same).
        point: A point in the world, [m], shape (3,).
        R_world_surface: :func:`surface_rotation` of the surface, if already known.

    Returns:
        (normal, distance): normal out of the surface (away from a cylinder's axis or a sphere's
        centre), world, shape (3,); distance [m], negative inside the body. None for ``none``.
        On a cylinder's axis or at a sphere's centre the normal is taken along world +Z.
    """
    if surface.type == "none":
        return None
    R = surface_rotation(surface) if R_world_surface is None else R_world_surface
    nearest = _primitive_distance(surface, point, R)
    for bump in surface.bumps:
        candidate = shapes.bump_distance(bump, point)
        if candidate[1] < nearest[1]:
            nearest = candidate
    return nearest


def _primitive_distance(
    surface: Surface, point: FloatArray, R: FloatArray
) -> tuple[FloatArray, float]:
    shaped = shapes.shape_distance(surface, point, R)
    if shaped is not None:
        return shaped
    v = point - np.array(surface.position)
    if surface.type == "plane":
        normal = R[:, 2]
        return normal.copy(), float(normal @ v)
    if surface.type == "cylinder":
        axis = R[:, 2]
        v = v - (v @ axis) * axis
    rho = math.sqrt(float(v @ v))
    normal = v / rho if rho > 0.0 else np.array([0.0, 0.0, 1.0])
    return normal, rho - surface.radius


def surface_solref(surface: Surface, tool: ToolDescription, physics_dt: float) -> list[float]:
    """MuJoCo ``solref`` of the contact: the surface's stiffness and damping, or the default.

    With ``surface.stiffness`` k (and ``damping`` c, default critically damped for the tool's
    mass on the contact, c = 2√(k m)) the direct form (−k, −c) is used; without it the stiffest
    recommended time-constant form (2 dt, 1).
    """
    if surface.stiffness is None:
        return [CONTACT_TIMECONST_STEPS * physics_dt, CONTACT_DAMPRATIO]
    mass = max(tool.tool_mass, TOOL_MIN_MASS)
    damping = (
        2.0 * math.sqrt(surface.stiffness * mass) if surface.damping is None else surface.damping
    )
    return [-surface.stiffness, -damping]


def add_surface(
    spec: mujoco.MjSpec, surface: Surface, tool: ToolDescription, physics_dt: float
) -> None:
    if surface.type == "none":
        return
    R = surface_rotation(surface)
    position = np.array(surface.position)
    extra: dict[str, object] = {}
    if surface.type in shapes.HFIELD_TYPES:
        heights, extent = shapes.height_grid(surface)
        low, high = float(heights.min()), float(heights.max())
        span = max(high - low, 1e-6)
        n = heights.shape[0]
        spec.add_hfield(
            name=HFIELD_SURFACE,
            size=[extent, extent, span, shapes.BASE_M],
            nrow=n,
            ncol=n,
            userdata=((heights - low) / span).ravel().tolist(),
        )
        geom_type, size = mujoco.mjtGeom.mjGEOM_HFIELD, [0.0, 0.0, 0.0]
        position = np.array([position[0], position[1], low])
        extra["hfieldname"] = HFIELD_SURFACE
    elif surface.type == "plane" and surface.extent is not None:
        half, position = shapes.plate_box(surface, R)
        geom_type, size = mujoco.mjtGeom.mjGEOM_BOX, half.tolist()
    else:
        primitives = {
            "plane": (mujoco.mjtGeom.mjGEOM_PLANE, [0.0, 0.0, 1.0]),
            "cylinder": (
                mujoco.mjtGeom.mjGEOM_CYLINDER,
                [surface.radius, CYLINDER_HALF_LENGTH, 0.0],
            ),
            "sphere": (mujoco.mjtGeom.mjGEOM_SPHERE, [surface.radius, 0.0, 0.0]),
        }
        geom_type, size = primitives[surface.type]
    material = {
        "contype": SURFACE_CONTYPE,
        "conaffinity": SURFACE_CONAFFINITY,
        "condim": 3 if surface.mu_static > 0.0 else 1,
        "friction": [surface.friction, 0.0, 0.0],
        # The surface's material sets the contact: its priority over the tip makes MuJoCo use
        # its solref and friction instead of mixing them with the tip's.
        "priority": 1,
    }
    spec.worldbody.add_geom(
        name=GEOM_SURFACE,
        type=geom_type,
        size=size,
        pos=position,
        quat=_quat(R),
        solref=surface_solref(surface, tool, physics_dt),
        **material,
        **extra,
    )
    mass = max(tool.tool_mass, TOOL_MIN_MASS)
    for i, bump in enumerate(surface.bumps):
        damping = 2.0 * math.sqrt(bump.stiffness * mass) if bump.damping is None else bump.damping
        spec.worldbody.add_geom(
            name=f"{GEOM_BUMP}{i}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[bump.radius, 0.0, 0.0],
            pos=np.array(bump.position),
            solref=[-bump.stiffness, -damping],
            **material,
        )


#: Tip speed below which the tip counts as stuck to the surface (static friction μ_s), [m/s].
STICK_SPEED_M_S = 1e-3
_SITE = mujoco.mjtObj.mjOBJ_SITE


def stick_slip(
    world: SurfaceWorld,
    data: mujoco.MjData,
    velocity: FloatArray,
    friction: FloatArray,
    mu: tuple[float, float],
) -> None:
    """Stick-slip: the surface grips with μ_s while the tip is (nearly) at rest on it and
    slides with μ_k once it moves faster than :data:`STICK_SPEED_M_S`.

    Args:
        world, data: The model and its state.
        velocity: A (6,) scratch array for the tip's velocity.
        friction: The model's ``geom_friction`` (a view, written).
        mu: (μ_s, μ_k).
    """
    gid = world.geom_surface
    if gid < 0:
        return
    mujoco.mj_objectVelocity(world.model, data, _SITE, world.site_tip, velocity, 0)
    _, _, _, vx, vy, vz = velocity.tolist()  # floats: a tick's call, numpy's overhead dominates
    speed = math.sqrt((vx * vx + vy * vy) + vz * vz)
    friction[gid, 0] = mu[0] if speed < STICK_SPEED_M_S else mu[1]


def remove(world: SurfaceWorld) -> None:
    """The surface stops colliding: it is gone for the tool (``surface.remove_at_s``)."""
    gid = world.geom_surface
    model = world.model
    if gid >= 0 and (model.geom_contype[gid] or model.geom_conaffinity[gid]):
        model.geom_contype[gid] = 0
        model.geom_conaffinity[gid] = 0

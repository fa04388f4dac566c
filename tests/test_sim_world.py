"""Tests of the sim's MuJoCo world against the controller's Pinocchio model.

Both are built from the same URDF and ToolDescription, so frames, masses and gravity must agree
to round-off: 1e-9 m / 1e-9 rad (float64 FK through six joints is ~1e-15 off; any modelling
error, a wrong mount, a π about some axis, a lever arm, is ≥ 1e-4).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from comanip.services.sim.surface import GEOM_SURFACE, surface_distance, surface_rotation
from comanip.services.sim.world import GEOM_TIP, TIP_RADIUS, build_world

from comanip.model import RobotModel
from comanip.scenario import Scenario
from comanip.scenario_surface import Surface
from comanip.tool import STANDARD_GRAVITY, Pose, ToolDescription

RNG_SEED = 2017
KINEMATICS_TOL = 1e-9
#: The tool's rotational inertia is TOOL_POINT_INERTIA = 1e-9 kg·m² per axis in MuJoCo and 0 in
#: Pinocchio; nothing else may differ.
INERTIA_TOL = 1e-8

_R_tool0_S1 = pin.rpy.rpyToMatrix(0.2, -0.1, 0.4) @ pin.rpy.rpyToMatrix(0.0, math.pi / 2, 0.0)
#: A tool unlike the default (tilted sensors, off-axis handle and centres of mass), so that a
#: composition or lever-arm error cannot hide behind identity rotations.
TILTED_TOOL = ToolDescription(
    tool_sensor_mount=Pose(xyz=(0.01, -0.02, 0.05), rpy=(0.2, -0.1, 0.4)),
    handle_sensor_mount=Pose(xyz=(0.07, 0.01, 0.02), rpy=tuple(pin.rpy.matrixToRpy(_R_tool0_S1))),
    handle_frame=Pose(xyz=(0.01, 0.0, 0.09), rpy=(0.0, 0.0, 0.3)),
    handle_com=(0.01, -0.02, 0.04),
    tool_com=(0.005, 0.01, 0.08),
    tool_length=0.18,
    spring_stiffness=1500.0,
    spring_travel=0.03,
)
TOOLS = [ToolDescription.default(), TILTED_TOOL]


def _data_at(world, q, delta_x=0.0):
    data = mujoco.MjData(world.model)
    data.qpos[world.arm_qpos] = q
    data.qpos[world.spring_qpos] = -delta_x
    mujoco.mj_kinematics(world.model, data)
    return data


def _site(data, site):
    T = np.eye(4)
    T[:3, :3] = data.site_xmat[site].reshape(3, 3)
    T[:3, 3] = data.site_xpos[site]
    return T


@pytest.mark.parametrize("tool", TOOLS, ids=["default", "tilted"])
def test_frames_match_pinocchio(tool):
    world = build_world(Scenario(tool=tool))
    robot = RobotModel.from_urdf(tool)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(10):
        q = rng.uniform(-math.pi, math.pi, 6)
        for delta_x in (0.0, 0.3 * tool.spring_travel, tool.spring_travel):
            data = _data_at(world, q, delta_x)
            kin = robot.forward(q, f_s=tool.spring_stiffness * delta_x)
            T_flange = np.eye(4)
            T_flange[:3, :3] = data.xmat[world.body_flange].reshape(3, 3)
            T_flange[:3, 3] = data.xpos[world.body_flange]
            pairs = [
                (T_flange, kin.T_world_tool0),
                (_site(data, world.site_S1), kin.T_world_S1),
                (_site(data, world.site_S2), kin.T_world_S2),
                (_site(data, world.site_C1), kin.T_world_C1),
            ]
            for mujoco_T, pinocchio_T in pairs:
                np.testing.assert_allclose(mujoco_T, pinocchio_T, atol=KINEMATICS_TOL, rtol=0)
            # The contact point {C2} of Eq. 3–4: the tip site, and the tip sphere's foremost point.
            np.testing.assert_allclose(
                data.site_xpos[world.site_tip], kin.y, atol=KINEMATICS_TOL, rtol=0
            )
            axis = kin.T_world_S2[:3, 2]
            foremost = data.geom_xpos[world.geom_tip] + TIP_RADIUS * axis
            np.testing.assert_allclose(foremost, kin.y, atol=KINEMATICS_TOL, rtol=0)


@pytest.mark.parametrize("tool", TOOLS, ids=["default", "tilted"])
def test_mass_matrix_gravity_and_mass_match_pinocchio(tool):
    world = build_world(Scenario(tool=tool))
    robot = RobotModel.from_urdf(tool)
    model = world.model
    np.testing.assert_array_equal(model.opt.gravity, [0.0, 0.0, -STANDARD_GRAVITY])
    np.testing.assert_array_equal(robot.model.gravity.linear, model.opt.gravity)
    # Pinocchio lumps every link, fixed ones and the end structure included, into the joint
    # inertias (the universe's holds base_link).
    total_pinocchio = sum(inertia.mass for inertia in robot.model.inertias)
    assert float(np.sum(model.body_mass)) == pytest.approx(total_pinocchio, abs=1e-12)
    rng = np.random.default_rng(RNG_SEED + 1)
    M = np.zeros((model.nv, model.nv))
    for _ in range(5):
        q = rng.uniform(-math.pi, math.pi, 6)
        data = _data_at(world, q)
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, M)
        arm = world.arm_dof
        M_pin = pin.crba(robot.model, robot.data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        np.testing.assert_allclose(M[np.ix_(arm, arm)], M_pin, atol=INERTIA_TOL, rtol=0)
        # qfrc_bias at rest is the gravity torque (gravcomp acts separately, as a passive force).
        g_pin = pin.computeGeneralizedGravity(robot.model, robot.data, q)
        np.testing.assert_allclose(data.qfrc_bias[arm], g_pin, atol=1e-9, rtol=0)


def test_spring_joint_is_the_tool_description():
    tool = ToolDescription.default()
    world = build_world(Scenario(tool=tool))
    model = world.model
    joint = model.jnt_dofadr.tolist().index(world.spring_dof)
    assert model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_SLIDE
    assert model.jnt_stiffness[joint] == tool.spring_stiffness
    # Rest at s_ref = −G/k_s: hanging straight down the spring carries the weight at δx = 0.
    assert model.qpos_spring[world.spring_qpos] == pytest.approx(-tool.weight_N / tool.k_s)
    critical = 2.0 * math.sqrt(tool.spring_stiffness * tool.tool_mass)
    assert model.dof_damping[world.spring_dof] == pytest.approx(critical)
    np.testing.assert_allclose(model.jnt_range[joint], [-tool.spring_travel, 0.0])
    assert model.jnt_limited[joint]
    assert model.body_mass[world.body_tool] == tool.tool_mass
    np.testing.assert_allclose(model.body_ipos[world.body_tool], tool.tool_com)
    assert model.body_mass[world.body_handle] == tool.handle_mass


def test_only_the_tip_collides():
    world = build_world(Scenario())
    model = world.model
    assert model.ngeom == 2, "the arm links must carry no geoms"
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(model.ngeom)}
    assert names == {GEOM_TIP, GEOM_SURFACE}
    tip, surface = world.geom_tip, world.geom_surface
    assert model.geom_contype[tip] & model.geom_conaffinity[surface]
    # Neither collides with itself's kind: a second tip or surface would not touch.
    assert not model.geom_contype[tip] & model.geom_conaffinity[tip]
    assert not model.geom_contype[surface] & model.geom_conaffinity[surface]
    assert build_world(Scenario(surface=Surface(type="none"))).model.ngeom == 1


def test_speed_limits_from_the_urdf():
    world = build_world(Scenario())
    robot = RobotModel.from_urdf(ToolDescription.default())
    np.testing.assert_array_equal(world.qd_max, robot.qd_max)
    assert np.all(world.kp > 0.0) and np.all(world.kd > 0.0)


@pytest.mark.parametrize("tilt_axis", ["x", "y"])
@pytest.mark.parametrize("angle_deg", [0.0, 20.0, -35.0])
def test_tilted_plane(tilt_axis, angle_deg):
    surface = Surface(type="plane", angle_deg=angle_deg, tilt_axis=tilt_axis)
    world = build_world(Scenario(surface=surface))
    data = mujoco.MjData(world.model)
    mujoco.mj_kinematics(world.model, data)
    normal = data.geom_xmat[world.geom_surface].reshape(3, 3)[:, 2]
    # The normal is +Z tilted by the angle about the axis: its angle to +Z is |angle|, and it
    # stays perpendicular to the tilt axis.
    assert math.degrees(math.acos(normal[2])) == pytest.approx(abs(angle_deg), abs=1e-9)
    axis = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0])}[tilt_axis]
    assert normal @ axis == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(data.geom_xpos[world.geom_surface], surface.position)
    point = np.array(surface.position) + 0.03 * normal + np.cross(axis, normal) * 0.2
    nearest = surface_distance(surface, point)
    assert nearest is not None
    np.testing.assert_allclose(nearest[0], normal, atol=1e-12)
    assert nearest[1] == pytest.approx(0.03, abs=1e-12)


def test_cylinder_and_sphere_distances():
    for tilt_axis, axis in (("x", [1.0, 0.0, 0.0]), ("y", [0.0, 1.0, 0.0])):
        cylinder = Surface(
            type="cylinder", position=(0.4, 0.1, 0.0), radius=0.2, tilt_axis=tilt_axis
        )
        np.testing.assert_allclose(surface_rotation(cylinder)[:, 2], axis, atol=1e-15)
        # A point 0.05 outside the cylinder, somewhere along its axis.
        radial = np.cross(axis, [0.0, 0.0, 1.0]) * math.sin(0.7) + np.array([0, 0, 1]) * math.cos(
            0.7
        )
        point = np.array(cylinder.position) + 0.3 * np.array(axis) + 0.25 * radial
        normal, distance = surface_distance(cylinder, point)
        np.testing.assert_allclose(normal, radial, atol=1e-12)
        assert distance == pytest.approx(0.05, abs=1e-12)
    sphere = Surface(type="sphere", position=(0.5, 0.0, 0.1), radius=0.1)
    direction = np.array([1.0, -2.0, 2.0]) / 3.0
    normal, distance = surface_distance(sphere, np.array(sphere.position) + 0.04 * direction)
    np.testing.assert_allclose(normal, direction, atol=1e-12)
    assert distance == pytest.approx(-0.06, abs=1e-12)
    assert surface_distance(Surface(type="none"), np.zeros(3)) is None


def test_surface_geoms_have_the_scenario_shape():
    cylinder = Surface(type="cylinder", radius=0.25, tilt_axis="x", friction=0.3)
    world = build_world(Scenario(surface=cylinder))
    model = world.model
    assert model.geom_type[world.geom_surface] == mujoco.mjtGeom.mjGEOM_CYLINDER
    assert model.geom_size[world.geom_surface][0] == 0.25
    assert model.geom_friction[world.geom_surface][0] == 0.3
    assert model.geom_friction[world.geom_tip][0] == 0.3
    frictionless = build_world(Scenario(surface=Surface(friction=0.0))).model
    assert frictionless.geom_condim[1] == 1 and frictionless.geom_condim[0] == 1

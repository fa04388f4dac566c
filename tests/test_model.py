"""Tests of the UR5 + end-structure model: FK, Jacobians and Eq. (2)–(6).

Finite differences: central differences with step h = 1e-6 have truncation error ~h²·|f'''| ≈ 1e-12
(link lengths < 1 m) and round-off ~ε·|f|/h ≈ 1e-10, so a tolerance of 1e-8 on m/rad and m/s
leaves two orders of margin and still catches any sign or lever-arm error (those are ≥ 1e-3).
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import sys

import numpy as np
import pinocchio as pin
import pytest

from comanip.errors import ModelError, ParameterError, ShapeError
from comanip.model import RobotModel
from comanip.spring import (
    T_S2_C2,
    contact_lever,
    spring_compliance,
    spring_deflection,
    spring_deflection_rate,
    velocity_transform,
)
from comanip.tool import STANDARD_GRAVITY, Pose, ToolDescription
from comanip.ur5 import (
    FRAME_C2_UNLOADED,
    Q_ELBOW_SINGULAR,
    Q_HOME,
    Q_SHOULDER_SINGULAR,
    Q_WRIST_SINGULAR,
    UR5_DH_A,
    UR5_DH_ALPHA,
    UR5_DH_D,
    ur5_urdf_path,
)

RNG_SEED = 449
FD_STEP = 1e-6
FD_TOL = 1e-8
#: Singular values below this count as zero (the exact ones are ≤ 1e-11, limited by the URDF's
#: π/2 written to 12 digits).
SINGULAR_TOL = 1e-6
#: Q_HOME's smallest singular value is 0.217 (m/s or rad/s per rad/s); requiring half of it
#: keeps the test about "far from singular" rather than about the third digit.
HOME_SIGMA_MIN = 0.1

#: A tool description unlike the default (tilted sensor II, off-axis handle), so lever-arm and
#: composition errors cannot hide behind identity rotations.
_TILT_RPY = (0.2, -0.1, 0.4)
_R_tool0_S1 = pin.rpy.rpyToMatrix(*_TILT_RPY) @ pin.rpy.rpyToMatrix(0.0, math.pi / 2, 0.0)
TILTED_TOOL = ToolDescription(
    tool_sensor_mount=Pose(xyz=(0.01, -0.02, 0.05), rpy=_TILT_RPY),
    handle_sensor_mount=Pose(xyz=(0.07, 0.01, 0.02), rpy=tuple(pin.rpy.matrixToRpy(_R_tool0_S1))),
    handle_frame=Pose(xyz=(0.01, 0.0, 0.09), rpy=(0.0, 0.0, 0.3)),
    tool_length=0.18,
    spring_stiffness=1500.0,
    spring_travel=0.03,
)


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(TILTED_TOOL)


def random_configurations(count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(RNG_SEED)
    return [rng.uniform(-math.pi, math.pi, 6) for _ in range(count)]


def dh_forward(q: np.ndarray) -> np.ndarray:
    """UR5 flange in the DH base frame, standard DH: Π Rz(θ) Tz(d) Tx(a) Rx(α)."""
    T = np.eye(4)
    for theta, d, a, alpha in zip(q, UR5_DH_D, UR5_DH_A, UR5_DH_ALPHA, strict=True):
        ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
        T = T @ np.array(
            [
                [ct, -st * ca, st * sa, a * ct],
                [st, ct * ca, -ct * sa, a * st],
                [0, sa, ca, d],
                [0, 0, 0, 1],
            ]
        )
    return T


def rotation_z(angle: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, :2] = [[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]]
    return T


def twist_by_central_difference(T_plus: np.ndarray, T_minus: np.ndarray, h: float) -> np.ndarray:
    """[v; ω] in world axes of a frame from its placements at t ± h."""
    v = (T_plus[:3, 3] - T_minus[:3, 3]) / (2 * h)
    w = pin.log3(T_plus[:3, :3] @ T_minus[:3, :3].T) / (2 * h)
    return np.concatenate([v, w])


# --- the URDF -------------------------------------------------------------------------------


def test_urdf_is_found() -> None:
    path = ur5_urdf_path()
    assert path.is_file()
    assert path.name == "ur5_robot.urdf"
    assert "example-robot-data" in path.parts


def test_missing_urdf_raises_model_error(
    monkeypatch: pytest.MonkeyPatch, tmp_path: pathlib.Path
) -> None:
    monkeypatch.setattr(sys, "path", [str(tmp_path)])
    monkeypatch.setattr(
        "sysconfig.get_paths", lambda: {"purelib": str(tmp_path), "platlib": str(tmp_path)}
    )
    with pytest.raises(ModelError, match="example-robot-data"):
        ur5_urdf_path()


def test_bad_explicit_urdf_raises_model_error(tmp_path: pathlib.Path) -> None:
    with pytest.raises(ModelError, match="not found"):
        RobotModel.from_urdf(ToolDescription(), tmp_path / "missing.urdf")
    garbage = tmp_path / "garbage.urdf"
    garbage.write_text("<robot name='x'><link name=")
    with pytest.raises(ModelError):
        RobotModel.from_urdf(ToolDescription(), garbage)


def test_wrong_arm_raises_model_error() -> None:
    with pytest.raises(ModelError, match="6-joint"):
        RobotModel(pin.Model(), ToolDescription())
    manipulator = pin.buildSampleModelManipulator()  # 6 joints, but not the UR's names
    assert manipulator.nq == 6
    with pytest.raises(ModelError, match="wrist_3_joint"):
        RobotModel(manipulator, ToolDescription())


def test_joint_limits_come_from_the_urdf(robot: RobotModel) -> None:
    two_pi = 6.28318530718  # as written in ur5_robot.urdf
    np.testing.assert_allclose(robot.q_max, [two_pi, two_pi, math.pi, two_pi, two_pi, two_pi])
    np.testing.assert_allclose(robot.q_min, -robot.q_max)
    np.testing.assert_allclose(robot.qd_max, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
    np.testing.assert_allclose(robot.tau_max, [150, 150, 150, 28, 28, 28])
    with pytest.raises(ValueError, match="read-only"):
        robot.qd_max[0] = 10.0


# --- forward kinematics (Eq. 1–4) -----------------------------------------------------------


def test_tool0_at_zero_matches_ur5_dh_closed_form(robot: RobotModel) -> None:
    # DH at q = 0, flange in the DH base: p = (a2 + a3, −(d4 + d6), d1 − d5), and the URDF world
    # (base_link) is the DH base turned by π about Z, which flips x and y.
    d1, _, _, d4, d5, d6 = UR5_DH_D
    a2, a3 = UR5_DH_A[1], UR5_DH_A[2]
    p_world_tool0 = robot.forward(np.zeros(6)).T_world_tool0[:3, 3]
    np.testing.assert_allclose(p_world_tool0, [-(a2 + a3), d4 + d6, d1 - d5], atol=1e-9)
    np.testing.assert_allclose(p_world_tool0, [0.81725, 0.19145, -0.005491], atol=1e-9)


def test_tool0_matches_dh_at_random_configurations(robot: RobotModel) -> None:
    # The whole placement, rotation included: tool0 is the DH flange frame, world = R_z(π) base.
    for q in [np.zeros(6), *random_configurations(10)]:
        np.testing.assert_allclose(
            robot.forward(q).T_world_tool0, rotation_z(math.pi) @ dh_forward(q), atol=1e-9
        )


def test_home_points_the_tool_down() -> None:
    kin = RobotModel.from_urdf(ToolDescription()).forward(Q_HOME)
    np.testing.assert_allclose(kin.T_world_S2[:3, 2], [0.0, 0.0, -1.0], atol=1e-9)
    assert kin.T_world_C2[2, 3] < kin.T_world_S2[2, 3]


def test_sensor_frames_are_flange_times_mount(robot: RobotModel) -> None:
    tool = robot.tool
    for q in random_configurations(5):
        kin = robot.forward(q)
        np.testing.assert_allclose(kin.T_world_S1, kin.T_world_tool0 @ tool.T_tool0_S1, atol=1e-12)
        np.testing.assert_allclose(kin.T_world_S2, kin.T_world_tool0 @ tool.T_tool0_S2, atol=1e-12)
        np.testing.assert_allclose(kin.T_world_C1, kin.T_world_S1 @ tool.T_S1_C1, atol=1e-12)
        # The sensors stay perpendicular however the arm moves.
        assert abs(kin.T_world_S1[:3, 2] @ kin.T_world_S2[:3, 2]) < 1e-12


@pytest.mark.parametrize("f_s", [0.0, -12.0, 12.0, -30.0, -1e4])
def test_contact_point_lies_on_sensor_axis_at_L_minus_delta_x(
    robot: RobotModel, f_s: float
) -> None:
    tool = robot.tool
    expected_delta_x = min(abs(f_s) / tool.k_s, tool.spring_travel)
    for q in random_configurations(3):
        kin = robot.forward(q, f_s)
        assert kin.delta_x == pytest.approx(expected_delta_x, rel=1e-15)
        R_world_S2 = kin.T_world_S2[:3, :3]
        p_S2_C2 = R_world_S2.T @ (kin.T_world_C2[:3, 3] - kin.T_world_S2[:3, 3])
        np.testing.assert_allclose(p_S2_C2, [0.0, 0.0, tool.L - expected_delta_x], atol=1e-12)
        np.testing.assert_allclose(kin.T_world_C2[:3, :3], R_world_S2, atol=1e-15)
        np.testing.assert_array_equal(kin.y, kin.T_world_C2[:3, 3])


def test_unloaded_tip_frame_matches_forward(robot: RobotModel) -> None:
    for q in random_configurations(3):
        np.testing.assert_allclose(
            robot.frame_placement(q, FRAME_C2_UNLOADED), robot.forward(q).T_world_C2, atol=1e-12
        )


def test_kinematics_result_is_immutable(robot: RobotModel) -> None:
    kin = robot.forward(Q_HOME)
    with pytest.raises(dataclasses.FrozenInstanceError):
        kin.delta_x = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        kin.T_world_C2[0, 3] = 1.0
    # The result does not alias the reused pin.Data: a later call leaves it unchanged.
    before = kin.T_world_S2.copy()
    robot.forward(Q_WRIST_SINGULAR + 0.3)
    np.testing.assert_array_equal(kin.T_world_S2, before)


# --- Eq. 2, 3, 5, 6 as pure functions -------------------------------------------------------


def test_spring_deflection_eq2() -> None:
    tool = ToolDescription(spring_stiffness=2500.0, spring_travel=0.01)
    assert spring_deflection(0.0, tool) == 0.0
    assert spring_deflection(10.0, tool) == pytest.approx(0.004)
    assert spring_deflection(-10.0, tool) == spring_deflection(10.0, tool)
    assert spring_deflection(25.0, tool) == pytest.approx(0.01)  # exactly at the stop
    assert spring_deflection(-400.0, tool) == 0.01  # clipped
    with pytest.raises(ParameterError):
        spring_deflection(math.nan, tool)


def test_the_contact_lever_is_eq3s_and_the_balls_centre_is_r_short_of_it() -> None:
    """L − δx (Eq. 3) and L − r − δx, δx clipped at the travel as Eq. 2's."""
    tool = ToolDescription(
        tool_length=0.15, tip_radius=0.0025, spring_stiffness=2500.0, spring_travel=0.01
    )
    assert contact_lever(-10.0, tool) == pytest.approx(0.15 - 0.004, rel=1e-12)
    assert contact_lever(10.0, tool, to_centre=True) == pytest.approx(0.15 - 0.0025 - 0.004)
    assert contact_lever(-400.0, tool) == pytest.approx(0.14)


def test_spring_deflection_rate_is_the_time_derivative() -> None:
    tool = ToolDescription(spring_stiffness=2500.0, spring_travel=0.01)
    h = 1e-6
    # Smooth force histories that stay inside the open intervals where δx is smooth.
    # Smooth force histories f(t) = mean + amplitude sin(ω t), kept inside the open intervals
    # where δx is smooth (no zero crossing, below the 25 N stop).
    for mean, amplitude, omega in [(-10.0, 4.0, 3.0), (8.0, 5.0, 2.0)]:
        for t in np.linspace(0.0, 2.0, 7):
            f_minus, f_now, f_plus = (
                mean + amplitude * math.sin(omega * time) for time in (t - h, t, t + h)
            )
            numeric = (spring_deflection(f_plus, tool) - spring_deflection(f_minus, tool)) / (2 * h)
            force_rate = amplitude * omega * math.cos(omega * t)
            analytic = spring_deflection_rate(f_now, force_rate, tool)
            assert analytic == pytest.approx(numeric, abs=1e-9)


def test_spring_deflection_rate_at_the_kinks() -> None:
    tool = ToolDescription(spring_stiffness=2000.0, spring_travel=0.02)
    # From zero the spring compresses whichever way the force grows (one-sided derivative).
    assert spring_deflection_rate(0.0, 100.0, tool) == pytest.approx(0.05)
    assert spring_deflection_rate(0.0, -100.0, tool) == pytest.approx(0.05)
    # On the stop (40 N) the spring cannot compress further but can relax.
    assert spring_deflection_rate(-40.0, -100.0, tool) == 0.0
    assert spring_deflection_rate(-40.0, 100.0, tool) == pytest.approx(-0.05)
    assert spring_deflection_rate(-60.0, 100.0, tool) == 0.0


def test_T_S2_C2_eq3() -> None:
    T = T_S2_C2(0.004, 0.15)
    expected = np.eye(4)
    expected[2, 3] = 0.146
    np.testing.assert_allclose(T, expected, atol=1e-15)
    for bad_delta_x, bad_L in [(-1e-3, 0.15), (0.2, 0.15), (0.0, 0.0), (math.nan, 0.15)]:
        with pytest.raises(ParameterError):
            T_S2_C2(bad_delta_x, bad_L)


def test_velocity_transform_rotates_both_halves() -> None:
    R = pin.rpy.rpyToMatrix(0.3, -1.2, 2.0)
    T_v = velocity_transform(R)
    twist_S2 = np.array([1.0, 2.0, 3.0, -0.5, 0.25, 0.125])
    np.testing.assert_allclose(T_v @ twist_S2, np.concatenate([R @ twist_S2[:3], R @ twist_S2[3:]]))
    np.testing.assert_allclose(T_v.T @ T_v, np.eye(6), atol=1e-15)
    np.testing.assert_array_equal(T_v[:3, 3:], 0.0)
    with pytest.raises(ShapeError):
        velocity_transform(np.eye(4))


def test_spring_compliance_eq6() -> None:
    np.testing.assert_array_equal(spring_compliance(2000.0), np.diag([0, 0, 5e-4, 0, 0, 0]))
    with pytest.raises(ParameterError):
        spring_compliance(0.0)


# --- Jacobians ------------------------------------------------------------------------------


@pytest.mark.parametrize("delta_x", [0.0, 0.01, 0.03])
def test_contact_jacobian_matches_finite_differences(robot: RobotModel, delta_x: float) -> None:
    f_s = -delta_x * robot.tool.k_s  # compression; the deflection equals delta_x exactly
    for q in random_configurations(5):
        J = robot.contact_jacobian(q, delta_x)
        J_numeric = np.empty((6, 6))
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = FD_STEP
            J_numeric[:, i] = twist_by_central_difference(
                robot.forward(q + dq, f_s).T_world_C2,
                robot.forward(q - dq, f_s).T_world_C2,
                FD_STEP,
            )
        np.testing.assert_allclose(J, J_numeric, atol=FD_TOL)


@pytest.mark.parametrize("frame_name", ["tool0", "S1", "S2", "C1", "C2_unloaded"])
def test_frame_jacobian_matches_finite_differences(robot: RobotModel, frame_name: str) -> None:
    for q in random_configurations(3):
        J = robot.frame_jacobian(q, frame_name)
        J_numeric = np.empty((6, 6))
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = FD_STEP
            J_numeric[:, i] = twist_by_central_difference(
                robot.frame_placement(q + dq, frame_name),
                robot.frame_placement(q - dq, frame_name),
                FD_STEP,
            )
        np.testing.assert_allclose(J, J_numeric, atol=FD_TOL)


def test_contact_jacobian_unloaded_equals_tip_frame_jacobian(robot: RobotModel) -> None:
    for q in random_configurations(3):
        np.testing.assert_allclose(
            robot.contact_jacobian(q, 0.0), robot.frame_jacobian(q, FRAME_C2_UNLOADED), atol=1e-12
        )


def test_ur5_jacobian_determinant_closed_form(robot: RobotModel) -> None:
    # det J = s3 s5 a2 a3 (a2 c2 + a3 c23 + d5 s234), for any point rigidly fixed to the flange.
    a2, a3, d5 = UR5_DH_A[1], UR5_DH_A[2], UR5_DH_D[4]
    for q in random_configurations(8):
        _, q2, q3, q4, q5, _ = q
        expected = (
            math.sin(q3)
            * math.sin(q5)
            * a2
            * a3
            * (a2 * math.cos(q2) + a3 * math.cos(q2 + q3) + d5 * math.sin(q2 + q3 + q4))
        )
        assert np.linalg.det(robot.contact_jacobian(q, 0.02)) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(
    "q_singular",
    [Q_WRIST_SINGULAR, Q_ELBOW_SINGULAR, Q_SHOULDER_SINGULAR],
    ids=["wrist", "elbow", "shoulder"],
)
def test_singular_configurations_lose_exactly_one_direction(
    robot: RobotModel, q_singular: np.ndarray
) -> None:
    sigma = np.linalg.svd(robot.contact_jacobian(q_singular), compute_uv=False)
    assert sigma[-1] < SINGULAR_TOL
    assert sigma[-2] > 1e-2  # one singularity at a time, not a coincidence of two


def test_home_is_well_conditioned(robot: RobotModel) -> None:
    for tool in (robot.tool, ToolDescription()):
        sigma = np.linalg.svd(RobotModel.from_urdf(tool).contact_jacobian(Q_HOME), compute_uv=False)
        assert sigma[-1] > HOME_SIGMA_MIN


def test_shoulder_singularity_geometry(robot: RobotModel) -> None:
    # The wrist point (origin of the wrist 3 joint, where the axes of joints 5 and 6 meet) lies in
    # the plane through the axis of joint 1 (world Z) parallel to the axis of joint 2.
    model, data = robot.model, robot.data
    shoulder_lift = model.getJointId("shoulder_lift_joint")
    wrist_3 = model.getJointId("wrist_3_joint")

    def distance_to_plane(q: np.ndarray) -> float:
        pin.forwardKinematics(model, data, q)
        axis_2 = data.oMi[shoulder_lift].rotation @ np.array([0.0, 1.0, 0.0])
        normal = np.cross([0.0, 0.0, 1.0], axis_2)
        return float(normal @ data.oMi[wrist_3].translation / np.linalg.norm(normal))

    assert abs(distance_to_plane(Q_SHOULDER_SINGULAR)) < 1e-9
    assert abs(distance_to_plane(Q_HOME)) > 0.1


# --- Eq. 5: contact velocity along a trajectory ---------------------------------------------


@pytest.mark.parametrize("force_sign", [-1.0, 1.0])
def test_contact_velocity_is_the_derivative_of_forward(
    robot: RobotModel, force_sign: float
) -> None:
    rng = np.random.default_rng(RNG_SEED)
    q0 = rng.uniform(-math.pi, math.pi, 6)
    amplitude = rng.uniform(0.2, 0.6, 6)
    omega = rng.uniform(0.5, 2.0, 6)

    def q_of(t: float) -> np.ndarray:
        return q0 + amplitude * np.sin(omega * t)

    def qd_of(t: float) -> np.ndarray:
        return amplitude * omega * np.cos(omega * t)

    # 10–30 N on a 1500 N/m spring: δx within 6.7–20 mm, inside the 30 mm travel.
    def f_of(t: float) -> float:
        return force_sign * (20.0 + 10.0 * math.sin(4.0 * t))

    def f_dot_of(t: float) -> float:
        return force_sign * 40.0 * math.cos(4.0 * t)

    for t in np.linspace(0.0, 3.0, 8):
        numeric = twist_by_central_difference(
            robot.forward(q_of(t + FD_STEP), f_of(t + FD_STEP)).T_world_C2,
            robot.forward(q_of(t - FD_STEP), f_of(t - FD_STEP)).T_world_C2,
            FD_STEP,
        )
        ydot = robot.contact_velocity(q_of(t), qd_of(t), f_of(t), f_dot_of(t))
        np.testing.assert_allclose(ydot, numeric, atol=FD_TOL)
        # The spring term is present and is the only difference from J q̇.
        delta_x = robot.forward(q_of(t), f_of(t)).delta_x
        spring_part = ydot - robot.contact_jacobian(q_of(t), delta_x) @ qd_of(t)
        R_world_S2 = robot.forward(q_of(t)).T_world_S2[:3, :3]
        expected_tip_speed = -abs(f_dot_of(t)) * np.sign(f_of(t) * f_dot_of(t)) / robot.tool.k_s
        np.testing.assert_allclose(
            spring_part[:3], R_world_S2[:, 2] * expected_tip_speed, atol=1e-12
        )
        np.testing.assert_allclose(spring_part[3:], 0.0, atol=1e-12)


def test_contact_velocity_on_the_stop_is_rigid(robot: RobotModel) -> None:
    q, qd = Q_HOME, np.full(6, 0.1)
    beyond_stop = -2.0 * robot.tool.max_spring_force
    np.testing.assert_allclose(
        robot.contact_velocity(q, qd, beyond_stop, -500.0),
        robot.contact_jacobian(q, robot.tool.spring_travel) @ qd,
        atol=1e-15,
    )


# --- inertia --------------------------------------------------------------------------------


def test_end_structure_mass_is_added_at_its_centres_of_mass() -> None:
    tool = ToolDescription()
    with_tool = RobotModel.from_urdf(tool)
    bare = RobotModel.from_urdf(tool, add_tool_inertia=False)
    mass_gain = pin.computeTotalMass(with_tool.model) - pin.computeTotalMass(bare.model)
    assert mass_gain == pytest.approx(tool.handle_mass + tool.tool_mass, rel=1e-12)
    # Gravity torques of the added point masses: Δg(q) = Σ m g J_z(com)ᵀ, J_z the world-Z row of
    # the linear Jacobian at each centre of mass.
    g = float(np.linalg.norm(with_tool.model.gravity.linear))
    assert g == pytest.approx(STANDARD_GRAVITY)
    for q in random_configurations(3):
        tau_gain = pin.computeGeneralizedGravity(
            with_tool.model, with_tool.data, q
        ) - pin.computeGeneralizedGravity(bare.model, bare.data, q)
        expected = np.zeros(6)
        for frame_name, mass, com in (
            ("S1", tool.handle_mass, tool.handle_com),
            ("S2", tool.tool_mass, tool.tool_com),
        ):
            J = bare.frame_jacobian(q, frame_name)
            r_world = bare.frame_placement(q, frame_name)[:3, :3] @ np.array(com)
            J_com_linear = J[:3] - pin.skew(r_world) @ J[3:]
            expected += mass * g * J_com_linear[2]
        np.testing.assert_allclose(tau_gain, expected, atol=1e-12)


# --- bad inputs -----------------------------------------------------------------------------


def test_bad_shapes_raise_shape_error(robot: RobotModel) -> None:
    with pytest.raises(ShapeError):
        robot.forward(np.zeros(5))
    with pytest.raises(ShapeError):
        robot.contact_jacobian(np.zeros((6, 1)))
    with pytest.raises(ShapeError):
        robot.frame_jacobian([0.0] * 7, "S2")
    with pytest.raises(ShapeError):
        robot.contact_velocity(Q_HOME, np.zeros(3), 0.0, 0.0)
    with pytest.raises(ShapeError):
        robot.forward(np.array([0, 0, 0, 0, 0, math.nan]))


def test_bad_parameters_raise(robot: RobotModel) -> None:
    with pytest.raises(ParameterError):
        robot.contact_jacobian(Q_HOME, -1e-3)
    with pytest.raises(ParameterError):
        robot.contact_jacobian(Q_HOME, robot.tool.spring_travel * 1.01)
    with pytest.raises(ModelError, match="unknown frame"):
        robot.frame_jacobian(Q_HOME, "wrist_3_link")
    with pytest.raises(ParameterError):
        robot.contact_velocity(Q_HOME, np.zeros(6), 0.0, math.inf)

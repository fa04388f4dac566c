"""One tick of the hybrid law (Eq. 28–34 + DLS) on the UR5: closed forms at its home pose, and
the compiled law against the paper's matrices."""

from __future__ import annotations

import numpy as np
import pytest

from comanip import hybrid
from comanip.compliance import robot_compliance, system_compliance
from comanip.control_law import ControlInputs, ControlLawParams, joint_command
from comanip.force_control import ForceGains
from comanip.guiding import GuidingParams
from comanip.model import RobotModel
from comanip.tool import ToolDescription
from comanip.ur5 import Q_HOME

PARAMS = ControlLawParams(
    K_q=(100.0,) * 6,
    force_gains=ForceGains(K_p=(0.5,) * 6, K_d=(0.0,) * 6),
    guiding=GuidingParams(K_h=(0.01, 0.01, 0.01, 0.2, 0.2, 0.2)),
    setpoint=6.0,
    approach_speed=0.01,
    K_t=0.0,  # the law of the paper; the admittance has its own test below
    qd_max=10.0,
    qdd_max=1e6,
)
UP = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


def inputs(robot: RobotModel, **overrides: object) -> ControlInputs:
    base = dict(
        J=robot.contact_jacobian(Q_HOME),
        z_tool=robot.forward(Q_HOME).T_world_S2[:3, 2],
        f_tool=np.zeros(3),
        fdot_tool=np.zeros(3),
        normal=None,
        f_handle=np.zeros(6),
        W=np.ones(6),
        ydot_r=np.zeros(6),
        qd_previous=np.zeros(6),
        dt=0.008,
    )
    base.update(overrides)
    return ControlInputs(**base)  # type: ignore[arg-type]


def test_free_space_approach_moves_along_the_tool_axis(robot: RobotModel) -> None:
    inp = inputs(robot)
    out = joint_command(inp, PARAMS)
    np.testing.assert_allclose(inp.J @ out.qd, [0, 0, -0.01, 0, 0, 0], atol=1e-12)


def test_guiding_across_the_normal_and_force_along_it(robot: RobotModel) -> None:
    # In contact with 4 N (below the 6 N setpoint) and a person pushing 12 N along x and 5 N
    # into the surface: the person's normal push is projected out; the force law presses.
    inp = inputs(robot, f_tool=4.0 * UP, normal=UP, f_handle=np.array([12.0, 0, -5.0, 0, 0, 0]))
    out = joint_command(inp, PARAMS)
    c_zz = float((inp.J @ inp.J.T)[2, 2] / 100.0)
    # The deadband shrinks |f_h| = 13 N to 11 N along its direction, P_p keeps its x part;
    # the force law presses at K_p c_zz (f_d − f) into the surface.
    expected_v = [0.01 * 11.0 * 12.0 / 13.0, 0.0, -0.5 * c_zz * 2.0]
    np.testing.assert_allclose(out.ydot[:3], expected_v, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(inp.J @ out.qd, out.ydot, atol=1e-12)


def test_weight_zero_follows_the_reference_not_the_person(robot: RobotModel) -> None:
    ydot_r = np.array([-0.02, 0.0, 0.0, 0.0, 0.0, 0.1])
    inp = inputs(
        robot,
        W=np.zeros(6),
        ydot_r=ydot_r,
        f_handle=np.array([30.0, 0, 0, 0, 0, 1.0]),
        normal=UP,
        f_tool=6.0 * UP,
    )
    out = joint_command(inp, PARAMS)
    np.testing.assert_allclose(out.ydot, ydot_r, atol=1e-15)


def test_normal_speed_is_capped_in_contact(robot: RobotModel) -> None:
    inp = inputs(robot, f_tool=200.0 * UP, normal=UP)  # far above the setpoint: back off fast
    out = joint_command(inp, PARAMS)
    assert out.ydot[2] == pytest.approx(PARAMS.max_normal_speed)


def test_tangential_admittance_yields_to_a_stuck_friction_force(robot: RobotModel) -> None:
    params = ControlLawParams(**{**PARAMS.__dict__, "K_t": 1e-3})
    friction = np.array([0.4, -0.3, 0.0])
    inp = inputs(robot, f_tool=6.0 * UP + friction, normal=UP)
    with_kt = joint_command(inp, params).ydot
    without = joint_command(inp, PARAMS).ydot
    # The tip moves along the tangential force, K_t |f_t| = 0.5 mm/s, and nothing else changes.
    np.testing.assert_allclose(with_kt[:3] - without[:3], 1e-3 * friction, atol=1e-15)
    np.testing.assert_allclose(with_kt[3:], without[3:], atol=1e-15)


def _paper_law(inp: ControlInputs, params: ControlLawParams) -> tuple[np.ndarray, ...]:
    """Eq. (18), (28)–(34), (19)–(21) and the limits as the paper writes them: the projections
    P_f, P_p (Eq. 29–30) and C_y = H J K_q⁻¹ Jᵀ (Eq. 13, 16) as matrices, numpy throughout."""
    J, g = np.asarray(inp.J), params.guiding
    f_h = np.asarray(inp.f_handle)
    shaped = []
    for v, dead, clamp in (
        (f_h[:3], g.force_deadband, g.force_clamp),
        (f_h[3:], g.torque_deadband, g.torque_clamp),
    ):
        size = float(np.linalg.norm(v))
        shaped.append(np.zeros(3) if size <= dead else v * (min(size, clamp) - dead) / size)
    ydot_h = np.asarray(g.K_h) * np.concatenate(shaped)  # Eq. (18)
    n = np.asarray(inp.normal)
    P_f, P_p = hybrid.projections(n)
    C_y = system_compliance(robot_compliance(J, params.K_q))
    f = np.asarray(inp.f_tool)
    error = np.concatenate([f - params.setpoint * n, np.zeros(3)])
    error_rate = np.concatenate([np.asarray(inp.fdot_tool), np.zeros(3)])
    K_p, K_d = np.asarray(params.force_gains.K_p), np.asarray(params.force_gains.K_d)
    ydot_fc = P_f @ (K_p * (C_y @ error) + K_d * (C_y @ error_rate))  # Eq. (32)
    cos_angle = -float(np.asarray(inp.z_tool) @ n)
    ratio = params.spring_stiffness / params.stiffest_contact
    ydot_fc[:3] *= (cos_angle**2 + ratio) / (1.0 + ratio)
    speed = float(np.linalg.norm(ydot_fc[:3]))
    if speed > params.max_normal_speed:
        ydot_fc[:3] *= params.max_normal_speed / speed
    ydot_fc[:3] += params.K_t * (np.eye(3) - np.outer(n, n)) @ f
    ydot_fh = P_p @ ydot_h  # Eq. (31)
    W = np.diag(inp.W)
    ydot = (np.eye(6) - W) @ np.asarray(inp.ydot_r) + W @ ydot_fh + ydot_fc  # Eq. (34)
    tcp = float(np.linalg.norm(ydot[:3]))
    if tcp > params.max_tcp_speed:
        ydot[:3] *= params.max_tcp_speed / tcp
    delta = abs(float(np.linalg.det(J)))  # Eq. (21)
    lam2 = (
        0.0
        if delta > params.dls_m
        else (1 - (delta / params.dls_m) ** 2) * params.dls_lambda_max**2
    )
    qd = np.linalg.solve(J.T @ J + lam2 * np.eye(6), J.T @ ydot)  # Eq. (20)
    qd /= max(1.0, float(np.max(np.abs(qd))) / params.qd_max)
    step = qd - np.asarray(inp.qd_previous)
    allowed = params.qdd_max * inp.dt
    if float(np.max(np.abs(step))) > allowed:
        qd = np.asarray(inp.qd_previous) + step * allowed / float(np.max(np.abs(step)))
    return qd, ydot, ydot_fc, ydot_fh, np.asarray(lam2)


@pytest.mark.parametrize("near_singular", [False, True])
def test_the_law_is_the_papers_matrices(robot: RobotModel, near_singular: bool) -> None:
    """joint_command (the controller's compiled law) against :func:`_paper_law`, in contact,
    with every addition on (K_d, K_t, the gain schedule, both caps, both limits active in some
    draws), on random inputs at the home pose and near the wrist singularity (λ² > 0)."""
    from comanip.ur5 import Q_WRIST_SINGULAR

    rng = np.random.default_rng(2034)
    params = ControlLawParams(
        **{
            **PARAMS.__dict__,
            "force_gains": ForceGains(K_p=(0.5,) * 6, K_d=(0.05,) * 6),
            "K_t": 1e-3,
            "stiffest_contact": 1e5,
            "spring_stiffness": 2000.0,
            "qd_max": 1.0,
            "qdd_max": 2.0,
        }
    )
    damped = 0
    for _ in range(100):
        q = (Q_WRIST_SINGULAR if near_singular else Q_HOME) + rng.uniform(-0.01, 0.01, 6)
        n = np.array([0.1, -0.2, 1.0]) + rng.normal(size=3) * 0.3
        n /= np.linalg.norm(n)
        inp = inputs(
            robot,
            J=robot.contact_jacobian(q),
            z_tool=robot.forward(q).T_world_S2[:3, 2],
            normal=n,
            f_tool=6.0 * n + rng.normal(size=3) * 3.0,
            fdot_tool=rng.normal(size=3),
            f_handle=rng.normal(size=6) * np.array([30.0, 30.0, 30.0, 2.0, 2.0, 2.0]),
            W=rng.uniform(0.0, 1.0, 6),
            ydot_r=rng.normal(size=6) * 0.05,
            qd_previous=rng.normal(size=6) * 0.3,
        )
        out = joint_command(inp, params)
        expected = _paper_law(inp, params)
        damped += float(expected[4]) > 0.0
        for got, want in zip(
            (out.qd, out.ydot, out.ydot_fc, out.ydot_fh, out.damping_squared), expected, strict=True
        ):
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    assert (damped > 0) == near_singular

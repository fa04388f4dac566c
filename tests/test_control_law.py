"""One tick of the hybrid law (Eq. 28–34 + DLS) on the UR5 at its home pose."""

from __future__ import annotations

import numpy as np
import pytest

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

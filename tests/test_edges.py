"""comanip.edges: the margins against closed forms and finite differences, the barrier weight
against its formula, and a kinematic pull into the reach that stops on the line."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip import edges
from comanip.edges import (
    EdgeParams,
    edge_margins,
    edge_weight,
    push_joint_velocity,
    shoulder_distance,
)
from comanip.errors import ParameterError
from comanip.model import RobotModel
from comanip.tool import ToolDescription
from comanip.ur5 import (
    Q_ELBOW_SINGULAR,
    Q_HOME,
    Q_SHOULDER_SINGULAR,
    Q_WRIST_SINGULAR,
    UR5_DH_A,
    UR5_DH_D,
)

PARAMS = EdgeParams()


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


def _margin(robot: RobotModel, q: np.ndarray, name: str) -> float:
    return next(m.margin for m in edge_margins(robot, q, PARAMS) if m.name == name)


def test_rho_and_manipulability_are_the_factors_of_det_j(robot: RobotModel) -> None:
    """ρ = −(a₂c₂ + a₃c₂₃ + d₅s₂₃₄) (the DH factor, up to sign) and δ = |s₃ s₅ a₂ a₃ ρ|."""
    a2, a3, d5 = UR5_DH_A[1], UR5_DH_A[2], UR5_DH_D[4]
    rng = np.random.default_rng(3)
    for q in rng.uniform(-3.0, 3.0, (20, 6)):
        factor = a2 * math.cos(q[1]) + a3 * math.cos(q[1] + q[2]) + d5 * math.sin(q[1:4].sum())
        out = shoulder_distance(robot, q)
        assert out.rho == pytest.approx(-factor, abs=1e-9)  # the URDF rounds the DH table
        det = math.sin(q[2]) * math.sin(q[4]) * a2 * a3 * factor
        assert out.manipulability == pytest.approx(abs(det), rel=1e-9, abs=1e-15)
        J = robot.contact_jacobian(q)
        assert abs(np.linalg.det(J)) == pytest.approx(out.manipulability, rel=1e-9, abs=1e-15)


@pytest.mark.parametrize(
    ("q", "name"),
    [(Q_ELBOW_SINGULAR, "elbow"), (Q_WRIST_SINGULAR, "wrist"), (Q_SHOULDER_SINGULAR, "shoulder")],
)
def test_each_singular_pose_is_past_its_own_limit(
    robot: RobotModel, q: np.ndarray, name: str
) -> None:
    margins = {m.name: m.margin for m in edge_margins(robot, q, PARAMS)}
    floors = {"elbow": -math.sin(PARAMS.elbow_min), "wrist": -math.sin(PARAMS.wrist_min)}
    assert margins[name] == pytest.approx(floors.get(name, -PARAMS.shoulder_min), abs=1e-9)
    assert margins["manipulability"] == pytest.approx(-PARAMS.manipulability_min, abs=1e-12)


def test_home_is_inside_every_limit(robot: RobotModel) -> None:
    assert min(m.margin for m in edge_margins(robot, Q_HOME, PARAMS)) > 0.0


def test_gradients_are_the_margins_derivatives(robot: RobotModel) -> None:
    rng = np.random.default_rng(7)
    eps = 1e-6
    for q in rng.uniform(-3.0, 3.0, (6, 6)):
        for m in edge_margins(robot, q, PARAMS):
            numeric = np.array(
                [
                    (_margin(robot, q + eps * e, m.name) - _margin(robot, q - eps * e, m.name))
                    / (2.0 * eps)
                    for e in np.eye(6)
                ]
            )
            assert np.allclose(m.gradient, numeric, atol=1e-7), m.name


def test_the_weight_is_the_barrier_rate_over_the_closing_rate(robot: RobotModel) -> None:
    """Joint 1 2° from its 5° margin, pushed at −0.5 rad/s: w = rate · h / 0.5, named."""
    q = np.array(Q_HOME)
    q[0] = float(robot.q_min[0]) + PARAMS.joint_margin + math.radians(2.0)
    qd = np.zeros(6)
    qd[0] = -0.5
    out = edge_weight(edge_margins(robot, q, PARAMS), qd, PARAMS)
    assert out.limit == "joint_1_min"
    assert out.weight == pytest.approx(PARAMS.rate * math.radians(2.0) / 0.5, rel=1e-9)
    # Away from the limit the push is free, and past it a push further is stopped.
    assert edge_weight(edge_margins(robot, q, PARAMS), -qd, PARAMS).weight == 1.0
    q[0] = float(robot.q_min[0]) + 0.5 * PARAMS.joint_margin
    assert edge_weight(edge_margins(robot, q, PARAMS), qd, PARAMS).weight == 0.0


def test_a_kinematic_pull_past_the_reach_stops_on_the_line(robot: RobotModel) -> None:
    """ẏ = w_edge · v along +x from home, integrated: the tip never leaves the line, q₃ stops
    at its floor (h ≥ h₀ e^(−rate t) on the way), the margin closes without crossing."""
    dt, v = 0.008, np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    q = np.array(Q_HOME)
    p0 = robot.forward(q).T_world_C2[:3, 3]
    h0 = _margin(robot, q, "elbow")
    weights = []
    for k in range(1500):
        J = robot.contact_jacobian(q)
        qd_push = push_joint_velocity(J, v, PARAMS)
        out = edge_weight(edge_margins(robot, q, PARAMS), qd_push, PARAMS)
        weights.append(out.weight)
        # The motion asked is the push scaled: exactly along it (Eq. 19, no damping here).
        ydot = J @ (out.weight * qd_push)
        assert np.allclose(ydot, out.weight * v, atol=1e-9)
        q = q + out.weight * qd_push * dt
        h = _margin(robot, q, "elbow")
        assert h > 0.0
        assert h >= h0 * math.exp(-PARAMS.rate * (k + 1) * dt) - 1e-9
        tip = robot.forward(q).T_world_C2[:3, 3]
        # On the line up to Euler's error of q += q̇ dt (0.8 mm steps, curved joint paths).
        assert np.linalg.norm((tip - p0)[1:]) < 1e-3
    assert min(weights) < 0.01
    assert math.degrees(q[2]) == pytest.approx(math.degrees(PARAMS.elbow_min), abs=0.5)


@pytest.mark.parametrize(
    "change",
    [
        {"elbow_min": 0.0},
        {"wrist_min": math.pi / 2.0},
        {"shoulder_min": -0.1},
        {"joint_margin": -1e-3},
        {"rate": 0.0},
        {"manipulability_min": math.nan},
    ],
)
def test_bad_parameters_are_refused(change: dict[str, float]) -> None:
    with pytest.raises(ParameterError):
        EdgeParams(**change)


def test_the_reference_is_scaled_with_the_push() -> None:
    """(I − w W) ẏ_r' + w W ẏ_fh = w ((I − W) ẏ_r + W ẏ_fh) for any W in [0, 1]: the safety
    layer's whole part of Eq. (34) is scaled by w_edge, its reference (the tool's turning to
    the cone) as its push."""
    rng = np.random.default_rng(11)
    for _ in range(50):
        W = rng.uniform(0.0, 1.0, 6)
        W[rng.integers(0, 6)] = rng.choice([0.0, 1.0])
        ydot_r, ydot_fh = rng.normal(size=6), rng.normal(size=6)
        w = float(rng.uniform(0.0, 1.0))
        scaled = edges.scaled_reference(W, ydot_r, w)
        np.testing.assert_allclose(
            (1.0 - w * W) * scaled + w * W * ydot_fh,
            w * ((1.0 - W) * ydot_r + W * ydot_fh),
            atol=1e-12,
        )
    np.testing.assert_array_equal(edges.scaled_reference(np.ones(6), np.ones(6), 1.0), np.ones(6))

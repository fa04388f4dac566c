"""comanip.edge_kernel: the compiled edge weight against the margins it compiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip import edges
from comanip.chain import Chain
from comanip.edge_kernel import _det6, shoulder_kernel
from comanip.model import RobotModel
from comanip.tool import ToolDescription
from comanip.ur5 import Q_ELBOW_SINGULAR, Q_SHOULDER_SINGULAR, Q_WRIST_SINGULAR

HOME = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


def test_the_determinant_is_numpys() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        A = rng.standard_normal((6, 6))
        assert _det6(A) == pytest.approx(np.linalg.det(A), rel=1e-10, abs=1e-12)
    A[:, 2] = A[:, 4]  # singular
    assert abs(_det6(A)) < 1e-12
    assert _det6(np.zeros((6, 6))) == 0.0


@pytest.mark.parametrize(
    "near", [HOME, Q_ELBOW_SINGULAR, Q_WRIST_SINGULAR, Q_SHOULDER_SINGULAR], ids=str
)
def test_the_shoulder_is_the_models(robot: RobotModel, near: np.ndarray) -> None:
    """ρ, ∇ρ and |det J_w| from the chain's walk equal shoulder_distance's (Pinocchio) to
    rounding, at random configurations and at the UR5's three singularities."""
    chain = Chain.from_model(robot)
    rng = np.random.default_rng(7)
    for k in range(200):
        q = np.asarray(near, dtype=float) + (rng.uniform(-1.5, 1.5, 6) if k else 0.0)
        rho, gradient, delta = shoulder_kernel(q, chain.R, chain.p, chain.axis)
        want = edges.shoulder_distance(robot, q)
        assert rho == pytest.approx(want.rho, abs=1e-12)
        np.testing.assert_allclose(gradient, want.gradient, atol=1e-12)
        assert delta == pytest.approx(want.manipulability, rel=1e-9, abs=1e-13)


def test_edge_weight_at_equals_margins_then_weight(robot: RobotModel) -> None:
    """The compiled weight and binding limit are edge_weight(edge_margins(...))'s, to
    rounding, over 3000 random pushes (every 50th at the stretched elbow)."""
    rng = np.random.default_rng(12)
    params = edges.EdgeParams(rate=50.0)  # a high rate: many pushes close a margin in time
    limited = 0
    for k in range(3000):
        q = HOME + rng.uniform(-2.0, 2.0, 6)
        if k % 50 == 0:
            q[2] = 0.0  # the stretched elbow: a singularity
        qd = rng.standard_normal(6) * rng.choice([0.0, 1.0], 6)
        got = edges.edge_weight_at(robot, q, qd, params)
        want = edges.edge_weight(edges.edge_margins(robot, q, params), qd, params)
        assert got.limit == want.limit
        assert got.weight == pytest.approx(want.weight, rel=1e-9, abs=1e-12)
        if math.isnan(want.margin):
            assert math.isnan(got.margin)
        else:
            assert got.margin == pytest.approx(want.margin, rel=1e-9, abs=1e-12)
        limited += got.limit is not None
    assert limited > 100


def test_each_model_has_its_own_chain() -> None:
    """The chain is cached per live model: two tools, two entries, each the model's own."""
    a = RobotModel.from_urdf(ToolDescription.default())
    b = RobotModel.from_urdf(ToolDescription.default().model_copy(update={"tool_length": 0.2}))
    params = edges.EdgeParams()
    qd = np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])
    for robot in (a, b):
        got = edges.edge_weight_at(robot, HOME, qd, params)
        want = edges.edge_weight(edges.edge_margins(robot, HOME, params), qd, params)
        assert got.weight == pytest.approx(want.weight, rel=1e-9, abs=1e-12)
    assert edges._chain_of(a)[0] is not edges._chain_of(b)[0]

"""comanip.vec3 gives numpy's bits, and the float rewrites of the edges give the numpy code's.

Equality, not closeness: the rewrites do the same floating point operations in the same order
as the numpy calls they replace, so any difference would be a changed formula, and the lockstep
experiments' figures would move.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from comanip import edges, vec3
from comanip.model import RobotModel
from comanip.tool import ToolDescription


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


def test_vec3_equals_numpy_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    for _ in range(5000):
        scale = 10.0 ** rng.uniform(-6, 3)
        a, b = rng.standard_normal(3) * scale, rng.standard_normal(3)
        T = rng.standard_normal((4, 4))
        column = T[:3, 2]  # a strided view, as R[:, 2] of a placement
        assert vec3.cross(a.tolist(), b.tolist()) == tuple(np.cross(a, b).tolist())
        assert vec3.dot(a.tolist(), b.tolist()) == float(a @ b)
        assert vec3.dot(column.tolist(), b.tolist()) == float(column @ b)
        assert vec3.norm(a.tolist()) == float(np.linalg.norm(a))
        u, v = rng.standard_normal(6), rng.standard_normal(6)
        assert vec3.dot6(u.tolist(), v.tolist()) == float(u @ v)


def _reference_shoulder(robot: RobotModel, q: np.ndarray) -> edges.ShoulderDistance:
    """shoulder_distance as it was written on numpy arrays (before the float rewrite)."""
    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, q)
    J_w = pin.getJointJacobian(model, data, 6, pin.LOCAL_WORLD_ALIGNED)
    p1 = data.oMi[1].translation
    z1 = data.oMi[1].rotation[:, 2]
    a2 = data.oMi[2].rotation @ np.array([0.0, 1.0, 0.0])
    n = np.cross(a2, z1)
    n = n / np.linalg.norm(n)
    r = data.oMi[6].translation - p1
    gradient = n @ J_w[:3]
    gradient[0] += float(r @ np.cross(z1, n))
    return edges.ShoulderDistance(float(r @ n), gradient, abs(float(np.linalg.det(J_w))))


def _reference_margins(
    robot: RobotModel, q: np.ndarray, params: edges.EdgeParams
) -> list[edges.EdgeMargin]:
    """edge_margins as it was written on numpy arrays."""

    def e(i: int) -> np.ndarray:
        out = np.zeros(6)
        out[i] = 1.0
        return out

    margins = []
    s3, s5 = math.sin(q[2]), math.sin(q[4])
    for name, i, s, floor in (
        ("elbow", 2, s3, params.elbow_min),
        ("wrist", 4, s5, params.wrist_min),
    ):
        sign = 1.0 if s >= 0.0 else -1.0
        margins.append(
            edges.EdgeMargin(name, abs(s) - math.sin(floor), sign * math.cos(q[i]) * e(i))
        )
    sh = _reference_shoulder(robot, q)
    sign = 1.0 if sh.rho >= 0.0 else -1.0
    margins.append(
        edges.EdgeMargin("shoulder", abs(sh.rho) - params.shoulder_min, sign * sh.gradient)
    )
    for i in range(6):
        low = float(robot.q_min[i]) + params.joint_margin
        high = float(robot.q_max[i]) - params.joint_margin
        margins.append(edges.EdgeMargin(f"joint_{i + 1}_min", float(q[i]) - low, e(i)))
        margins.append(edges.EdgeMargin(f"joint_{i + 1}_max", high - float(q[i]), -e(i)))
    log_gradient = (
        (math.cos(q[2]) / s3) * e(2) + (math.cos(q[4]) / s5) * e(4) + sh.gradient / sh.rho
    )
    margins.append(
        edges.EdgeMargin(
            "manipulability",
            sh.manipulability - params.manipulability_min,
            sh.manipulability * log_gradient,
        )
    )
    return margins


def test_edges_equal_the_numpy_reference_bit_for_bit(robot: RobotModel) -> None:
    rng = np.random.default_rng(11)
    params = edges.EdgeParams()
    home = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    for _ in range(500):
        q = home + rng.uniform(-1.2, 1.2, 6)
        got, want = edges.shoulder_distance(robot, q), _reference_shoulder(robot, q)
        assert (got.rho, got.manipulability) == (want.rho, want.manipulability)
        assert got.gradient.tolist() == want.gradient.tolist()
        margins, reference = (
            edges.edge_margins(robot, q, params),
            _reference_margins(robot, q, params),
        )
        assert [(m.name, m.margin) for m in margins] == [(m.name, m.margin) for m in reference]
        for m, r in zip(margins, reference, strict=True):
            assert m.gradient.tolist() == r.gradient.tolist(), m.name
        qd = rng.standard_normal(6)
        closing = [-float(m.gradient @ qd) for m in reference]
        weight = edges.edge_weight(margins, qd, params)
        expected = 1.0
        for m, c in zip(reference, closing, strict=True):
            if c > 0.0:
                expected = min(expected, min(1.0, params.rate * max(m.margin, 0.0) / c))
        assert weight.weight == expected

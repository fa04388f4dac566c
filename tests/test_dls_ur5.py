"""Damped least squares on the UR5's contact-point Jacobian, at and away from its singularities."""

from __future__ import annotations

import numpy as np
import pytest

from comanip import dls
from comanip.model import RobotModel
from comanip.tool import ToolDescription
from comanip.ur5 import Q_ELBOW_SINGULAR, Q_HOME, Q_SHOULDER_SINGULAR, Q_WRIST_SINGULAR

M, LAMBDA_MAX = 1e-3, 0.05


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


@pytest.mark.parametrize(
    "q",
    [Q_WRIST_SINGULAR, Q_ELBOW_SINGULAR, Q_SHOULDER_SINGULAR],
    ids=["wrist", "elbow", "shoulder"],
)
def test_bounded_at_ur5_singularities(robot: RobotModel, q: np.ndarray) -> None:
    J = robot.contact_jacobian(q)
    assert dls.manipulability(J) < 1e-9
    assert dls.damping_squared(J, M, LAMBDA_MAX) == pytest.approx(LAMBDA_MAX**2, rel=1e-6)
    rng = np.random.default_rng(5)
    for _ in range(50):
        ydot = rng.normal(size=6)
        qd = dls.joint_velocity(J, ydot, M, LAMBDA_MAX)
        assert np.all(np.isfinite(qd))
        # σ/(σ² + λ²) <= 1/(2λ) for every singular direction.
        assert np.linalg.norm(qd) <= np.linalg.norm(ydot) / (2 * LAMBDA_MAX) * (1 + 1e-9)
    # Along the lost direction the solution is damped to ~0 instead of blowing up.
    U, s, _ = np.linalg.svd(J)
    qd_lost = dls.joint_velocity(J, U[:, -1], M, LAMBDA_MAX)
    # Gain σ_min/(σ_min² + λ²) on it: tiny, since σ_min ≈ 0 here.
    assert np.linalg.norm(qd_lost) <= s[-1] / LAMBDA_MAX**2 * (1 + 1e-6) + 1e-12
    assert np.linalg.norm(qd_lost) < 1e-6


def test_equals_inverse_at_home(robot: RobotModel) -> None:
    J = robot.contact_jacobian(Q_HOME)
    assert dls.manipulability(J) > M  # far from singular: λ = 0
    assert dls.damping_squared(J, M, LAMBDA_MAX) == 0.0
    ydot = np.array([0.01, -0.02, 0.005, 0.1, 0.0, -0.05])
    qd = dls.joint_velocity(J, ydot, M, LAMBDA_MAX)
    np.testing.assert_allclose(qd, np.linalg.solve(J, ydot), rtol=1e-10)
    np.testing.assert_allclose(J @ qd, ydot, atol=1e-12)


def test_joint_speed_stays_bounded_approaching_the_wrist_singularity(robot: RobotModel) -> None:
    """Approaching q5 → 0 along the direction the singularity loses, J⁻¹ diverges like 1/σ_min
    while the damped speed peaks where damping starts (δ = m) and then falls back to zero."""
    ydot = 0.1 * np.linalg.svd(robot.contact_jacobian(Q_WRIST_SINGULAR))[0][:, -1]
    speeds, inverse_speeds, peak_bounds = [], [], []
    for q5 in np.geomspace(0.5, 1e-6, 60):
        q = np.array(Q_WRIST_SINGULAR, dtype=float)
        q[4] = q5
        J = robot.contact_jacobian(q)
        s = np.linalg.svd(J, compute_uv=False)
        lam2 = dls.damping_squared(J, M, LAMBDA_MAX)
        # Every gain σ/(σ² + λ²) is at most 1/σ_min, and at most 1/(2λ) once damped.
        gain_bound = 1.0 / s[-1] if lam2 == 0.0 else min(1.0 / s[-1], 0.5 / np.sqrt(lam2))
        qd_norm = float(np.linalg.norm(dls.joint_velocity(J, ydot, M, LAMBDA_MAX)))
        assert qd_norm <= 0.1 * gain_bound * (1 + 1e-9)
        speeds.append(qd_norm)
        inverse_speeds.append(0.1 / s[-1])
        # Undamped, δ = Π σ > m, so σ_min > m / Π(the other five): the peak's bound.
        peak_bounds.append(0.1 * float(np.prod(s[:-1])) / M)
    assert max(speeds) <= max(peak_bounds)
    assert speeds[-1] < 1e-3
    assert inverse_speeds[-1] > 1e5

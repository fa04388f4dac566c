"""NormalTracker against a normal turning at a known rate: ω and the lead in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip.errors import ParameterError
from comanip.normal_tracking import NormalTracker

PERIOD = 0.008


def _normal(angle: float) -> np.ndarray:
    """A normal turning about world y from +z (the tip sliding over a cylinder along x)."""
    return np.array([math.sin(angle), 0.0, math.cos(angle)])


def test_a_steadily_turning_normal_gives_its_rate_and_the_normal_a_lead_ahead() -> None:
    omega = 0.4  # rad/s: 0.02 m/s over a 5 cm radius
    tracker = NormalTracker(lead_s=0.225, window_s=0.2, min_rate=0.02, max_rate=0.5)
    for k in range(200):
        angle = omega * k * PERIOD
        tip = 0.05 * _normal(angle)  # the tip slides over the cylinder
        ahead, rate = tracker.update(k * PERIOD, _normal(angle), tip)
    t = 199 * PERIOD
    np.testing.assert_allclose(rate, (0.0, omega, 0.0), atol=1e-9)
    np.testing.assert_allclose(ahead, _normal(omega * (t + 0.225)), atol=1e-9)


def test_a_plane_gives_no_rate_and_the_normal_as_it_is() -> None:
    """Noise of 0.05° on a fixed normal is below min_rate over the 0.2 s chord."""
    rng = np.random.default_rng(0)
    tracker = NormalTracker(lead_s=0.225, window_s=0.2, min_rate=0.02, max_rate=0.5)
    for k in range(100):
        n = _normal(math.radians(0.05) * rng.standard_normal())
        ahead, rate = tracker.update(k * PERIOD, n, np.array([0.02 * k * PERIOD, 0.0, 0.0]))
        assert float(np.linalg.norm(rate)) == 0.0
        np.testing.assert_array_equal(ahead, n)


def test_the_rate_is_capped_and_forgotten_at_a_reset() -> None:
    tracker = NormalTracker(lead_s=0.1, window_s=0.1, min_rate=0.0, max_rate=0.5)
    for k in range(50):
        n = _normal(2.0 * k * PERIOD)
        _, rate = tracker.update(k * PERIOD, n, 0.05 * n)
    assert float(np.linalg.norm(rate)) == pytest.approx(0.5)
    tracker.reset()
    _, rate = tracker.update(1.0, _normal(0.3), np.zeros(3))
    assert float(np.linalg.norm(rate)) == 0.0  # one sample: no chord yet


def test_a_tool_turning_about_a_stuck_tip_feeds_nothing_forward() -> None:
    """Experiment 2's alignment: the force turns with the tool, the tip does not move."""
    tracker = NormalTracker(lead_s=0.225, window_s=0.2, min_rate=0.02, max_rate=0.5)
    for k in range(100):
        _, rate = tracker.update(k * PERIOD, _normal(0.3 * k * PERIOD), np.zeros(3))
        assert float(np.linalg.norm(rate)) == 0.0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"lead_s": -0.1},
        {"window_s": 0.0},
        {"min_rate": math.nan},
        {"max_rate": 0.0},
    ],
)
def test_rejects_bad_parameters(kwargs: dict[str, float]) -> None:
    args = {"lead_s": 0.2, "window_s": 0.2, "min_rate": 0.02, "max_rate": 0.5, **kwargs}
    with pytest.raises(ParameterError):
        NormalTracker(**args)


def test_the_turn_is_pinocchios_exp3() -> None:
    import pinocchio as pin

    from comanip.normal_tracking import _rotate

    rng = np.random.default_rng(31)
    for _ in range(500):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        omega = rng.normal(0.0, 0.5, 3)
        scale = float(rng.uniform(0.0, 0.5))
        expected = pin.exp3(omega * scale) @ n
        np.testing.assert_allclose(_rotate(n, omega, scale), expected, rtol=0, atol=1e-15)
    n = np.array([0.0, 0.0, 1.0])
    assert _rotate(n, np.zeros(3), 0.3) is n  # no turn: the same vector

"""comanip.path_tangent: the direction of travel now (or a little back) from a local fit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip.path_tangent import path_tangent

PERIOD = 0.008


def _circle(omega: float, span: float, radius: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, span + 1e-9, PERIOD)
    p = np.stack((radius * np.sin(omega * t), 0.0 * t, radius * np.cos(omega * t)), axis=1)
    return t, p


@pytest.mark.parametrize(("omega", "age"), [(0.2, 0.0), (0.2, 0.125), (0.8, 0.125)])
def test_the_tangent_on_a_circle_is_the_true_one_where_the_chord_lags(
    omega: float, age: float
) -> None:
    """0.5 s of a circle at ω: the fit's direction at t_end − age is that point's tangent
    within a fraction of (ω T)² (0.05° at 0.2 rad/s, 0.32° at 0.8), where the chord is the
    tangent of the window's middle: ω T / 2 rad off the end's (2.9°, 11.5°)."""
    t, p = _circle(omega, 0.5)
    at = t[-1] - age
    true = np.array([math.cos(omega * at), 0.0, -math.sin(omega * at)])
    fitted = path_tangent(t, p, age)
    assert fitted is not None
    error = math.degrees(math.acos(min(1.0, float(fitted @ true))))
    assert error < 0.6 * math.degrees((omega * 0.5) ** 2)
    chord = (p[-1] - p[0]) / np.linalg.norm(p[-1] - p[0])
    end = np.array([math.cos(omega * t[-1]), 0.0, -math.sin(omega * t[-1])])
    lag = math.degrees(math.acos(min(1.0, float(chord @ end))))
    assert lag == pytest.approx(math.degrees(omega * 0.25), rel=0.02)


def test_noise_across_the_path_averages_out() -> None:
    """A straight line at 20 mm/s with 20 µm of noise: the direction within 0.5°."""
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 0.5 + 1e-9, PERIOD)
    p = np.stack((0.02 * t, 0.0 * t, 0.0 * t), axis=1) + rng.normal(0.0, 20e-6, (len(t), 3))
    fitted = path_tangent(t, p, 0.125)
    assert fitted is not None
    assert math.degrees(math.acos(min(1.0, float(fitted[0])))) < 0.5


def test_too_few_samples_or_no_motion_give_none() -> None:
    t = np.array([0.0, PERIOD])
    assert path_tangent(t, np.zeros((2, 3))) is None
    t3 = np.array([0.0, PERIOD, 2 * PERIOD])
    assert path_tangent(t3, np.zeros((3, 3))) is None

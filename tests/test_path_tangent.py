"""comanip.path_tangent: the direction of travel now (or a little back) from a local fit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip.path_tangent import WindowSlope, path_tangent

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


def test_the_window_slope_is_the_least_squares_fit_of_the_window() -> None:
    """WindowSlope's running sums give numpy's polyfit slope of the samples within the window,
    through many rebuilds (the sums re-based), on a path far from the origin."""
    rng = np.random.default_rng(7)
    slope = WindowSlope(0.5)
    dt = 0.002
    samples: list[tuple[float, np.ndarray]] = []
    velocity = np.array([0.01, -0.004, 0.0005])
    for k in range(3 * WindowSlope.REBUILD + 17):
        t = 100.0 + k * dt
        p = np.array([0.4, 0.1, 0.3]) + velocity * (t - 100.0) + rng.normal(size=3) * 2e-5
        slope.push(t, p)
        samples.append((t, p))
        if k % 257 == 5 or k > 3 * WindowSlope.REBUILD:
            window = [(s, q) for s, q in samples if t - s <= 0.5]
            times = np.array([s for s, _ in window])
            points = np.array([q for _, q in window])
            expected = np.polyfit(times - times[0], points, 1)[0]
            got = slope.slope()
            assert got is not None
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
    slope.clear()
    assert slope.slope() is None and len(slope) == 0


def test_the_window_slope_is_steadier_than_the_chord() -> None:
    """A tip sliding 5 mm/s along x with 15 µm of noise on its height (the spring's δx): the
    fitted direction leans out of the plane several times less than the chord's (closed form:
    √(6/n) of the chord's spread for n samples, 0.15 at n = 250)."""
    rng = np.random.default_rng(3)
    dt, window = 0.002, 0.5
    slope = WindowSlope(window)
    chord_tilt, fit_tilt = [], []
    points: list[np.ndarray] = []
    for k in range(2000):
        t = k * dt
        p = np.array([0.005 * t, 0.0, rng.normal() * 15e-6])
        points.append(p)
        slope.push(t, p)
        lag = round(window / dt)
        if k > lag:
            chord = p - points[k - lag]
            chord_tilt.append(math.atan2(chord[2], chord[0]))
            v = slope.slope()
            assert v is not None
            fit_tilt.append(math.atan2(v[2], v[0]))
    ratio = float(np.std(fit_tilt) / np.std(chord_tilt))
    assert 0.08 < ratio < 0.25, ratio

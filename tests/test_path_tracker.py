"""PathNormalTracker on a tip sliding over a circle, fed sensor_io's estimate (the normal at
the middle of the chord of the tip's last 0.5 s): the normal at the tip and ω in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip.errors import ParameterError
from comanip.normal_tracking import PathNormalTracker

PERIOD = 0.002
RADIUS = 0.1  # m: the sphere of issue 11
CHORD_S = 0.5  # sensor_io's sliding_window_s


def _normal(angle: float) -> np.ndarray:
    """A normal turning about world y from +z (the tip sliding over a cylinder along x)."""
    return np.array([math.sin(angle), 0.0, math.cos(angle)])


def _tracker(**kwargs: float) -> PathNormalTracker:
    args = {"path_window_s": CHORD_S, "window_s": 0.2, "min_rate": 0.05, "max_rate": 0.5}
    return PathNormalTracker(**{**args, **kwargs})


def _slide(tracker: PathNormalTracker, arc: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """The tip at arc length arc[k] over the circle at tick k; the estimate the normal at the
    chord's middle (sensor_io's, whatever its filter's lag). Returns the last (ahead, rate)."""
    chord = round(CHORD_S / PERIOD)
    out = (np.zeros(3), np.zeros(3))
    for k, s in enumerate(arc):
        s_old = arc[max(0, k - chord)]
        estimate = _normal(0.5 * (s + s_old) / RADIUS)
        out = tracker.update(k * PERIOD, estimate, RADIUS * _normal(s / RADIUS))
    return out


def test_a_steady_slide_gives_the_normal_at_the_tip_and_its_rate() -> None:
    speed = 0.02  # m/s: 0.2 rad/s of turn
    tracker = _tracker()
    arc = [speed * k * PERIOD for k in range(1000)]
    ahead, rate = _slide(tracker, arc)
    # ω = v / R about n × v̂ (+y here); the chord's sagitta makes the estimate's turn per unit of
    # the middle's travel differ from 1/R by under 0.1 %.
    np.testing.assert_allclose(rate, (0.0, speed / RADIUS, 0.0), rtol=2e-3, atol=1e-12)
    angle_now = arc[-1] / RADIUS
    assert math.degrees(math.acos(min(1.0, float(ahead @ _normal(angle_now))))) < 0.05
    assert tracker.curvature == pytest.approx(1.0 / RADIUS, rel=2e-3)


def test_breaking_away_from_rest_leads_by_the_arc_not_by_a_time() -> None:
    """The tip at rest for 1 s, then accelerating at 0.1 m/s² to 0.03 m/s: 0.15 s after it
    starts (0.3 s after breaking away the chord still holds rest samples), the normal ahead is
    the normal at the tip within 0.3° while the estimate trails it by more than 1°."""
    arc, s, v = [], 0.0, 0.0
    for k in range(int(1.6 / PERIOD)):
        if k * PERIOD >= 1.0:
            v = min(0.03, v + 0.1 * PERIOD)
            s += v * PERIOD
        arc.append(s)
    tracker = _tracker()
    ahead, rate = _slide(tracker, arc)
    now = _normal(arc[-1] / RADIUS)
    estimate = _normal(0.5 * (arc[-1] + arc[-1 - int(CHORD_S / PERIOD)]) / RADIUS)
    assert math.degrees(math.acos(float(estimate @ now))) > 1.0
    assert math.degrees(math.acos(min(1.0, float(ahead @ now)))) < 0.3
    assert rate[1] == pytest.approx(0.03 / RADIUS, rel=0.02)


def test_the_stuck_frictions_tilt_at_breakaway_is_not_a_turn() -> None:
    """At rest the estimate leans 0.6° back (stuck friction opposing the drag); once the chord
    is 1 mm long sensor_io takes it out and the estimate steps 0.6° forward: no rate of the
    wrong sign is ever fed forward, on a plane none at all."""
    tracker = _tracker()
    tilt = math.radians(0.6)
    x, v = 0.0, 0.0
    history: list[float] = []
    for k in range(int(2.0 / PERIOD)):
        if k * PERIOD >= 1.0:
            v = min(0.025, v + 0.1 * PERIOD)
            x += v * PERIOD
        history.append(x)
        chord = x - history[max(0, k - int(CHORD_S / PERIOD))]
        estimate = _normal(0.0 if chord > 0.001 else -tilt)
        _, rate = tracker.update(k * PERIOD, estimate, np.array([x, 0.0, 0.0]))
        assert float(np.linalg.norm(rate)) == 0.0


def test_a_plane_gives_no_rate_and_the_normal_as_it_is() -> None:
    """Noise of 0.05° on a fixed normal while sliding at 0.02 m/s: κ̂ v below min_rate."""
    rng = np.random.default_rng(0)
    tracker = _tracker()
    for k in range(1000):
        n = _normal(math.radians(0.05) * rng.standard_normal())
        ahead, rate = tracker.update(k * PERIOD, n, np.array([0.02 * k * PERIOD, 0.0, 0.0]))
        assert float(np.linalg.norm(rate)) == 0.0
        np.testing.assert_array_equal(ahead, n)


def test_the_rate_is_capped_and_forgotten_at_a_reset() -> None:
    tracker = _tracker(max_rate=0.5)
    arc = [0.08 * k * PERIOD for k in range(600)]  # 0.8 rad/s on the 0.1 m circle
    _, rate = _slide(tracker, arc)
    assert float(np.linalg.norm(rate)) == pytest.approx(0.5)
    tracker.reset()
    _, rate = tracker.update(10.0, _normal(0.3), np.zeros(3))
    assert float(np.linalg.norm(rate)) == 0.0  # one sample: no path yet


def test_a_tool_turning_about_a_stuck_tip_feeds_nothing_forward() -> None:
    """Experiment 2's alignment: the force turns with the tool, the tip does not move."""
    tracker = _tracker()
    for k in range(1000):
        _, rate = tracker.update(k * PERIOD, _normal(0.3 * k * PERIOD), np.zeros(3))
        assert float(np.linalg.norm(rate)) == 0.0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"path_window_s": 0.0},
        {"window_s": 0.0},
        {"min_rate": math.nan},
        {"max_rate": 0.0},
        {"min_travel": -1.0},
    ],
)
def test_rejects_bad_parameters(kwargs: dict[str, float]) -> None:
    with pytest.raises(ParameterError):
        _tracker(**kwargs)

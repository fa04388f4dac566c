"""The stroke normal (comanip.stroke_normal): out-and-back legs, friction cancelled by
direction, the torque's reading across the axis, the settle time and the guards."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip.stroke_normal import StrokeNormal

N = np.array([0.0, 0.0, 1.0])
X = np.array([1.0, 0.0, 0.0])


def _stroke(
    normal: np.ndarray,
    mu: float,
    push: tuple[float, float],
    *,
    samples: int = 100,
    height_slope: float = 0.0,
    transient: np.ndarray | None = None,
    axis: np.ndarray | None = None,
    lever: float = 0.1,
    cross_talk: float = 0.0,
    settle_s: float = 0.2,
    torque_lever: float = 0.0,
    curvature: float = 0.0,
) -> StrokeNormal:
    """Legs out along +x then back, 10 ms apart, 0.05 mm a sample; the reaction push[i] along
    ``normal``, friction mu push[i] against the travel; the tip's height rising by
    height_slope per metre of the stroke's time (a δx error); the first 0.1 s of each leg
    with ``transient`` added; force channels with cross_talk of the axial force on the sensor's
    x; the torque of the force through the point lever·axis, read across the axis with
    ``torque_lever`` if > 0; the normal turning by ``curvature`` [rad/m] along the stroke."""
    tangent = X - (X @ normal) * normal
    tangent /= np.linalg.norm(tangent)
    axis = -normal if axis is None else axis
    sensor_x = X - (X @ axis) * axis  # the sensor's x, across its axis
    sensor_x /= np.linalg.norm(sensor_x)
    stroke = StrokeNormal(min_samples=10, min_length_m=0.0005, reach_m=0.003, settle_s=settle_s)
    for leg, sign in enumerate((1.0, -1.0)):
        for i in range(samples):
            t = leg * samples * 0.01 + i * 0.01
            s = i * 5e-5 if sign > 0 else (samples - i) * 5e-5
            tip = tuple(s * tangent + height_slope * t * normal)
            turn = curvature * s
            here = math.cos(turn) * normal + math.sin(turn) * tangent
            force = push[leg] * here - mu * push[leg] * sign * tangent
            if transient is not None and i < 10:
                force = force + transient
            torque = np.cross(lever * axis, force)
            read = force + cross_talk * (force @ axis) * sensor_x
            if torque_lever > 0.0:
                stroke.push(
                    t,
                    tip,
                    tuple(sign * tangent),
                    tuple(read),
                    tuple(torque),
                    tuple(axis),
                    torque_lever,
                )
            else:
                stroke.push(t, tip, tuple(sign * tangent), tuple(read))
    return stroke


def _angle(a: np.ndarray | None, b: np.ndarray) -> float:
    assert a is not None
    return math.degrees(math.acos(min(1.0, float(a @ b) / float(np.linalg.norm(a)))))


def test_friction_cancels_by_direction_even_when_one_leg_presses_harder() -> None:
    """μ = 0.1 puts each leg's force 5.7° off the normal; summed as directions they are along
    it to rounding, although the out leg pressed 7 % harder (summed as forces: 0.19°)."""
    stroke = _stroke(N, 0.1, (6.2, 5.8))
    assert _angle(stroke.normal_at((0.0, 0.0, 0.0)), N) < 1e-9
    forces = (6.2 * N - 0.62 * X) + (5.8 * N + 0.58 * X)
    assert _angle(forces, N) == pytest.approx(math.degrees(math.atan(0.04 / 12.0)), rel=1e-6)


def test_the_paths_height_does_not_enter() -> None:
    """A tip whose nominal height drifts by 1 mm over the stroke (a chord tilted 9°) leaves the
    normal where it was: no direction of travel is used."""
    stroke = _stroke(N, 0.1, (6.0, 6.0), height_slope=0.0005)
    assert _angle(stroke.normal_at((0.0, 0.0, 0.0)), N) < 1e-9


def test_a_legs_first_settle_time_is_left_out() -> None:
    """A 1 N sideways swing over each leg's first 0.1 s (the breakaway): not counted; counted,
    it tilts the normal by a tenth of 1 N over 6 N, 0.95°."""
    swing = np.array([0.0, 1.0, 0.0])
    stroke = _stroke(N, 0.1, (6.0, 6.0), transient=swing)
    assert _angle(stroke.normal_at((0.0, 0.0, 0.0)), N) < 1e-9
    counted = _stroke(N, 0.1, (6.0, 6.0), transient=swing, settle_s=0.0)
    assert _angle(counted.normal_at((0.0, 0.0, 0.0)), N) == pytest.approx(0.95, abs=0.05)


def test_across_the_axis_the_torque_leaves_out_the_force_channels_cross_talk() -> None:
    """Force channels that read 0.5 % of the axial force along x put the force's direction
    0.29° off; across the axis from the torque, (τ × a) / lever, the normal is exact. With
    the tool 10° off the normal as well, still exact; a lever 2 % long leaves 2 % of the
    across force: 0.2° at 10°."""
    plain = _stroke(N, 0.1, (6.0, 6.0), cross_talk=0.005)
    assert _angle(plain.normal_at((0.0, 0.0, 0.0)), N) == pytest.approx(
        math.degrees(0.005), rel=0.02
    )
    torque = _stroke(N, 0.1, (6.0, 6.0), cross_talk=0.005, torque_lever=0.1)
    assert _angle(torque.normal_at((0.0, 0.0, 0.0)), N) < 1e-9
    tilt = math.radians(10.0)
    tilted_axis = np.array([math.sin(tilt), 0.0, -math.cos(tilt)])
    tilted = _stroke(N, 0.1, (6.0, 6.0), cross_talk=0.005, axis=tilted_axis, torque_lever=0.1)
    assert _angle(tilted.normal_at((0.0, 0.0, 0.0)), N) < 1e-9
    long = _stroke(N, 0.1, (6.0, 6.0), cross_talk=0.005, axis=tilted_axis, torque_lever=0.102)
    expected = math.degrees(tilt - math.atan(math.tan(tilt) / 1.02))
    assert _angle(long.normal_at((0.0, 0.0, 0.0)), N) == pytest.approx(expected, rel=0.05)


def test_on_a_curve_the_normal_is_that_where_the_tip_stopped() -> None:
    """A normal turning 20 rad/m along the stroke (a 5 cm cylinder): the fit's slope carries
    the legs' normal to where the tip stopped, to 0.01°; at 2 rad/m (a 0.5 m radius, under
    MIN_CURVATURE) the slope is taken for noise and the normal is that of the legs' settled
    samples' middle, 2.5 mm from the stop: 0.29° off."""
    tangent = X
    for curvature, off in ((20.0, 0.0), (2.0, 2.0 * 0.0025)):
        stroke = _stroke(N, 0.1, (6.0, 6.0), curvature=curvature)
        here = N  # s = 0 at the stop
        assert _angle(stroke.normal_at((0.0, 0.0, 0.0)), here) == pytest.approx(
            math.degrees(off), abs=0.02
        )
    assert tangent @ N == 0.0


def test_nothing_until_both_legs_and_nothing_far_from_them() -> None:
    """One leg alone, legs too short, a tip off their span by more than reach: no normal."""
    stroke = StrokeNormal(min_samples=10, min_length_m=0.0005, reach_m=0.003, settle_s=0.0)
    for i in range(50):
        stroke.push(i * 0.01, (i * 5e-5, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, -0.6, 6.0))
    assert stroke.normal_at((0.0, 0.0, 0.0)) is None
    stroke.push(0.5, (2.5e-3, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.6, 6.0))
    assert stroke.normal_at((0.0, 0.0, 0.0)) is None  # one back sample
    full = _stroke(N, 0.1, (6.0, 6.0))
    assert full.normal_at((0.0, 0.0, 0.0)) is not None
    assert full.normal_at((0.01, 0.0, 0.0)) is None  # 5 mm past the legs' 5 mm span
    short = _stroke(N, 0.1, (6.0, 6.0), samples=25)  # legs of 1.25 mm, 0.25 mm settled
    assert short.normal_at((0.0, 0.0, 0.0)) is None


def test_travel_across_the_line_starts_a_new_one() -> None:
    """A turn of more than 25° off the stroke's line forgets both legs."""
    stroke = _stroke(N, 0.1, (6.0, 6.0))
    stroke.push(3.0, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -0.6, 6.0))
    assert stroke.normal_at((0.0, 0.0, 0.0)) is None


def test_bad_settings_are_refused() -> None:
    for args in ((0, 0.001, 0.0, 0.0), (10, 0.0, 0.0, 0.0), (10, 0.001, -1.0, 0.0)):
        with pytest.raises(ValueError, match="StrokeNormal"):
            StrokeNormal(*args)

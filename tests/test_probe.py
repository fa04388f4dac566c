"""The probe stroke at each new contact (comanip.probe) and the touch that waits for it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip.errors import ParameterError
from comanip.probe import NormalProbe, ProbeParams, ProbePhase
from comanip.touch import TouchParams, TouchThenPress

DT = 0.002
N = np.array([0.0, 0.0, 1.0])
TILTED = np.array([math.sin(0.3), 0.0, math.cos(0.3)])
X = np.array([1.0, 0.0, 0.0])


def _run(
    probe: NormalProbe,
    seconds: float,
    normal: np.ndarray | None = N,
    force: float = 3.0,
    pushed: bool = False,
    t0: float = 0.0,
    tool_angle: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Tick the probe for ``seconds``; the times and the velocities (zeros where None)."""
    times = t0 + DT * np.arange(round(seconds / DT))
    out = []
    for t in times:
        v = probe.update(float(t), normal, force, 3.0, X, pushed, tool_angle)
        out.append(np.zeros(3) if v is None else v)
    return times, np.array(out)


def test_the_stroke_goes_out_and_back_along_the_tangent() -> None:
    """Closed form: a trapezoid of speed 5 mm/s whose integral reaches the 3 mm stroke and
    returns to 0, across the normal, after the force has settled (0.3 s wait)."""
    params = ProbeParams()
    probe = NormalProbe(params)
    normal = TILTED
    times, v = _run(probe, 3.0, normal=normal)
    moving = np.flatnonzero(np.linalg.norm(v, axis=1) > 0.0)
    assert times[moving[0]] == pytest.approx(params.wait, abs=3 * DT)
    assert times[moving[-1]] - times[moving[0]] == pytest.approx(params.duration, abs=3 * DT)
    np.testing.assert_allclose(v @ normal, 0.0, atol=1e-15)  # tangent only
    assert np.max(np.linalg.norm(v, axis=1)) == pytest.approx(params.speed, rel=1e-12)
    path = np.cumsum(v, axis=0) * DT
    reach = np.max(np.linalg.norm(path, axis=1))
    assert reach == pytest.approx(params.stroke, rel=0.01)  # 0.5 % per DT of 1.4 s
    np.testing.assert_allclose(path[-1], 0.0, atol=1e-9)
    direction = path[np.argmax(np.linalg.norm(path, axis=1))] / reach
    expected = X - (X @ normal) * normal
    np.testing.assert_allclose(direction, expected / np.linalg.norm(expected), atol=1e-12)
    assert probe.finished
    assert probe.probes == 1


def test_an_unsettled_force_waits_and_then_times_out() -> None:
    """The force 1 N off the touch setpoint (band 0.5 N): no stroke; after the 3 s timeout
    the probe is skipped for this contact, though the force settles later."""
    probe = NormalProbe(ProbeParams())
    _, v = _run(probe, 3.01, force=4.0)
    assert not np.any(v)
    assert probe.finished
    _, v = _run(probe, 2.0, force=3.0, t0=3.01)
    assert not np.any(v)
    assert probe.probes == 0


def test_the_stroke_waits_for_the_tool_to_turn_to_the_normal_or_its_deadline() -> None:
    """Tilted 5° from the estimated normal (start_angle 3°), the settled touch waits; once the
    tool is within 3°, the stroke starts on that tick. Never aligned, it starts at
    aligned_by (1.5 s) anyway. Without an angle (no safety command yet) it does not wait."""
    params = ProbeParams()
    probe = NormalProbe(params)
    _, v = _run(probe, 0.8, tool_angle=math.radians(5.0))
    assert not np.any(v) and not probe.active
    _run(probe, 0.002, tool_angle=math.radians(2.9), t0=0.8)
    assert probe.active and probe.probes == 1  # its ramp starts from zero on this tick
    late = NormalProbe(params)
    times, v = _run(late, 3.0, tool_angle=math.radians(10.0))
    moving = np.flatnonzero(np.linalg.norm(v, axis=1) > 0.0)
    assert times[moving[0]] == pytest.approx(params.aligned_by, abs=2 * DT)
    assert late.probes == 1
    unknown = NormalProbe(params)
    times, v = _run(unknown, 0.5)
    assert times[np.flatnonzero(np.linalg.norm(v, axis=1) > 0.0)[0]] == pytest.approx(
        params.wait, abs=3 * DT
    )


def test_a_push_abandons_the_stroke_and_a_new_contact_probes_again() -> None:
    probe = NormalProbe(ProbeParams())
    _run(probe, 0.6)
    assert probe.active
    _, v = _run(probe, 0.01, pushed=True, t0=0.6)
    assert not np.any(v)
    assert probe.finished and not probe.active
    _run(probe, 0.1, normal=None, t0=0.7)  # lift-off
    assert probe.phase is ProbePhase.IDLE
    _, v = _run(probe, 1.0, t0=0.8)
    assert np.any(v)
    assert probe.probes == 2


def test_no_probe_when_disabled_or_the_axis_is_the_normal() -> None:
    probe = NormalProbe(ProbeParams(stroke=0.0))
    _, v = _run(probe, 2.0)
    assert not np.any(v) and probe.finished
    along = NormalProbe(ProbeParams())
    times = DT * np.arange(500)
    for t in times:
        assert along.update(float(t), N, 3.0, 3.0, np.array([0.0, 0.05, 1.0]), False) is None
    assert along.finished


@pytest.mark.parametrize(
    "bad",
    [
        {"stroke": -0.001},
        {"speed": 0.0},
        {"ramp": math.nan},
        {"timeout": 0.0},
        {"start_angle": 0.0},
        {"start_angle": math.nan},
        {"aligned_by": -1.0},
    ],
)
def test_bad_settings_are_refused(bad: dict[str, float]) -> None:
    with pytest.raises(ParameterError, match="probe"):
        ProbeParams(**bad)


def test_the_touch_presses_when_the_probe_is_behind_it() -> None:
    """With a probe the touch holds its setpoint, aligned or not, until the probe is done,
    then ramps at 10 N/s; without one (probed None) alignment starts the press."""
    touch = TouchThenPress(6.0, TouchParams())
    for t in np.arange(0.0, 5.0, DT):
        assert touch.update(float(t), True, 1.0, False) == pytest.approx(3.0)
    values = [touch.update(5.0 + float(t), True, 1.0, True) for t in np.arange(0.0, 1.0, DT)]
    assert values[-1] == pytest.approx(6.0)
    assert values[int(0.2 / DT)] == pytest.approx(3.0 + 10.0 * 0.2, abs=0.02)
    plain = TouchThenPress(6.0, TouchParams())
    plain.update(0.0, True, 1.0)
    assert plain.update(0.5, True, 1.0) > 3.0  # aligned: pressing

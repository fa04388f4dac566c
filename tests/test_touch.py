"""comanip.touch: a new contact is touched lightly, aligned, then pressed to f_d."""

from __future__ import annotations

import itertools
import math

import pytest

from comanip.errors import ParameterError
from comanip.touch import TouchParams, TouchThenPress

PERIOD = 0.008
ALIGNED = math.cos(math.radians(1.0))
TILTED = math.cos(math.radians(10.0))


def test_out_of_contact_the_setpoint_is_f_d() -> None:
    touch = TouchThenPress(6.0)
    assert touch.update(0.0, False, None) == 6.0
    assert touch.update(PERIOD, False, ALIGNED) == 6.0


def test_a_new_contact_is_touched_until_aligned_then_ramped_at_the_rate() -> None:
    """Half of f_d while 10° off the normal (and while the angle is not known yet); once
    within 2°, +5 N/s a tick until f_d: 3 N to 6 N in 0.6 s, 75 ticks of 8 ms."""
    touch = TouchThenPress(6.0, TouchParams(touch_fraction=0.5, align_deg=2.0, press_rate=5.0))
    t = 1.0
    assert touch.update(t, True, None) == 3.0
    for _ in range(50):
        t += PERIOD
        assert touch.update(t, True, TILTED) == 3.0
    values = []
    for _ in range(100):
        t += PERIOD
        values.append(touch.update(t, True, ALIGNED))
    assert values[0] == pytest.approx(3.0 + 5.0 * PERIOD)
    steps = [b - a for a, b in itertools.pairwise(values) if b < 6.0]
    assert steps == pytest.approx([5.0 * PERIOD] * len(steps))
    ticks_to_f_d = next(i for i, v in enumerate(values) if v == 6.0) + 1
    assert ticks_to_f_d == math.ceil(3.0 / (5.0 * PERIOD) - 1e-9)
    assert max(values) == 6.0


def test_once_pressing_a_lean_never_lightens_the_contact() -> None:
    """A turnaround or a guided lean past 2° after the press keeps f_d."""
    touch = TouchThenPress(6.0)
    t = 0.0
    touch.update(t, True, ALIGNED)
    for _ in range(200):
        t += PERIOD
        touch.update(t, True, ALIGNED)
    assert touch.value == 6.0
    for _ in range(50):
        t += PERIOD
        assert touch.update(t, True, TILTED) == 6.0


def test_a_tool_that_never_aligns_presses_after_the_timeout() -> None:
    touch = TouchThenPress(6.0, TouchParams(timeout_s=1.0))
    t, values = 0.0, []
    while t < 3.0:
        values.append((t, touch.update(t, True, TILTED)))
        t += PERIOD
    assert all(v == 3.0 for s, v in values if s < 1.0 - 1e-9)
    assert values[-1][1] == 6.0
    first_press = next(s for s, v in values if v > 3.0)
    assert first_press == pytest.approx(1.0, abs=PERIOD)


def test_each_new_contact_starts_with_the_touch() -> None:
    touch = TouchThenPress(8.0, TouchParams(touch_fraction=0.25))
    t = 0.0
    for _ in range(300):
        touch.update(t, True, ALIGNED)
        t += PERIOD
    assert touch.value == 8.0
    assert touch.update(t, False, None) == 8.0
    assert touch.update(t + PERIOD, True, TILTED) == 2.0


def test_touch_fraction_one_is_the_paper() -> None:
    touch = TouchThenPress(6.0, TouchParams(touch_fraction=1.0))
    assert touch.update(0.0, True, TILTED) == 6.0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("touch_fraction", 0.0),
        ("touch_fraction", 1.5),
        ("align_deg", -1.0),
        ("timeout_s", 0.0),
        ("press_rate", math.nan),
    ],
)
def test_bad_settings_name_the_field(field: str, value: float) -> None:
    with pytest.raises(ParameterError, match=field):
        TouchParams(**{field: value})


def test_a_negative_setpoint_is_refused() -> None:
    with pytest.raises(ParameterError, match="setpoint"):
        TouchThenPress(-1.0)

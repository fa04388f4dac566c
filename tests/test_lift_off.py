"""comanip.lift_off: a firm pull away from the surface lifts the tool off; a knock does not."""

from __future__ import annotations

import pytest

from comanip.errors import ParameterError
from comanip.lift_off import LiftOff

PERIOD = 0.008


def _run(lift: LiftOff, pulls: list[float | None]) -> list[bool]:
    return [lift.update(k * PERIOD, pull) for k, pull in enumerate(pulls)]


def test_a_pull_held_past_the_threshold_lifts_after_the_hold() -> None:
    lift = LiftOff(threshold=15.0, hold_s=0.2)
    out = _run(lift, [5.0] * 10 + [16.0] * 40)
    first = out.index(True)
    # The pull starts at tick 10; 0.2 s is 25 periods.
    assert first == 10 + 25
    assert all(out[first:])


def test_a_knock_shorter_than_the_hold_does_not_lift() -> None:
    lift = LiftOff(threshold=15.0, hold_s=0.2)
    assert not any(_run(lift, [20.0] * 24 + [3.0] + [20.0] * 24))


def test_relaxing_below_the_release_resumes_pressing_and_the_hold_starts_again() -> None:
    lift = LiftOff(threshold=15.0, hold_s=0.1, release=0.5)
    out = _run(lift, [16.0] * 20 + [8.0] * 5 + [7.0] + [16.0] * 5)
    assert out[19] and all(out[20:25])  # 8 N is above the release (7.5 N): still lifting
    assert not any(out[25:])  # 7 N resumes; 5 periods of pull again are shorter than the hold


def test_the_lift_ends_with_the_contact_and_the_next_contact_presses() -> None:
    lift = LiftOff(threshold=15.0, hold_s=0.0)
    out = _run(lift, [16.0, None, None, 2.0, 2.0])
    assert out == [True, False, False, False, False]


def test_pushing_on_is_not_a_pull() -> None:
    lift = LiftOff(threshold=15.0, hold_s=0.0)
    assert not any(_run(lift, [-40.0] * 10))


@pytest.mark.parametrize(
    "kwargs", [{"threshold": 0.0, "hold_s": 0.1}, {"threshold": 5.0, "hold_s": -1.0}]
)
def test_bad_parameters_are_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(ParameterError):
        LiftOff(**kwargs)


def test_lifted_stays_until_the_next_contact() -> None:
    """After a lift that ended the contact, ``lifted`` (no approach) until a contact again."""
    lift = LiftOff(threshold=15.0, hold_s=0.0)
    _run(lift, [16.0, None, None])
    assert lift.lifted
    lift.update(1.0, 3.0)
    assert not lift.lifted
    lift.update(1.1, None)
    assert not lift.lifted  # that contact ended without a lift

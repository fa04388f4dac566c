"""ForceCeiling against its definition: max(2 f_d, f_d + 10 N), once per excursion, NaN trips."""

from __future__ import annotations

import math

import pytest

from comanip.errors import ParameterError
from comanip.force_ceiling import ForceCeiling, default_ceiling


@pytest.mark.parametrize(
    ("setpoint", "ceiling"), [(0.0, 10.0), (6.0, 16.0), (10.0, 20.0), (20.0, 40.0)]
)
def test_default_is_twice_the_setpoint_and_at_least_10_N_above(
    setpoint: float, ceiling: float
) -> None:
    assert default_ceiling(setpoint) == pytest.approx(ceiling)


def test_trips_once_per_excursion_and_reports_what_is_above() -> None:
    ceiling = ForceCeiling(16.0)
    assert not ceiling.update(15.99)
    assert not ceiling.above
    assert ceiling.update(16.01)
    assert ceiling.above
    assert not ceiling.update(40.0)  # still the same excursion
    assert ceiling.peak == pytest.approx(40.0)
    assert not ceiling.update(16.0)  # at the bound is not above it
    assert not ceiling.above
    assert ceiling.update(17.0)
    assert "17.0 N" in ceiling.detail(17.0) and "16.0 N" in ceiling.detail(17.0)


def test_a_non_finite_force_counts_as_above() -> None:
    ceiling = ForceCeiling(16.0)
    assert ceiling.update(math.nan)
    assert ceiling.above


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan])
def test_rejects_a_ceiling_that_is_not_a_force(bad: float) -> None:
    with pytest.raises(ParameterError):
        ForceCeiling(bad)

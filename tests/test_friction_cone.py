"""comanip.friction_cone: the normal estimate kept within atan μ of the measured force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip.errors import ParameterError
from comanip.friction_cone import within_cone

CONE = math.radians(15.0)


def _at(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([math.sin(a), 0.0, math.cos(a)])


def test_an_estimate_inside_the_cone_is_kept() -> None:
    estimate = _at(10.0)
    np.testing.assert_array_equal(within_cone(estimate, 6.0 * _at(0.0), CONE), estimate)


@pytest.mark.parametrize("deg", [20.0, 45.0, 120.0])
def test_an_estimate_outside_is_turned_to_the_cone_toward_itself(deg: float) -> None:
    out = within_cone(_at(deg), 6.0 * _at(0.0), CONE)
    np.testing.assert_allclose(out, _at(15.0), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(out), 1.0, atol=1e-12)


def test_opposite_becomes_the_force_and_no_force_keeps_the_estimate() -> None:
    np.testing.assert_allclose(within_cone(-_at(0.0), 3.0 * _at(0.0), CONE), _at(0.0))
    np.testing.assert_array_equal(within_cone(_at(40.0), np.zeros(3), CONE), _at(40.0))


def test_a_right_angle_is_refused() -> None:
    with pytest.raises(ParameterError):
        within_cone(_at(0.0), _at(0.0), math.pi / 2)

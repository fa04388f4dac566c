"""Normal estimation and projections, Eq. (28)–(31)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from comanip import hybrid
from comanip.errors import ParameterError, ShapeError

nonzero_vectors = arrays(np.float64, (3,), elements=st.floats(-1e6, 1e6)).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)


@given(nonzero_vectors)
def test_projection_invariants_for_random_unit_normals(v: np.ndarray) -> None:
    n = v / np.linalg.norm(v)
    P_f, P_p = hybrid.projections(n)
    assert P_f.shape == P_p.shape == (6, 6)
    np.testing.assert_allclose(P_f[:3, :3] + P_p[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(P_f @ P_f, P_f, atol=1e-12)
    np.testing.assert_allclose(P_p @ P_p, P_p, atol=1e-12)
    np.testing.assert_allclose(P_f[:3, :3] @ n, n, atol=1e-12)
    np.testing.assert_allclose(P_p[:3, :3] @ n, 0.0, atol=1e-12)
    # The angular block is the identity in both (Eq. 29–30), the off-diagonal blocks are zero.
    np.testing.assert_array_equal(P_f[3:, 3:], np.eye(3))
    np.testing.assert_array_equal(P_p[3:, 3:], np.eye(3))
    np.testing.assert_array_equal(P_f[:3, 3:], 0.0)
    np.testing.assert_array_equal(P_p[3:, :3], 0.0)


def test_projection_rejects_non_unit_normal() -> None:
    with pytest.raises(ShapeError):
        hybrid.projections([0.0, 0.0, 2.0])
    with pytest.raises(ShapeError):
        hybrid.projections([0.0, np.nan, 1.0])


def test_free_space_has_no_force_direction() -> None:
    P_f, P_p = hybrid.free_space_projections()
    np.testing.assert_array_equal(P_f[:3, :3], 0.0)
    np.testing.assert_array_equal(P_p, np.eye(6))


def test_normal_is_the_force_direction() -> None:
    np.testing.assert_allclose(hybrid.contact_normal([0.0, 3.0, 4.0]), [0.0, 0.6, 0.8])
    with pytest.raises(ShapeError):
        hybrid.contact_normal([0.0, 0.0, 0.0])


def test_hysteresis_does_not_flicker() -> None:
    est = hybrid.ContactNormalEstimator(on_threshold=1.0, off_threshold=0.5)
    n = np.array([0.0, 0.0, 1.0])
    assert est.update(0.9 * n).in_contact is False
    assert est.update(0.9 * n).normal is None
    first = est.update(1.1 * n)
    assert first.in_contact is True
    np.testing.assert_allclose(first.normal, n)
    # A force wandering between the two thresholds keeps the decision it had.
    rng = np.random.default_rng(3)
    for mag in rng.uniform(0.55, 0.95, size=200):
        assert est.update(mag * n).in_contact is True
    assert est.update(0.49 * n).in_contact is False
    for mag in rng.uniform(0.55, 0.95, size=200):
        assert est.update(mag * n).in_contact is False


def test_estimator_rejects_bad_thresholds() -> None:
    with pytest.raises(ParameterError):
        hybrid.ContactNormalEstimator(on_threshold=0.5, off_threshold=0.5)
    with pytest.raises(ParameterError):
        hybrid.ContactNormalEstimator(on_threshold=1.0, off_threshold=0.0)


def test_guided_velocity_has_no_normal_component() -> None:
    n = np.array([1.0, 1.0, 1.0]) / np.sqrt(3.0)
    _, P_p = hybrid.projections(n)
    ydot_h = np.array([0.1, -0.2, 0.3, 0.01, 0.02, 0.03])
    v = hybrid.guided_velocity(ydot_h, n)
    assert abs(float(np.dot(v[:3], n))) < 1e-15
    np.testing.assert_allclose(v[3:], [0.01, 0.02, 0.03])
    np.testing.assert_allclose(v, P_p @ ydot_h, rtol=0, atol=1e-16)  # Eq. (31) as written

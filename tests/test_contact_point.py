"""The contact lever from sensor II's torque (comanip.contact_point) against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip.contact_point import LeverEstimator, LeverEstimatorParams, axis_crossing
from comanip.errors import ParameterError

RNG = np.random.default_rng(20261217)


def _point_contact(d: float, f: np.ndarray, lateral: np.ndarray | None = None) -> np.ndarray:
    """[f; τ] of a point force f at (lateral, d) in the sensor frame, about its origin."""
    p = np.array([0.0, 0.0, d]) if lateral is None else np.array([*lateral, d])
    return np.concatenate([f, np.cross(p, f)])


def test_axis_crossing_recovers_the_distance_of_a_point_force() -> None:
    for _ in range(100):
        d = float(RNG.uniform(0.05, 0.3))
        f = RNG.normal(size=3) * 5.0
        w = _point_contact(d, f)
        assert axis_crossing(tuple(w[:3]), tuple(w[3:])) == pytest.approx(d, rel=1e-12)


def test_a_force_along_the_axis_says_nothing() -> None:
    assert math.isnan(axis_crossing((0.0, 0.0, 6.0), (0.0, 0.0, 0.0)))


def test_the_estimator_converges_to_the_true_lever_offset_under_noise() -> None:
    """A tool 3 mm longer and a spring 15 % softer than the nominal one: the offset of the
    measured lever from L − |f_z|/k_s converges to the truth within the noise's average."""
    L, k_s = 0.15, 2000.0
    L_true, k_true = 0.153, 1700.0
    estimator = LeverEstimator(L, k_s)
    sigma_f, sigma_t = 0.03, 0.0007
    errors = []
    for _ in range(2000):  # 16 s at 125 Hz
        tilt = math.radians(RNG.uniform(8.0, 19.0))
        f = 6.0 * np.array([math.sin(tilt), 0.3 * math.sin(tilt), math.cos(tilt)])
        d = L_true - f[2] / k_true
        w = _point_contact(d, f)
        w += np.concatenate([RNG.normal(size=3) * sigma_f, RNG.normal(size=3) * sigma_t])
        offset = estimator.update(tuple(w), 1 / 125)
        errors.append(offset - (d - (L - abs(w[2]) / k_s)))
    # σ_d of one sample ≈ σ_τ / |f_⊥| ≈ 0.6 mm; the fit's memory (10 s, ≈ 1250 samples) leaves
    # ≈ 0.02 mm of it. The force's noise in |f_⊥|² biases d by −d · 2σ_f² / |f_⊥|² (errors in
    # variables: −0.08 %, −0.12 mm here); the prior shrinks the 2.5 mm offset by ≈ 0.1 %.
    assert abs(np.mean(errors[-500:])) < 2e-4
    assert estimator.samples > 1900  # every sample has |f_⊥| ≥ 0.8 N: nearly all pass the gate


def test_samples_count_by_the_force_across_the_axis_so_a_torque_bias_barely_moves_it() -> None:
    """The weighted fit, closed form: samples at 2 N across with the true lever, then as many at
    0.5 N across whose torque carries a 1 mN·m bias (a compensation residual). One such sample
    alone says 2 mm off; weighted by |f_⊥|² they move the fit by 1/17 of that."""
    L, k_s, true_offset = 0.15, 2000.0, 0.003
    estimator = LeverEstimator(L, k_s, LeverEstimatorParams(memory_s=1e9, prior_weight_N2=1e-9))
    n = 100
    for across, bias in ((2.0, 0.0), (0.5, 1e-3)):
        f = np.array([across, 0.0, 6.0])
        d = L - 6.0 / k_s + true_offset
        w = _point_contact(d, f) + np.array([0.0, 0.0, 0.0, 0.0, bias, 0.0])
        for _ in range(n):
            estimator.update(tuple(w), 0.008)
    shift = (bias / 0.5) * (n * 0.25) / (n * 4.0 + n * 0.25)  # Σw·e / Σw
    assert estimator.offset - true_offset == pytest.approx(shift, rel=1e-9)
    assert shift < 0.13e-3


def test_the_prior_keeps_the_nominal_lever_until_the_samples_outweigh_it() -> None:
    """w₀ = 4 N²: one sample at 2 N across (4 N²) moves the estimate half-way."""
    estimator = LeverEstimator(0.15, 2000.0, LeverEstimatorParams(memory_s=1e9))
    w = _point_contact(0.15 - 6.0 / 2000.0 + 0.004, np.array([2.0, 0.0, 6.0]))
    assert estimator.update(tuple(w), 0.008) == pytest.approx(0.002, rel=1e-9)


def test_the_gate_ignores_forces_along_the_axis_and_offsets_beyond_belief() -> None:
    estimator = LeverEstimator(0.15, 2000.0)
    assert estimator.update(tuple(_point_contact(0.147, np.array([0.1, 0.0, 6.0]))), 0.008) == 0
    far = _point_contact(0.05, np.array([3.0, 0.0, 5.0]))  # 10 cm short: not the tip
    assert estimator.update(tuple(far), 0.008) == 0.0
    assert estimator.samples == 0


def test_bad_settings_are_refused_by_name() -> None:
    with pytest.raises(ParameterError, match="min_across_N"):
        LeverEstimatorParams(min_across_N=0.0)
    with pytest.raises(ParameterError, match="tool_length"):
        LeverEstimator(-0.1, 2000.0)

"""Gravity and zero-drift compensation, Eq. (22)–(27), and the least-squares identification.

Synthetic readings are built here from the model written out independently of the library:
f = f0 + R_world_sensorᵀ [0, 0, −G], tau = tau0 + r × (that), plus Gaussian noise.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from comanip._typing import FloatArray
from comanip.compensation import compensate, gravity_wrench, wrench_to_world
from comanip.errors import NotIdentifiableError, ParameterError, ShapeError
from comanip.identification import Identification, identify, identify_offsets
from comanip.least_squares import DEFAULT_MAX_CONDITION
from comanip.mount_rotation import mount_rotation
from comanip.tool import rpy_to_matrix
from comanip.tool_params import ToolParams

E_Z = np.array([0.0, 0.0, 1.0])
SIGMA_F = 0.05  # [N], force noise of one component
SIGMA_T = 0.003  # [N·m], torque noise of one component
# A 1.5 kg probe, centre of mass 8 cm out along the sensor's Z axis, offsets of a few N.
TRUE = ToolParams(
    G=15.0,
    r=np.array([0.012, -0.021, 0.083]),
    f0=np.array([1.3, -0.7, 2.1]),
    tau0=np.array([0.05, -0.03, 0.02]),
)


def quaternion_to_matrix(q: FloatArray) -> FloatArray:
    """Rotation of unit quaternion(s) (w, x, y, z), shape (..., 4) -> (..., 3, 3)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    R: FloatArray = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )
    return R


def random_rotations(rng: np.random.Generator, n: int) -> FloatArray:
    """Uniform on SO(3): normalised Gaussian quaternions are uniform on the 3-sphere."""
    return quaternion_to_matrix(rng.normal(size=(n, 4)))


def axis_rotation(axis: FloatArray, angle: float) -> FloatArray:
    """Rodrigues: rotation by ``angle`` [rad] about unit ``axis``."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    R: FloatArray = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
    return R


def readings(
    R: FloatArray,
    p: ToolParams,
    rng: np.random.Generator | None = None,
    sigma_f: float | FloatArray = 0.0,
    sigma_t: float | FloatArray = 0.0,
) -> FloatArray:
    """Raw readings without contact, Eq. (22)–(26), with optional white noise per axis."""
    f_g = np.einsum("nji,j->ni", R, np.array([0.0, 0.0, -p.G]))  # R_world_sensorᵀ f_world
    W = np.hstack([p.f0 + f_g, p.tau0 + np.cross(p.r, f_g)])
    if rng is not None:
        W = W + rng.normal(size=W.shape) * np.concatenate(
            [np.broadcast_to(sigma_f, 3), np.broadcast_to(sigma_t, 3)]
        )
    return W


def regressor_covariances(R: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(AᵀA)⁻¹ of the force rows [I, −u] (f0, G) and torque rows [I, [u]×] (tau0, G r)."""
    A_f, A_t = [], []
    for R_i in R:
        u = R_i.T @ E_Z
        A_f.append(np.hstack([np.eye(3), -u[:, None]]))
        A_t.append(np.hstack([np.eye(3), np.cross(u, np.eye(3)).T]))  # column j: u × e_j
    A_f_arr, A_t_arr = np.vstack(A_f), np.vstack(A_t)
    return np.linalg.inv(A_f_arr.T @ A_f_arr), np.linalg.inv(A_t_arr.T @ A_t_arr)


# --- identification: recovery ----------------------------------------------------------------


def test_noiseless_readings_are_recovered_exactly() -> None:
    R = random_rotations(np.random.default_rng(1), 12)
    params, residuals = identify(R, readings(R, TRUE))
    assert abs(params.G - TRUE.G) < 1e-9
    np.testing.assert_allclose(params.r, TRUE.r, atol=1e-9)
    np.testing.assert_allclose(params.f0, TRUE.f0, atol=1e-9)
    np.testing.assert_allclose(params.tau0, TRUE.tau0, atol=1e-9)
    assert residuals.r_identified
    assert residuals.n_poses == 12
    assert residuals.max_abs_force < 1e-12 and residuals.max_abs_torque < 1e-12


def test_noisy_recovery_is_within_the_predicted_standard_errors() -> None:
    rng = np.random.default_rng(2)
    n = 20
    R = random_rotations(rng, n)
    result = identify(R, readings(R, TRUE, rng, SIGMA_F, SIGMA_T))
    assert isinstance(result, Identification)
    params = result.params
    cov_f, cov_t = regressor_covariances(R)
    se_f = SIGMA_F * np.sqrt(np.diag(cov_f))  # (f0, G), ≈ σ/√N each for well-spread poses
    se_t = SIGMA_T * np.sqrt(np.diag(cov_t))  # (tau0, G r)
    assert np.all(se_f < 2.5 * SIGMA_F / math.sqrt(n))  # the poses are well spread
    # The brief's physical tolerances, and the sharper 4-standard-error ones.
    assert abs(params.G - TRUE.G) < 0.01 * TRUE.G
    assert abs(params.G - TRUE.G) < 4 * se_f[3]
    assert np.max(np.abs(params.r - TRUE.r)) < 1e-3
    np.testing.assert_array_less(np.abs(params.r - TRUE.r), 4 * se_t[3:] / TRUE.G + 1e-6)
    np.testing.assert_array_less(np.abs(params.f0 - TRUE.f0), 4 * se_f[:3])
    np.testing.assert_array_less(np.abs(params.tau0 - TRUE.tau0), 4 * se_t[:3])
    assert result.r_identified


def test_r_matches_the_route_through_the_estimated_gravity_force() -> None:
    # tau = tau0 − [f̂_g]× r with f̂_g = −Ĝ u solved directly for (tau0, r): same r as m / Ĝ.
    rng = np.random.default_rng(3)
    R = random_rotations(rng, 15)
    W = readings(R, TRUE, rng, SIGMA_F, SIGMA_T)
    params, _ = identify(R, W)
    rows = []
    for R_i in R:
        f_g = -params.G * (R_i.T @ E_Z)
        rows.append(np.hstack([np.eye(3), -np.cross(f_g, np.eye(3)).T]))  # −[f_g]×
    x, *_ = np.linalg.lstsq(np.vstack(rows), W[:, 3:].ravel(), rcond=None)
    np.testing.assert_allclose(params.r, x[3:], rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(params.tau0, x[:3], rtol=1e-10, atol=1e-13)


def test_residual_rms_matches_the_injected_noise_per_axis() -> None:
    # The noise of the paper's experiment 1 (RMS 0.02, 0.03, 0.08 N; 0.003, 0.001, 0.001 N·m).
    # With N = 300 the RMS of one axis has a relative spread of 1/√(2N) ≈ 4 %: ±15 % is 3.7 σ.
    rng = np.random.default_rng(4)
    sigma_f, sigma_t = np.array([0.02, 0.03, 0.08]), np.array([0.003, 0.001, 0.001])
    R = random_rotations(rng, 300)
    _, residuals = identify(R, readings(R, TRUE, rng, sigma_f, sigma_t))
    np.testing.assert_array_less(0.85 * sigma_f, residuals.rms_force)
    np.testing.assert_array_less(residuals.rms_force, 1.15 * sigma_f)
    np.testing.assert_array_less(0.85 * sigma_t, residuals.rms_torque)
    np.testing.assert_array_less(residuals.rms_torque, 1.15 * sigma_t)
    # Pooled noise estimates: √(mean σ²) over the three axes.
    assert residuals.sigma_force == pytest.approx(math.sqrt(np.mean(sigma_f**2)), rel=0.1)
    assert residuals.sigma_torque == pytest.approx(math.sqrt(np.mean(sigma_t**2)), rel=0.1)
    # Gaussian maximum over 900 samples of the largest-σ axis: below 5 σ.
    assert residuals.max_abs_force < 5 * sigma_f.max()


def test_monte_carlo_spread_of_g_matches_the_least_squares_prediction() -> None:
    # Fixed poses, 200 noise draws. The sample standard deviation of 200 draws has a relative
    # spread of 1/√(2·199) ≈ 5 %, so 20 % is a 4 σ bound; the mean error is bounded by 4 SE/√200.
    rng = np.random.default_rng(5)
    n, trials = 15, 200
    R = random_rotations(rng, n)
    cov_f, _ = regressor_covariances(R)
    se_G = SIGMA_F * math.sqrt(cov_f[3, 3])
    G_err, r_err, std_G, std_r = [], [], [], []
    for _ in range(trials):
        params, residuals = identify(R, readings(R, TRUE, rng, SIGMA_F, SIGMA_T))
        G_err.append(params.G - TRUE.G)
        r_err.append(params.r - TRUE.r)
        std_G.append(residuals.std_G)
        std_r.append(residuals.std_r)
    G_err_arr = np.array(G_err)
    assert abs(G_err_arr.mean()) < 4 * se_G / math.sqrt(trials)
    assert G_err_arr.std(ddof=1) == pytest.approx(se_G, rel=0.2)
    # The reported standard error (from the residuals) agrees with the true one on average ...
    assert np.mean(std_G) == pytest.approx(se_G, rel=0.1)
    # ... and |error| < 2 std holds for ~95 % of the fits (binomial spread 1.5 %).
    assert 0.90 < np.mean(np.abs(G_err_arr) < 2 * np.array(std_G)) < 0.99
    # The delta-method standard error of r matches the spread of r.
    np.testing.assert_allclose(np.std(r_err, axis=0, ddof=1), np.mean(std_r, axis=0), rtol=0.25)


def test_noise_variance_estimate_is_unbiased_with_few_poses() -> None:
    # E[RSS / (3N − p)] = σ² with p = 4 (force) and 6 (torque) unknowns. With N = 4 poses the
    # mean over 300 fits has a relative spread of √(2/dof)/√300 ≤ 3.4 %, so ±12 % is > 3.5 σ,
    # while dividing by 3N instead would be off by 3N/(3N − p) = 1.5 and 2.
    rng = np.random.default_rng(22)
    R = random_rotations(rng, 4)
    var_f, var_t = [], []
    for _ in range(300):
        _, residuals = identify(R, readings(R, TRUE, rng, SIGMA_F, SIGMA_T))
        var_f.append(residuals.sigma_force**2)
        var_t.append(residuals.sigma_torque**2)
    assert np.mean(var_f) == pytest.approx(SIGMA_F**2, rel=0.12)
    assert np.mean(var_t) == pytest.approx(SIGMA_T**2, rel=0.12)


def test_rotation_about_one_horizontal_axis_determines_everything() -> None:
    # Gravity directions on a great circle: three distinct ones suffice, and r along the axis
    # is found from the torque r_x e_x × f_g it makes about the perpendicular axes.
    angles = np.radians([-60.0, -20.0, 15.0, 40.0, 70.0])
    R = np.array([axis_rotation(np.array([1.0, 0.0, 0.0]), a) for a in angles])
    params, _ = identify(R, readings(R, TRUE))
    np.testing.assert_allclose(params.r, TRUE.r, atol=1e-9)
    np.testing.assert_allclose(params.f0, TRUE.f0, atol=1e-9)
    assert abs(params.G - TRUE.G) < 1e-9


@pytest.mark.parametrize("alpha_deg", [5.0, 30.0, 60.0])
def test_force_condition_number_of_a_cone_of_tilts_is_cot_half_angle(alpha_deg: float) -> None:
    # u_k = Rz(φ_k) Ry(α) e_z, evenly spaced φ: AᵀA has eigenvalues N, N, N(1 ± cos α).
    alpha = math.radians(alpha_deg)
    R = np.array(
        [
            (axis_rotation(E_Z, phi) @ axis_rotation(np.array([0.0, 1.0, 0.0]), alpha)).T
            for phi in np.linspace(0.0, 2 * math.pi, 8, endpoint=False)
        ]
    )
    _, residuals = identify(R, readings(R, TRUE))
    assert residuals.condition_force == pytest.approx(1 / math.tan(alpha / 2), rel=1e-9)


def test_tilts_too_small_for_the_condition_threshold_are_rejected() -> None:
    # cot(0.25°) = 229 > 100: poses within 0.5° of each other.
    alpha = math.radians(0.5)
    R = np.array(
        [
            (axis_rotation(E_Z, phi) @ axis_rotation(np.array([0.0, 1.0, 0.0]), alpha)).T
            for phi in np.linspace(0.0, 2 * math.pi, 8, endpoint=False)
        ]
    )
    assert 1 / math.tan(alpha / 2) > DEFAULT_MAX_CONDITION
    with pytest.raises(NotIdentifiableError, match=r"within 0\.5°"):
        identify(R, readings(R, TRUE))
    identify(R, readings(R, TRUE), max_condition=1e3)  # a looser threshold accepts them


# --- identification: what cannot be determined -----------------------------------------------


def test_two_poses_are_not_enough() -> None:
    R = random_rotations(np.random.default_rng(6), 2)
    with pytest.raises(NotIdentifiableError, match="at least 3 poses"):
        identify(R, readings(R, TRUE))


def test_many_copies_of_one_orientation_cannot_separate_g_from_f0() -> None:
    rng = np.random.default_rng(7)
    R = np.repeat(random_rotations(rng, 1), 30, axis=0)
    with pytest.raises(NotIdentifiableError, match=r"separate the weight G from the force offset"):
        identify(R, readings(R, TRUE, rng, SIGMA_F, SIGMA_T))


def test_rotations_about_the_vertical_axis_only_cannot_separate_g_from_f0() -> None:
    rng = np.random.default_rng(8)
    R0 = random_rotations(rng, 1)[0]
    R = np.array([axis_rotation(E_Z, a) @ R0 for a in np.linspace(0, 2 * math.pi, 24)])
    with pytest.raises(NotIdentifiableError, match="vertical world axis") as info:
        identify(R, readings(R, TRUE, rng, SIGMA_F, SIGMA_T))
    u = R0.T @ E_Z
    reported = np.array(
        [float(x) for x in re.findall(r"u ≈ \[(.*?)\]", str(info.value))[0].split(",")]
    )
    np.testing.assert_allclose(reported, u, atol=1e-3)


@pytest.mark.parametrize("flip", [True, False])
def test_two_orientations_leave_r_along_their_gravity_line_undetermined(flip: bool) -> None:
    rng = np.random.default_rng(9)
    R_a = random_rotations(rng, 1)[0]
    # A flip by 180° about a horizontal axis sends u to −u; otherwise a generic second pose.
    R_b = (
        axis_rotation(np.array([1.0, 1.0, 0.0]), math.pi) @ R_a
        if flip
        else random_rotations(rng, 1)[0]
    )
    R = np.array([R_a, R_b] * 10)
    with pytest.raises(NotIdentifiableError, match="centre of mass r along d") as info:
        identify(R, readings(R, TRUE, rng, SIGMA_F, SIGMA_T))
    d = np.array([float(x) for x in re.findall(r"d ≈ \[(.*?)\]", str(info.value))[0].split(",")])
    line = R_a.T @ E_Z - R_b.T @ E_Z
    assert abs(d @ line) / np.linalg.norm(line) == pytest.approx(1.0, abs=2e-3)


def test_a_negative_weight_points_to_a_convention_error() -> None:
    R = random_rotations(np.random.default_rng(10), 10)
    W = readings(R, TRUE)
    W_reaction = np.hstack([2 * TRUE.f0 - W[:, :3], 2 * TRUE.tau0 - W[:, 3:]])  # gravity flipped
    with pytest.raises(NotIdentifiableError, match="negative weight"):
        identify(R, W_reaction)


def test_transposed_rotations_show_up_as_large_residuals() -> None:
    # Passing R_sensor_world for R_world_sensor: the fit is poor, and the residuals say so.
    rng = np.random.default_rng(11)
    R = random_rotations(rng, 30)
    _, residuals = identify(np.swapaxes(R, 1, 2), readings(R, TRUE, rng, SIGMA_F, SIGMA_T))
    assert residuals.sigma_force > 20 * SIGMA_F


# --- massless tool, offsets only --------------------------------------------------------------


def test_massless_tool_gives_offsets_and_reports_r_undetermined() -> None:
    rng = np.random.default_rng(12)
    n = 40
    R = random_rotations(rng, n)
    light = ToolParams.offsets_only(TRUE.f0, TRUE.tau0)
    params, residuals = identify(R, readings(R, light, rng, SIGMA_F, SIGMA_T))
    assert not residuals.r_identified
    np.testing.assert_array_equal(params.r, np.zeros(3))
    assert np.all(np.isinf(residuals.std_r))
    assert 0.0 <= params.G < 4 * residuals.std_G
    cov_f, _ = regressor_covariances(R)
    np.testing.assert_array_less(
        np.abs(params.f0 - TRUE.f0), 4 * SIGMA_F * np.sqrt(np.diag(cov_f))[:3]
    )
    np.testing.assert_array_less(np.abs(params.tau0 - TRUE.tau0), 4 * SIGMA_T / math.sqrt(n))


def test_massless_tool_without_noise_is_exact() -> None:
    R = random_rotations(np.random.default_rng(13), 10)
    light = ToolParams.offsets_only(TRUE.f0, TRUE.tau0)
    params, residuals = identify(R, readings(R, light))
    assert not residuals.r_identified
    assert params.G < 1e-12
    np.testing.assert_allclose(params.f0, TRUE.f0, atol=1e-12)
    np.testing.assert_allclose(params.tau0, TRUE.tau0, atol=1e-12)


def test_identify_offsets_is_the_mean_reading() -> None:
    rng = np.random.default_rng(14)
    n = 400
    W = np.hstack(
        [TRUE.f0 + SIGMA_F * rng.normal(size=(n, 3)), TRUE.tau0 + SIGMA_T * rng.normal(size=(n, 3))]
    )
    params, residuals = identify_offsets(W)
    np.testing.assert_array_equal(params.f0, W[:, :3].mean(axis=0))
    np.testing.assert_array_equal(params.tau0, W[:, 3:].mean(axis=0))
    assert params.G == 0.0 and not np.any(params.r)
    assert residuals.sigma_force == pytest.approx(SIGMA_F, rel=0.1)
    np.testing.assert_allclose(residuals.std_f0, SIGMA_F / math.sqrt(n), rtol=0.1)
    np.testing.assert_array_less(np.abs(params.f0 - TRUE.f0), 4 * SIGMA_F / math.sqrt(n))
    with pytest.raises(NotIdentifiableError):
        identify_offsets(W[:1])


# --- the model: gravity_wrench, compensate, wrench_to_world -----------------------------------


def test_gravity_wrench_closed_form_for_upright_and_upside_down_sensor() -> None:
    G, (rx, ry, _) = TRUE.G, TRUE.r
    # Sensor axes = world axes: f = [0, 0, −G], tau = r × f = [−G r_y, G r_x, 0].
    np.testing.assert_allclose(gravity_wrench(np.eye(3), TRUE), [0, 0, -G, -G * ry, G * rx, 0])
    # Upside down (180° about X): the weight pulls along +Z of the sensor.
    flipped = axis_rotation(np.array([1.0, 0.0, 0.0]), math.pi)
    np.testing.assert_allclose(
        gravity_wrench(flipped, TRUE), [0, 0, G, G * ry, -G * rx, 0], atol=1e-12
    )


def test_gravity_wrench_is_the_weight_at_the_centre_of_mass_for_any_pose() -> None:
    R = random_rotations(np.random.default_rng(15), 50)
    wrench = gravity_wrench(R, TRUE)
    np.testing.assert_allclose(np.linalg.norm(wrench[:, :3], axis=1), TRUE.G)
    np.testing.assert_allclose(wrench[:, 3:], np.cross(TRUE.r, wrench[:, :3]), atol=1e-12)
    world = wrench_to_world(wrench, R)
    np.testing.assert_allclose(world[:, :3], np.tile([0.0, 0.0, -TRUE.G], (50, 1)), atol=1e-12)
    # In world axes the torque is the world lever arm R r crossed with the world weight.
    np.testing.assert_allclose(world[:, 3:], np.cross(R @ TRUE.r, world[:, :3]), atol=1e-12)


def test_compensate_returns_the_contact_wrench() -> None:
    rng = np.random.default_rng(16)
    R = random_rotations(rng, 25)
    contact = rng.normal(size=(25, 6)) * [5, 5, 10, 0.2, 0.2, 0.05]
    raw = readings(R, TRUE) + contact
    for R_i, raw_i, c_i in zip(R, raw, contact, strict=True):
        np.testing.assert_allclose(compensate(raw_i, R_i, TRUE), c_i, atol=1e-12)
    np.testing.assert_allclose(compensate(raw, R, TRUE), contact, atol=1e-12)  # batched
    # No contact, noisy readings, identified parameters: the compensated wrench is the noise.
    W = readings(R, TRUE, rng, SIGMA_F, SIGMA_T)
    params, _ = identify(R, W)
    assert np.max(np.abs(compensate(W, R, params)[:, :3])) < 5 * SIGMA_F


def test_offsets_only_removes_the_offsets_in_every_pose() -> None:
    R = random_rotations(np.random.default_rng(17), 5)
    p = ToolParams.offsets_only(TRUE.f0, TRUE.tau0)
    raw = np.tile(np.arange(6.0), (5, 1))
    np.testing.assert_allclose(compensate(raw, R, p), raw - p.offset_wrench)
    np.testing.assert_array_equal(gravity_wrench(R, p), np.zeros((5, 6)))


def test_wrench_to_world_rotates_force_and_torque() -> None:
    R_world_sensor = axis_rotation(E_Z, math.pi / 2)  # sensor X is world Y
    w = np.array([1.0, 0.0, 0.0, 0.0, 2.0, 3.0])
    np.testing.assert_allclose(wrench_to_world(w, R_world_sensor), [0, 1, 0, -2, 0, 3], atol=1e-15)
    R = random_rotations(np.random.default_rng(18), 7)
    W = np.random.default_rng(19).normal(size=(7, 6))
    batched = wrench_to_world(W, R)
    for i in range(7):
        np.testing.assert_allclose(batched[i], wrench_to_world(W[i], R[i]))
        # Rotations keep lengths.
        assert np.linalg.norm(batched[i, :3]) == pytest.approx(np.linalg.norm(W[i, :3]))


unit_quaternions = st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=4, max_size=4).filter(
    lambda q: np.linalg.norm(q) > 0.1
)
finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(q=unit_quaternions, wrench=st.lists(finite, min_size=6, max_size=6))
def test_compensate_of_finite_inputs_is_finite(q: list[float], wrench: list[float]) -> None:
    out = compensate(np.array(wrench), quaternion_to_matrix(np.array(q)), TRUE)
    assert out.shape == (6,) and np.all(np.isfinite(out))


@settings(max_examples=200, deadline=None, derandomize=True)
@given(q=unit_quaternions, contact=st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6))
def test_compensate_inverts_the_model_for_any_pose(q: list[float], contact: list[float]) -> None:
    R = quaternion_to_matrix(np.array(q))
    raw = readings(R[None], TRUE)[0] + contact
    np.testing.assert_allclose(compensate(raw, R, TRUE), contact, atol=1e-9)


# --- ToolParams and input validation ----------------------------------------------------------


def test_tool_params_round_trip_through_a_json_file() -> None:
    text = json.dumps(TRUE.to_dict())
    data = json.loads(text)
    assert isinstance(data["G"], float) and all(isinstance(x, float) for x in data["r"])
    assert ToolParams.from_dict(data) == TRUE
    assert hash(ToolParams.from_dict(data)) == hash(TRUE)
    assert ToolParams.from_dict({**data, "G": 1.0}) != TRUE
    with pytest.raises(ParameterError, match="missing"):
        ToolParams.from_dict({k: v for k, v in data.items() if k != "tau0"})
    with pytest.raises(ParameterError, match="unknown"):
        ToolParams.from_dict({**data, "mass": 1.5})
    with pytest.raises(ShapeError):
        ToolParams.from_dict({**data, "r": [0.0, 0.0]})


def test_tool_params_validate_and_are_immutable() -> None:
    with pytest.raises(ParameterError, match=">= 0"):
        ToolParams(G=-1.0, r=np.zeros(3), f0=np.zeros(3), tau0=np.zeros(3))
    with pytest.raises(ShapeError):
        ToolParams(G=math.nan, r=np.zeros(3), f0=np.zeros(3), tau0=np.zeros(3))
    with pytest.raises(ShapeError):
        ToolParams(G=1.0, r=np.zeros(2), f0=np.zeros(3), tau0=np.zeros(3))
    r = np.array([0.0, 0.0, 0.1])
    p = ToolParams(G=1.0, r=r, f0=np.zeros(3), tau0=np.zeros(3))
    r[2] = 5.0  # the caller's array is copied
    assert p.r[2] == 0.1
    with pytest.raises(ValueError, match="read-only"):
        p.r[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.G = 2.0  # type: ignore[misc]


def test_bad_inputs_raise_shape_error() -> None:
    R = random_rotations(np.random.default_rng(20), 5)
    W = readings(R, TRUE)
    with pytest.raises(ShapeError):
        identify(R, W[:, :5])
    with pytest.raises(ShapeError, match="one entry per pose"):
        identify(R, W[:4])
    W_nan = W.copy()
    W_nan[2, 1] = math.nan
    with pytest.raises(ShapeError, match="NaN"):
        identify(R, W_nan)
    with pytest.raises(ShapeError, match="not a rotation"):
        identify(R * 1.01, W)
    with pytest.raises(ShapeError, match="reflection"):
        identify(R @ np.diag([1.0, 1.0, -1.0]), W)
    with pytest.raises(ShapeError):
        compensate(np.zeros(7), np.eye(3), TRUE)
    with pytest.raises(ShapeError, match="NaN"):
        compensate([0, 0, 0, 0, 0, math.inf], np.eye(3), TRUE)
    with pytest.raises(ShapeError, match="NaN"):
        compensate(np.zeros(6), np.full((3, 3), math.nan), TRUE)
    with pytest.raises(ShapeError, match="not a rotation"):
        compensate(np.zeros(6), np.eye(3) * (1 + 2e-6), TRUE)
    with pytest.raises(ShapeError, match="reflection"):
        compensate(np.zeros(6), -np.eye(3), TRUE)
    with pytest.raises(ShapeError):
        compensate(np.zeros((3, 6)), R, TRUE)  # batch sizes differ
    with pytest.raises(ShapeError):
        compensate("not a wrench", np.eye(3), TRUE)
    with pytest.raises(ShapeError, match="not a rotation"):
        gravity_wrench(R * 2.0, TRUE)


def test_bad_options_raise_parameter_error() -> None:
    R = random_rotations(np.random.default_rng(21), 5)
    W = readings(R, TRUE)
    with pytest.raises(ParameterError, match="min_poses"):
        identify(R, W, min_poses=2)
    with pytest.raises(NotIdentifiableError, match="at least 6 poses"):
        identify(R, W, min_poses=6)
    with pytest.raises(ParameterError, match="max_condition"):
        identify(R, W, max_condition=1.0)
    with pytest.raises(ParameterError, match="min_weight_snr"):
        identify(R, W, min_weight_snr=-1.0)


def test_spring_sag_is_identified_when_the_compliance_is_known() -> None:
    """A load on a spring along z sags by c G (1 + u_z): a rigid fit leaves that torque in its
    residuals, the spring-aware fit removes it down to the noise."""
    rng = np.random.default_rng(77)
    c = 1.0 / 2000.0  # k_s = 2000 N/m
    true = ToolParams(
        G=3.92,
        r=np.array([0.001, -0.002, 0.07]),
        f0=np.array([0.8, -0.5, 1.2]),
        tau0=np.array([0.02, -0.015, 0.01]),
        spring_compliance=c,
    )
    rotations = random_rotations(rng, 40)
    sigma_t = 1e-5
    wrenches = np.array([gravity_wrench(R, true) + true.offset_wrench for R in rotations])
    wrenches[:, 3:] += rng.normal(0.0, sigma_t, size=(40, 3))
    rigid = identify(rotations, wrenches)
    aware = identify(rotations, wrenches, spring_compliance=c)
    assert np.max(rigid.residuals.rms_torque) > 10 * sigma_t
    assert np.max(aware.residuals.rms_torque) < 1.5 * sigma_t
    np.testing.assert_allclose(aware.params.r, true.r, atol=1e-5)
    assert aware.params.spring_compliance == c
    comp = compensate(wrenches, rotations, aware.params)
    assert np.max(np.abs(comp[:, 3:])) < 6 * sigma_t
    assert ToolParams.from_dict(aware.params.to_dict()) == aware.params


def test_a_push_along_the_spring_moves_the_loads_centre_of_mass_in_the_torque() -> None:
    """A contact pushing the tool p [N] toward the sensor compresses its spring by c p and
    moves its centre of mass by that along −z: the weight's torque about the origin changes
    by (−c p ẑ) × f_g. Compensation takes it out: the contact torque is the contact's own."""
    c, G = 1.0 / 2000.0, 4.0
    params = ToolParams(
        G=G, r=np.array([0.0, 0.0, 0.07]), f0=np.zeros(3), tau0=np.zeros(3), spring_compliance=c
    )
    R = rpy_to_matrix((0.3, -0.2, 0.0))  # tilted: the weight has a part across the axis
    up = R[2, :]
    d = 0.147
    f_contact = np.array([0.8, -0.5, -6.0])  # pushes the tool toward the sensor (−z)
    push = -f_contact[2]
    f_g = -G * up
    com = np.array([0.0, 0.0, 0.07]) - c * (G * (1.0 + up[2]) + push) * np.array([0, 0, 1.0])
    reading = np.concatenate(
        [f_g + f_contact, np.cross(com, f_g) + np.cross([0.0, 0.0, d], f_contact)]
    )
    out = compensate(reading, R, params)
    np.testing.assert_allclose(out[:3], f_contact, atol=1e-12)
    np.testing.assert_allclose(out[3:], np.cross([0.0, 0.0, d], f_contact), atol=1e-12)


def test_a_sensor_mounted_off_its_description_is_found_and_compensated() -> None:
    """A sensor turned 1.2° off its drawing feels the weight along R_mountᵀ u: the fit without
    the mounting leaves a residual far above the noise; with it (Wahba by Gauss–Newton) the
    rotation is found within its noise (σ_f / G = 0.43° a reading, 40 readings: a standard error
    of about 0.1°, the rotation about the mean gravity direction the least determined) and the
    residual is the noise's."""
    rng = np.random.default_rng(7)
    R_err = pin.exp3(np.radians([0.8, -0.6, 0.7]))
    truth = ToolParams(
        G=4.0,
        r=np.array([0.001, -0.001, 0.07]),
        f0=np.array([0.8, -0.5, 1.2]),
        tau0=np.array([0.02, -0.01, 0.01]),
        mount_rotation=pin.log3(R_err),
    )
    rotations = np.array([pin.exp3(rng.normal(size=3) * 0.5) for _ in range(40)])
    sigma = np.array([0.03] * 3 + [0.0007] * 3)
    wrenches = gravity_wrench(rotations, truth) + truth.offset_wrench
    wrenches = wrenches + rng.normal(size=wrenches.shape) * sigma
    plain = identify(rotations, wrenches)
    found = identify(rotations, wrenches, estimate_mount=True)
    error = pin.log3(pin.exp3(found.params.mount_rotation).T @ R_err)
    assert np.degrees(np.linalg.norm(error)) < 0.35  # of 1.2°
    assert np.max(plain.residuals.rms_torque / sigma[3:]) > 2.0
    assert np.max(found.residuals.rms_force / sigma[:3]) < 1.2
    assert np.max(found.residuals.rms_torque / sigma[3:]) < 1.2
    assert abs(found.params.G - 4.0) < 3 * found.residuals.std_G
    # The file round trip keeps it; compensation with it leaves only the noise.
    again = ToolParams.from_dict(found.params.to_dict())
    assert again == found.params
    rest = compensate(wrenches, rotations, again)
    assert np.max(np.sqrt(np.mean(rest**2, axis=0)) / sigma) < 1.2


def test_the_mounting_is_not_identified_from_one_gravity_direction() -> None:
    rotations = np.array([np.eye(3)] * 5)
    wrenches = np.tile([0.0, 0.0, -4.0, 0.0, 0.0, 0.0], (5, 1))
    # The plain fit's own refusal comes first: it says which poses to add.
    with pytest.raises(NotIdentifiableError, match="cannot separate the weight"):
        identify(rotations, wrenches, estimate_mount=True)
    # Alone, one gravity direction leaves the turn about it undetermined (Wahba needs two).
    with pytest.raises(NotIdentifiableError, match="mounting rotation"):
        mount_rotation(rotations, wrenches[:, :3])

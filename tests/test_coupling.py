"""identify(..., estimate_coupling=True): a sensor's gain errors and cross-talk on its own load."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from comanip._typing import FloatArray
from comanip.compensation import compensate, gravity_wrench
from comanip.errors import NotIdentifiableError, ShapeError
from comanip.identification import identify
from comanip.tool_params import ToolParams

# A 0.4 kg tool 7 cm out along the sensor's z, offsets of a lab sensor (experiment 1's tool).
TRUE = ToolParams(
    G=3.94,
    r=np.array([0.001, -0.0003, 0.067]),
    f0=np.array([-0.84, -0.48, -0.72]),
    tau0=np.array([0.089, 0.041, -0.073]),
)
SIGMA = np.array([0.03] * 3 + [0.00064] * 3)


def tilted(rng: np.random.Generator, n: int, max_tilt_deg: float) -> FloatArray:
    """Rotations tilting the sensor (z down, as on the arm) by up to ``max_tilt_deg``."""
    down = pin.exp3(np.array([math.pi, 0.0, 0.0]))
    out = []
    for _ in range(n):
        axis = np.array([*rng.normal(size=2), 0.0])
        tilt = math.radians(max_tilt_deg) * math.sqrt(rng.uniform())
        spin = rng.uniform(-1.0, 1.0)
        turn = pin.exp3(axis / np.linalg.norm(axis) * tilt) @ down
        out.append(turn @ pin.exp3(np.array([0.0, 0.0, spin])))
    return np.array(out)


def read(R: FloatArray, C: FloatArray, rng: np.random.Generator | None = None) -> FloatArray:
    """Readings C w_g + o of the load at rest, with the sensor's noise if ``rng``."""
    W = gravity_wrench(R, TRUE) @ C.T + TRUE.offset_wrench
    return W if rng is None else W + rng.normal(size=W.shape) * SIGMA


def test_a_torque_gain_error_is_exactly_the_coupling_the_fit_finds() -> None:
    """A gain error ε on τ_y alone: τ_y = −(1 + ε) G (r_z u_x − r_x u_z), not of the form
    −G [r]× u for any r. Noiseless, the plain fit leaves it in its residual; with the coupling
    the whole map is C (−G [I; [r]×]) and the offsets o, to round-off."""
    rng = np.random.default_rng(3)
    R = tilted(rng, 30, 45.0)
    eps = 0.01
    C = np.eye(6)
    C[4, 4] += eps
    W = read(R, C)
    plain = identify(R, W)
    full = identify(R, W, estimate_coupling=True)
    true_map = C @ (-TRUE.G * np.vstack([np.eye(3), pin.skew(TRUE.r)]))
    np.testing.assert_allclose(full.params._gravity_map, true_map, atol=1e-12)
    np.testing.assert_allclose(full.params.offset_wrench, TRUE.offset_wrench, atol=1e-12)
    assert np.max(full.residuals.rms_torque) < 1e-12
    # ε G r_z = 2.6 mN·m of non-skew response, about a third of it left by the best r.
    assert np.max(plain.residuals.rms_torque) > 2e-4
    assert 1.0 < full.residuals.condition_coupling < 100.0


def test_gains_and_cross_talk_are_compensated_to_the_noise_in_new_poses() -> None:
    """A lab sensor's C (gains ±1 %, cross-talk ±0.5 % of full scale, 200 N / 10 N·m): the
    plain fit leaves torque residuals near 2σ in poses it was not fitted in; with the coupling
    they are the noise's."""
    rng = np.random.default_rng(11)
    ranges = np.array([200.0] * 3 + [10.0] * 3)
    C = rng.uniform(-0.005, 0.005, size=(6, 6)) * ranges[:, None] / ranges[None, :]
    np.fill_diagonal(C, 1.0 + np.array([0.006, -0.0098, -0.0009, 0.0012, -0.0099, -0.004]))
    R_fit, R_new = tilted(rng, 400, 45.0), tilted(rng, 200, 45.0)
    W_fit, W_new = read(R_fit, C, rng), read(R_new, C, rng)
    plain = identify(R_fit, W_fit, estimate_mount=True)
    full = identify(R_fit, W_fit, estimate_mount=True, estimate_coupling=True)
    rms_plain = np.sqrt(np.mean(compensate(W_new, R_new, plain.params) ** 2, axis=0)) / SIGMA
    rms_full = np.sqrt(np.mean(compensate(W_new, R_new, full.params) ** 2, axis=0)) / SIGMA
    assert np.max(rms_plain[3:]) > 1.7
    assert np.max(rms_full) < 1.15
    assert full.residuals.sigma_torque == pytest.approx(SIGMA[3], rel=0.1)


def test_poses_on_one_cone_cannot_tell_the_coupling_from_the_offsets() -> None:
    """All gravity directions at 45° from the sensor's z: u_z is the same in every pose, so an
    offset and a response to u_z read the same. Refused, naming the axis and the tilt; the
    start pose (a second tilt, 0°) makes it identifiable."""
    down = pin.exp3(np.array([math.pi, 0.0, 0.0]))
    cone = np.array(
        [
            pin.exp3(math.radians(45.0) * np.array([math.cos(p), math.sin(p), 0.0])) @ down
            for p in np.linspace(0.0, 2 * math.pi, 8, endpoint=False)
        ]
    )
    W = read(cone, np.eye(6))
    identify(cone, W)  # the physical fit needs no second tilt
    with pytest.raises(NotIdentifiableError, match=r"one cone .* a ≈ \[[+-]0\.000, [+-]0\.000, "):
        identify(cone, W, estimate_coupling=True)
    with pytest.raises(NotIdentifiableError, match=r"at 45° from it"):
        identify(cone, W, estimate_coupling=True)
    with_start = np.concatenate([cone, down[None]])
    fit = identify(with_start, read(with_start, np.eye(6)), estimate_coupling=True)
    np.testing.assert_allclose(fit.params.coupling, 0.0, atol=1e-12)


def test_the_coupling_round_trips_and_is_left_out_of_files_without_it() -> None:
    coupled = ToolParams(
        G=TRUE.G,
        r=TRUE.r,
        f0=TRUE.f0,
        tau0=TRUE.tau0,
        coupling=np.arange(18.0).reshape(6, 3) * 1e-3,
    )
    again = ToolParams.from_dict(coupled.to_dict())
    assert again == coupled and again != TRUE
    assert "coupling" not in TRUE.to_dict()
    np.testing.assert_array_equal(ToolParams.from_dict(TRUE.to_dict()).coupling, np.zeros((6, 3)))
    u = np.array([0.0, 0.6, -0.8])
    R = np.eye(3)
    R[2] = u  # only the bottom row matters; complete it to a rotation
    R[0] = np.array([1.0, 0.0, 0.0])
    R[1] = np.cross(R[2], R[0])
    expected = gravity_wrench(R, TRUE) + coupled.coupling @ u
    np.testing.assert_allclose(gravity_wrench(R, coupled), expected, atol=1e-15)
    with pytest.raises(ShapeError):
        ToolParams(G=1.0, r=TRUE.r, f0=TRUE.f0, tau0=TRUE.tau0, coupling=np.zeros((3, 6)))

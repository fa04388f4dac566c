"""Contact-force PD law, Eq. (17)/(32): closed forms, and the compiled speed along n against
Eq. (32) as the paper writes it, with the matrices P_f (Eq. 29) and C_y (Eq. 13, 16)."""

from __future__ import annotations

import numpy as np
import pytest

from comanip import hybrid
from comanip.compliance import robot_compliance, system_compliance
from comanip.errors import ParameterError
from comanip.filters import LowPassFilter
from comanip.force_control import ForceGains, force_velocity

N_UP = np.array([0.0, 0.0, 1.0])  # the surface's normal, out of the surface (toward the tool)
GAINS = ForceGains(K_p=(1.0,) * 6, K_d=(0.0,) * 6)
J_UNIT = np.eye(6)
K_Q = np.full(6, 1000.0)  # with J = I: C_y's force block 1e-3 I (m/s)/N


def test_too_little_force_moves_into_the_surface() -> None:
    v = force_velocity(J_UNIT, K_Q, GAINS, 2.0 * N_UP, np.zeros(3), N_UP, setpoint=6.0)
    # f_c = −2 n (exerted on the surface), f_cd = −6 n: ẏ = 1e-3·(−4 n) m/s.
    np.testing.assert_allclose(v, [0, 0, -4e-3, 0, 0, 0], atol=1e-15)
    v = force_velocity(J_UNIT, K_Q, GAINS, 9.0 * N_UP, np.zeros(3), N_UP, setpoint=6.0)
    np.testing.assert_allclose(v, [0, 0, 3e-3, 0, 0, 0], atol=1e-15)


def test_zero_at_setpoint_and_derivative_term_damps() -> None:
    gains = ForceGains(K_p=(1.0,) * 6, K_d=(0.5,) * 6)
    v = force_velocity(J_UNIT, K_Q, gains, 6.0 * N_UP, np.zeros(3), N_UP, setpoint=6.0)
    np.testing.assert_array_equal(v, 0.0)
    # Force rising at 10 N/s: the D term moves away from the surface (brakes the approach).
    v = force_velocity(J_UNIT, K_Q, gains, 6.0 * N_UP, 10.0 * N_UP, N_UP, setpoint=6.0)
    np.testing.assert_allclose(v[:3], [0, 0, 0.5 * 1e-3 * 10.0])


def test_tangential_force_error_is_projected_out() -> None:
    n = np.array([0.0, np.sin(0.3), np.cos(0.3)])
    friction = np.cross(n, [1.0, 0.0, 0.0])
    v = force_velocity(J_UNIT, K_Q, GAINS, 6.0 * n + 2.0 * friction, np.zeros(3), n, setpoint=6.0)
    np.testing.assert_allclose(np.cross(v[:3], n), 0.0, atol=1e-15)
    np.testing.assert_allclose(v[3:], 0.0)


def test_closed_loop_reaches_the_setpoint_on_a_spring() -> None:
    """A tool on a spring k_s against a rigid plane: the filtered PD loop settles on f_d.

    Along the normal the loop is ḟ = k_s·c·K_p (f_d − f) (D term aside), first order with time
    constant 1/(k_s c K_p); it must settle within 1 % in five time constants and not overshoot
    by more than the filter's lag can explain.
    """
    k_s, dt, f_d = 2000.0, 1e-3, 6.0
    J = np.eye(6)
    K_q = np.full(6, 400.0)  # C_r = I/400 (m/s)/N
    gains = ForceGains(K_p=(0.5,) * 6, K_d=(0.005,) * 6)
    tau = 1.0 / (k_s * (1.0 / 400.0) * 0.5)  # 0.4 s
    filt = LowPassFilter(cutoff_hz=20.0, sample_rate_hz=1.0 / dt, dim=3)
    z = 0.001  # tip 1 mm above the spring's contact: no force yet
    forces = []
    for _ in range(int(5 * tau / dt)):
        f = max(0.0, -z) * k_s
        out = filt.update(f * N_UP)
        v = force_velocity(J, K_q, gains, out.value, out.derivative, N_UP, f_d)
        z += v[2] * dt
        forces.append(f)
    assert forces[-1] == pytest.approx(f_d, rel=0.01)
    assert max(forces) < 1.05 * f_d


def test_the_compiled_speed_is_eq_32_with_its_matrices() -> None:
    """ẏ_fc = P_f [K_p C_y (f_cd − f_c) + K_d C_y (ḟ_cd − ḟ_c)], f_c = −f_t, f_cd = −f_d n,
    with P_f of Eq. (29) and C_y = H J K_q⁻¹ Jᵀ (Eq. 13, 16): random J, K_q, forces, normals;
    equal to round-off (the matrices summed in another order)."""
    rng = np.random.default_rng(32)
    for _ in range(200):
        J = rng.normal(size=(6, 6))
        K_q = rng.uniform(50.0, 150.0, 6)
        gains = ForceGains(K_p=tuple(rng.uniform(0, 2, 6)), K_d=tuple(rng.uniform(0, 0.1, 6)))  # type: ignore[arg-type]
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        f, fdot = rng.normal(size=3) * 5.0, rng.normal(size=3)
        P_f, _ = hybrid.projections(n)
        C_y = system_compliance(robot_compliance(J, K_q))
        error = np.concatenate([-6.0 * n + f, np.zeros(3)])  # f_cd − f_c
        error_rate = np.concatenate([fdot, np.zeros(3)])
        K_p, K_d = np.asarray(gains.K_p), np.asarray(gains.K_d)
        expected = P_f @ (K_p * (C_y @ error) + K_d * (C_y @ error_rate))
        # P_f's angular block is I, but C_y has no angular rows with H linear: ẏ_fc is along n.
        np.testing.assert_allclose(expected[3:], 0.0, atol=1e-15)
        got = force_velocity(J, K_q, gains, f, fdot, n, 6.0)
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)


def test_rejects_bad_setpoint_and_gains() -> None:
    with pytest.raises(ParameterError):
        force_velocity(J_UNIT, K_Q, GAINS, N_UP, N_UP, N_UP, setpoint=-1.0)
    with pytest.raises(ParameterError):
        force_velocity(J_UNIT, -K_Q, GAINS, N_UP, N_UP, N_UP, setpoint=1.0)
    with pytest.raises(ParameterError):
        ForceGains(K_p=(1.0,) * 5, K_d=(0.0,) * 6)  # type: ignore[arg-type]

"""Tests of the experiments' metrics on synthetic signals with closed-form answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from comanip.services.lab.metrics import (
    DEFAULT_CONTACT_FORCE_THRESHOLD_N,
    DEFAULT_MARGIN_IN_M,
    DEFAULT_MARGIN_OUT_M,
    DEFAULT_MOVED_TOLERANCE_M,
    DEFAULT_TURNAROUND_PAD_S,
    CirclePath,
    LinePath,
    boundary_episodes,
    compensation_metrics,
    contact_metrics,
    force_peaks,
    guiding_metrics,
    guiding_window,
    multi_metrics,
    tool_angle_deg,
    turnarounds,
)
from comanip.services.lab.recording import Recording

from comanip.errors import ParameterError, ShapeError
from comanip.regions import Annulus
from comanip.tool_params import ToolParams

RNG_SEED = 20170449
DT = 0.008  # the CB3's 125 Hz
E_Z = np.array([0.0, 0.0, 1.0])


def _times(duration: float) -> np.ndarray:
    return np.arange(round(duration / DT) + 1) * DT


def _tilted_axis(normal: np.ndarray, theta_rad: np.ndarray) -> np.ndarray:
    """Tool axes at angle theta from −normal (rotating toward a fixed perpendicular)."""
    e1 = np.cross(normal, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return -np.outer(np.cos(theta_rad), normal) + np.outer(np.sin(theta_rad), e1)


# ---------------------------------------------------------------------------------------------
# Tool angle


def test_tool_angle_matches_arccos_and_keeps_small_angles() -> None:
    rng = np.random.default_rng(RNG_SEED)
    a = rng.normal(size=(200, 3))
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    expected = np.degrees(
        np.arccos(np.clip(np.sum(a * -n, axis=1) / np.linalg.norm(a, axis=1), -1.0, 1.0))
    )
    np.testing.assert_allclose(tool_angle_deg(a, n), expected, atol=1e-9)
    tiny = 1e-9  # [rad]: arccos would round this to 0
    axis = _tilted_axis(E_Z, np.array([tiny]))
    assert tool_angle_deg(axis, E_Z[None, :])[0] == pytest.approx(math.degrees(tiny), rel=1e-6)


# ---------------------------------------------------------------------------------------------
# Experiment 1


def _params(G: float, shift: float) -> ToolParams:
    return ToolParams(
        G=G,
        r=np.array([0.0, 0.001, 0.07]) + shift,
        f0=np.array([0.8, -0.5, 1.2]) + shift,
        tau0=np.array([0.02, -0.015, 0.01]) + shift,
    )


def test_compensation_rms_of_bias_plus_sine_is_closed_form() -> None:
    n = 1000
    phase = 2.0 * math.pi * np.arange(n) / n * 5  # five whole periods
    bias = np.array([0.01, -0.02, 0.03, 0.001, 0.0, -0.002])
    amplitude = np.array([0.02, 0.01, 0.04, 0.0005, 0.001, 0.0])
    contact = np.tile([1.0, 2.0, 3.0, 0.1, 0.2, 0.3], (n, 1))
    comp = contact + bias + np.outer(np.sin(phase), amplitude)
    true = _params(3.9, 0.0)
    identified = _params(3.95, 0.001)
    m = compensation_metrics(comp, contact, 0.015, 0.0006, identified, true)
    expected = np.sqrt(bias**2 + amplitude**2 / 2.0)
    np.testing.assert_allclose(m["rms_force_N"], expected[:3], rtol=1e-12)
    np.testing.assert_allclose(m["rms_torque_Nm"], expected[3:], rtol=1e-12)
    assert m["max_force_error_N"] == pytest.approx(0.07, rel=1e-6)  # z: 0.03 + 0.04
    assert m["max_torque_error_Nm"] == pytest.approx(0.002, rel=1e-6)
    assert m["n_samples"] == n
    assert m["noise_force_N"] == 0.015
    assert m["G_error_N"] == pytest.approx(0.05)
    np.testing.assert_allclose(m["r_error_m"], [0.001] * 3)
    np.testing.assert_allclose(m["f0_error_N"], [0.001] * 3)
    assert m["identified"] == identified.to_dict()
    assert m["true"] == true.to_dict()


def test_compensation_rms_of_white_noise_is_sigma() -> None:
    rng = np.random.default_rng(RNG_SEED)
    sigma_f, sigma_t = 0.015, 0.0006
    comp = np.hstack([rng.normal(0.0, sigma_f, (20000, 3)), rng.normal(0.0, sigma_t, (20000, 3))])
    m = compensation_metrics(
        comp, np.zeros_like(comp), sigma_f, sigma_t, _params(4, 0), _params(4, 0)
    )
    np.testing.assert_allclose(m["rms_force_N"], sigma_f, rtol=0.02)  # 5σ of the RMS's spread
    np.testing.assert_allclose(m["rms_torque_Nm"], sigma_t, rtol=0.02)


def test_compensation_moving_residuals_are_apart_from_those_at_rest() -> None:
    """At rest a constant bias; while moving an inertial-like sine on top: each set's RMS and
    largest error is its own closed form, and a run with no moving reading reports NaN."""
    n, m_moving = 400, 1600  # the sine peaks on a sample
    bias = np.array([0.01, -0.02, 0.03, 0.001, 0.0, -0.002])
    rest = np.tile(bias, (n, 1))
    phase = 2.0 * math.pi * np.arange(m_moving) / m_moving * 4  # four whole periods
    amplitude = np.array([0.05, 0.0, 0.12, 0.0, 0.004, 0.0])
    moving = bias + np.outer(np.sin(phase), amplitude)
    p = _params(4.0, 0.0)
    m = compensation_metrics(rest, np.zeros_like(rest), 0.015, 0.0006, p, p, moving_comp=moving)
    np.testing.assert_allclose(m["rms_force_N"], np.abs(bias[:3]), rtol=1e-12)
    assert m["max_force_error_N"] == pytest.approx(0.03)
    expected = np.sqrt(bias**2 + amplitude**2 / 2.0)
    assert m["moving_measured"] and m["moving_n_samples"] == m_moving
    np.testing.assert_allclose(m["moving_rms_force_N"], expected[:3], rtol=1e-12)
    np.testing.assert_allclose(m["moving_rms_torque_Nm"], expected[3:], rtol=1e-12)
    assert m["moving_max_force_error_N"] == pytest.approx(0.03 + 0.12, rel=1e-6)
    assert m["moving_max_torque_error_Nm"] == pytest.approx(0.004, rel=1e-6)
    # A true contact while moving is subtracted like the one at rest.
    shifted = compensation_metrics(
        rest,
        np.zeros_like(rest),
        0.015,
        0.0006,
        p,
        p,
        moving_comp=moving + 1.0,
        moving_true_contact=np.ones_like(moving),
    )
    np.testing.assert_allclose(shifted["moving_rms_force_N"], expected[:3], rtol=1e-9)
    none = compensation_metrics(rest, np.zeros_like(rest), 0.015, 0.0006, p, p)
    assert not none["moving_measured"] and none["moving_n_samples"] == 0
    assert all(math.isnan(v) for v in none["moving_rms_force_N"])
    assert math.isnan(none["moving_max_force_error_N"])
    empty = compensation_metrics(
        rest, np.zeros_like(rest), 0.015, 0.0006, p, p, moving_comp=np.zeros((0, 6))
    )
    assert not empty["moving_measured"]


def test_compensation_rejects_bad_inputs() -> None:
    p = _params(4.0, 0.0)
    with pytest.raises(ParameterError, match="no samples"):
        compensation_metrics(np.zeros((0, 6)), np.zeros((0, 6)), 0.01, 0.001, p, p)
    with pytest.raises(ShapeError):
        compensation_metrics(np.zeros((5, 5)), np.zeros((5, 5)), 0.01, 0.001, p, p)
    with pytest.raises(ShapeError):
        compensation_metrics(np.zeros((5, 6)), np.zeros((4, 6)), 0.01, 0.001, p, p)
    with pytest.raises(ParameterError, match="noise"):
        compensation_metrics(np.zeros((5, 6)), np.zeros((5, 6)), -0.01, 0.001, p, p)
    with pytest.raises(ShapeError, match="moving_comp"):
        rest = np.zeros((5, 6))
        compensation_metrics(rest, rest, 0.01, 0.001, p, p, moving_comp=np.zeros((3, 5)))


# ---------------------------------------------------------------------------------------------
# Experiment 2

T_CONTACT = 2.0
TAU_FORCE = 0.5
TAU_ANGLE = 0.8
SETPOINT = 6.0
THETA0_DEG = 19.0


def _contact_run(
    normal: np.ndarray = E_Z, duration: float = 10.0
) -> tuple[Recording, dict[str, np.ndarray]]:
    """First-order rise of the normal force and decay of the tool angle after contact."""
    t = _times(duration)
    s = np.clip(t - T_CONTACT, 0.0, None)
    touching = t >= T_CONTACT
    f_n = np.where(touching, SETPOINT * (1.0 - np.exp(-s / TAU_FORCE)), 0.0)
    theta = np.radians(THETA0_DEG) * np.where(touching, np.exp(-s / TAU_ANGLE), 1.0)
    columns = {
        "t": t,
        "f_contact": np.outer(f_n, normal),
        "surface_normal": np.tile(normal, (t.size, 1)),
        "tool_axis": _tilted_axis(normal, theta),
        "in_contact": touching.astype(float),
        "f_tool_est": np.outer(1.01 * f_n, normal),
        "tool_angle_est": theta,
    }
    return Recording.from_columns(columns), columns


def _first_at_or_after(t: np.ndarray, when: float) -> float:
    return float(t[np.searchsorted(t, when - 1e-12)])


@pytest.mark.parametrize(
    "normal", [E_Z, np.array([math.sin(0.3), 0.0, math.cos(0.3)])], ids=["flat", "tilted"]
)
def test_contact_first_order_rise_settles_as_closed_form(normal: np.ndarray) -> None:
    rec, cols = _contact_run(normal)
    t = cols["t"]
    band, angle_band = 0.2, 1.0
    m = contact_metrics(rec, SETPOINT, force_band_N=band, angle_band_deg=angle_band)
    # Contact: the first sample with f > threshold: s > −τ ln(1 − thr/f_d).
    s_contact = -TAU_FORCE * math.log(1.0 - DEFAULT_CONTACT_FORCE_THRESHOLD_N / SETPOINT)
    t_contact = _first_at_or_after(t, T_CONTACT + s_contact)
    assert m["contact_made"]
    assert m["contact_time_s"] == pytest.approx(t_contact)
    # Force within the band once f_d e^{−s/τ} <= band; angle once θ0 e^{−s/τ_a} <= 1°.
    t_force = _first_at_or_after(t, T_CONTACT + TAU_FORCE * math.log(SETPOINT / band))
    t_angle = _first_at_or_after(t, T_CONTACT + TAU_ANGLE * math.log(THETA0_DEG / angle_band))
    assert m["force_settle_time_s"] == pytest.approx(t_force - t_contact)
    assert m["angle_settle_time_s"] == pytest.approx(t_angle - t_contact)
    assert m["settle_time_s"] == pytest.approx(max(t_force, t_angle) - t_contact)
    assert m["setpoint_reached_s"] == pytest.approx(t_force)
    assert m["settled"]
    # Steady window from contact + 4 s, whenever it settled: the largest errors are at its
    # first sample.
    t_w = _first_at_or_after(t, t_contact + 4.0)
    assert m["steady_window_reached"]
    assert m["steady_window_s"] == pytest.approx([t_contact + 4.0, t[-1]])
    s_w = t_w - T_CONTACT
    assert m["steady_force_error_N"] == pytest.approx(SETPOINT * math.exp(-s_w / TAU_FORCE))
    assert m["steady_angle_deg"] == pytest.approx(THETA0_DEG * math.exp(-s_w / TAU_ANGLE))
    assert m["steady_angle_est_deg"] == pytest.approx(m["steady_angle_deg"])
    # A first-order rise never overshoots: the peak is the last sample, the contact peak the
    # last sample of the first 0.5 s.
    steady = t >= t_w
    s_all = t[steady] - T_CONTACT
    expected_rms = SETPOINT * math.sqrt(np.mean(np.exp(-2.0 * s_all / TAU_FORCE)))
    assert m["steady_force_rms_error_N"] == pytest.approx(expected_rms, rel=1e-9)
    expected_angle_rms = THETA0_DEG * math.sqrt(np.mean(np.exp(-2.0 * s_all / TAU_ANGLE)))
    assert m["steady_angle_rms_deg"] == pytest.approx(expected_angle_rms, rel=1e-9)
    assert m["overshoot_N"] == 0.0 and m["overshoot_pct"] == 0.0
    assert m["peak_normal_force_N"] == pytest.approx(
        SETPOINT * (1.0 - math.exp(-(t[-1] - T_CONTACT) / TAU_FORCE))
    )
    t_impact = t[t <= t_contact + 0.5 + 1e-12][-1]
    assert m["first_contact_peak_force_N"] == pytest.approx(
        SETPOINT * (1.0 - math.exp(-(t_impact - T_CONTACT) / TAU_FORCE))
    )
    # The estimate reads 1 % high: its error is dominated by 0.01 f_d.
    assert m["steady_force_error_est_N"] == pytest.approx(
        abs(1.01 * SETPOINT * (1.0 - math.exp(-(t[-1] - T_CONTACT) / TAU_FORCE)) - SETPOINT),
        rel=1e-6,
    )
    assert m["initial_angle_deg"] == pytest.approx(THETA0_DEG)


def _second_order_run(zeta: float, peak_s: float, duration: float = 10.0) -> Recording:
    """The step response of f_d ω²/(s² + 2ζωs + ω²) from contact at T_CONTACT, the tool at 0°:
    its peak is f_d (1 + e^{−πζ/√(1−ζ²)}) at ``peak_s`` = π/ω_d after T_CONTACT."""
    t = _times(duration)
    s = np.clip(t - T_CONTACT, 0.0, None)
    omega_d = math.pi / peak_s
    sigma = zeta * omega_d / math.sqrt(1.0 - zeta**2)
    decay = np.exp(-sigma * s)
    f_n = SETPOINT * (1.0 - decay * (np.cos(omega_d * s) + sigma / omega_d * np.sin(omega_d * s)))
    return Recording.from_columns(
        {
            "t": t,
            "f_contact": np.outer(f_n, E_Z),
            "surface_normal": np.tile(E_Z, (t.size, 1)),
            "tool_axis": np.tile(-E_Z, (t.size, 1)),
            "in_contact": (t >= T_CONTACT).astype(float),
        }
    )


def test_contact_overshoot_of_a_second_order_response_is_closed_form() -> None:
    zeta, peak_s = 0.5, 0.4  # the peak falls on a sample (0.4 s = 50 ticks), 16.3 % over
    m = contact_metrics(_second_order_run(zeta, peak_s), SETPOINT)
    fraction = math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))
    assert m["peak_normal_force_N"] == pytest.approx(SETPOINT * (1.0 + fraction), rel=1e-9)
    assert m["overshoot_N"] == pytest.approx(SETPOINT * fraction, rel=1e-9)
    assert m["overshoot_pct"] == pytest.approx(100.0 * fraction, rel=1e-9)
    # Contact is a few ticks after T_CONTACT, so the peak (0.4 s after it) is in the first 0.5 s.
    assert m["contact_time_s"] - T_CONTACT < 0.5 - peak_s
    assert m["first_contact_peak_force_N"] == pytest.approx(SETPOINT * (1.0 + fraction))
    # With a window of 0.3 s the peak is outside it: the window's largest is its last sample.
    short = contact_metrics(_second_order_run(zeta, peak_s), SETPOINT, first_contact_window_s=0.3)
    assert short["first_contact_peak_force_N"] < SETPOINT * (1.0 + fraction) - 0.1


def test_contact_impact_and_later_spike_are_told_apart() -> None:
    """An impact spike at contact, then a bigger bump 3 s later: the first-contact peak is the
    impact, the overshoot the bump, and the steady window (from contact + 4 s) sees neither."""
    t = _times(10.0)
    s = np.where(t >= T_CONTACT, t - T_CONTACT, np.inf)
    impact, bump = 2.0, 3.0
    f_n = np.where(np.isfinite(s), SETPOINT + impact * np.exp(-s / 0.05), 0.0)
    f_n = f_n + bump * np.exp(-(((t - T_CONTACT - 3.0) / 0.1) ** 2))
    cols = {
        "t": t,
        "f_contact": np.outer(f_n, E_Z),
        "surface_normal": np.tile(E_Z, (t.size, 1)),
        "tool_axis": np.tile(-E_Z, (t.size, 1)),
        "in_contact": (t >= T_CONTACT).astype(float),
    }
    m = contact_metrics(Recording.from_columns(cols), SETPOINT)
    assert m["contact_time_s"] == pytest.approx(T_CONTACT)
    assert m["first_contact_peak_force_N"] == pytest.approx(SETPOINT + impact, rel=1e-6)
    assert m["overshoot_N"] == pytest.approx(bump, rel=1e-4)  # the impact has decayed by then
    steady = t >= T_CONTACT + 4.0
    assert m["steady_force_error_N"] == pytest.approx(float(np.max(np.abs(f_n[steady] - 6.0))))
    assert m["steady_force_error_N"] < 1e-6  # the bump is 1 s = 10 widths before the window
    assert m["settled"] and 3.0 < m["settle_time_s"] < 4.0  # settled after the bump


def test_contact_estimates_skip_the_last_tick_without_an_estimate() -> None:
    _, cols = _contact_run()
    angle_est = cols["tool_angle_est"].copy()
    angle_est[-1] = np.nan  # the runner's last tick: its estimate follows the final state
    f_est = cols["f_tool_est"].copy()
    f_est[-1] = np.nan
    m = contact_metrics(
        Recording.from_columns(dict(cols, tool_angle_est=angle_est, f_tool_est=f_est)), SETPOINT
    )
    assert m["steady_angle_est_deg"] == pytest.approx(m["steady_angle_deg"])
    assert math.isfinite(m["steady_force_error_est_N"])
    all_nan = dict(cols, tool_angle_est=np.full_like(angle_est, np.nan))
    assert math.isnan(
        contact_metrics(Recording.from_columns(all_nan), SETPOINT)["steady_angle_est_deg"]
    )


def test_contact_that_settles_late_is_judged_on_its_transient() -> None:
    """τ = 1.2 s: the force enters the 0.2 N band 4.08 s after contact (past the 4 s bar), and
    at contact + 4 s it is still 0.21 N off; a window from the settle instant would have found
    only the band's 0.2 N or less."""
    tau = 1.2
    t = _times(10.0)
    s = np.clip(t - T_CONTACT, 0.0, None)
    f_n = np.where(t >= T_CONTACT, SETPOINT * (1.0 - np.exp(-s / tau)), 0.0)
    cols = {
        "t": t,
        "f_contact": np.outer(f_n, E_Z),
        "surface_normal": np.tile(E_Z, (t.size, 1)),
        "tool_axis": np.tile(-E_Z, (t.size, 1)),
        "in_contact": (t >= T_CONTACT).astype(float),
    }
    m = contact_metrics(Recording.from_columns(cols), SETPOINT)
    t_w = _first_at_or_after(t, m["contact_time_s"] + 4.0)
    expected = SETPOINT * math.exp(-(t_w - T_CONTACT) / tau)
    assert expected > 0.2
    assert m["steady_force_error_N"] == pytest.approx(expected)
    assert m["settle_time_s"] > 4.0


def test_contact_run_shorter_than_the_steady_delay_has_no_steady_figures() -> None:
    _, cols = _contact_run(duration=T_CONTACT + 3.0)
    m = contact_metrics(Recording.from_columns(cols), SETPOINT)
    assert m["contact_made"] and not m["steady_window_reached"]
    for key in ("steady_force_error_N", "steady_force_rms_error_N", "steady_angle_deg"):
        assert math.isnan(m[key]), key
    assert math.isfinite(m["first_contact_peak_force_N"])


def test_contact_never_made_is_flagged_with_nan_times() -> None:
    _, cols = _contact_run()
    cols = dict(cols, in_contact=np.zeros_like(cols["t"]))
    m = contact_metrics(Recording.from_columns(cols), SETPOINT)
    assert m["contact_made"] is False
    assert not m["settled"] and not m["steady_window_reached"]
    for key in (
        "contact_time_s",
        "settle_time_s",
        "steady_force_error_N",
        "steady_angle_deg",
        "overshoot_N",
        "first_contact_peak_force_N",
    ):
        assert math.isnan(m[key]), key
    assert m["initial_angle_deg"] == pytest.approx(THETA0_DEG)


def test_contact_force_below_threshold_is_no_contact() -> None:
    _, cols = _contact_run()
    cols = dict(cols, f_contact=cols["f_contact"] * 0.01)  # at most 0.06 N
    assert not contact_metrics(Recording.from_columns(cols), SETPOINT)["contact_made"]


def test_contact_that_never_settles_reports_no_settle_time() -> None:
    _, cols = _contact_run()
    t = cols["t"]
    ripple = np.where(t > T_CONTACT, 0.5 * np.cos(2.0 * math.pi * t), 0.0)  # ±0.5 N to the end
    f = cols["f_contact"] + np.outer(ripple, E_Z)
    m = contact_metrics(Recording.from_columns(dict(cols, f_contact=f)), SETPOINT)
    assert m["contact_made"]
    assert not m["settled"]
    assert math.isnan(m["force_settle_time_s"])
    assert math.isnan(m["settle_time_s"])
    assert math.isfinite(m["angle_settle_time_s"])


def test_contact_empty_recording_and_missing_column_raise() -> None:
    with pytest.raises(ValueError, match="empty"):
        contact_metrics(Recording(), SETPOINT)
    rec, cols = _contact_run()
    del cols["surface_normal"]
    with pytest.raises(ParameterError, match="surface_normal"):
        contact_metrics(Recording.from_columns(cols), SETPOINT)
    with pytest.raises(ParameterError, match="setpoint"):
        contact_metrics(rec, 0.0)


# ---------------------------------------------------------------------------------------------
# Experiment 3

CENTRE = np.array([0.437, 0.109, 0.242])
RADIUS = 0.05
LAP_S = 10.0
START_S = 1.0
#: The target has moved DEFAULT_MOVED_TOLERANCE_M along the circle this long after START_S.
MOVED_S = DEFAULT_MOVED_TOLERANCE_M / (2.0 * math.pi * RADIUS / LAP_S)


def _circle_run(delta: float, laps: int, lead_in_s: float = 0.0) -> Recording:
    """Target on the circle (after an optional radial lead-in from the centre); the tip with a
    radial error δ cos 3φ and a vertical wobble."""
    t = _times(START_S + lead_in_s + laps * LAP_S + 1.0 + MOVED_S)
    phi = 2.0 * math.pi / LAP_S * np.clip(t - START_S - lead_in_s, 0.0, None)
    ramp = np.clip((t - START_S) / lead_in_s, 0.0, 1.0) if lead_in_s else np.ones_like(t)
    radial = np.column_stack([np.cos(phi), np.sin(phi), np.zeros_like(t)])
    target = CENTRE + RADIUS * ramp[:, None] * radial
    p = CENTRE + ((RADIUS + delta * np.cos(3.0 * phi)) * ramp)[:, None] * radial
    p[:, 2] += 0.002 * np.sin(phi)
    return Recording.from_columns({"t": t, "p_contact": p, "target": target})


def test_circle_with_known_radial_error() -> None:
    delta, laps = 0.003, 3
    m = guiding_metrics(_circle_run(delta, laps), CirclePath(CENTRE, RADIUS), settle_delay_s=1.0)
    assert m["path"] == "circle"
    # The target is on the circle from the start and has moved 1 mm at START_S + MOVED_S: the
    # window starts 1 s later and holds whole laps, so the mean of |δ cos 3φ| is δ 2/π.
    assert m["window_s"][0] == pytest.approx(START_S + MOVED_S + 1.0, abs=DT)
    assert m["max_deviation_m"] == pytest.approx(delta, rel=1e-4)
    assert m["mean_deviation_m"] == pytest.approx(2.0 * delta / math.pi, rel=2e-3)
    assert m["rms_deviation_m"] == pytest.approx(delta / math.sqrt(2.0), rel=2e-3)
    assert m["max_out_of_plane_m"] == pytest.approx(0.002, rel=1e-4)  # not in the deviation
    assert m["target_max_deviation_m"] == pytest.approx(0.0, abs=1e-12)


def test_circle_lead_in_from_the_centre_is_excluded() -> None:
    lead_in = 2.0
    rec = _circle_run(0.001, 2, lead_in_s=lead_in)
    path = CirclePath(CENTRE, RADIUS)
    start, _ = guiding_window(rec, path, settle_delay_s=0.5, on_path_tolerance_m=1e-3)
    # The target comes within 1 mm of the circle at ramp = 1 − 0.001/R.
    assert start == pytest.approx(START_S + lead_in * (1.0 - 1e-3 / RADIUS) + 0.5, abs=2 * DT)
    m = guiding_metrics(rec, path, settle_delay_s=0.5)
    assert m["max_deviation_m"] == pytest.approx(0.001, rel=1e-3)  # not R from the lead-in
    whole = guiding_metrics(rec, path, window_s=(0.0, float(rec.t[-1])))
    assert whole["max_deviation_m"] == pytest.approx(RADIUS)  # the tip starts at the centre


def test_line_deviation_lateral_and_beyond_the_end() -> None:
    start, direction, length = np.array([0.487, 0.109, 0.242]), np.array([1.0, 1.0, 0.0]), 0.1
    path = LinePath(start, direction, length)
    u = direction / np.linalg.norm(direction)
    lateral = np.cross(E_Z, u)
    points = np.array(
        [
            start + 0.05 * u + 0.002 * lateral + 0.01 * E_Z,  # beside the middle, and above
            start + (length + 0.003) * u,  # past the end
            start - 0.003 * u + 0.004 * lateral,  # behind the start, off to the side
        ]
    )
    np.testing.assert_allclose(path.deviation(points), [0.002, 0.003, 0.005], atol=1e-15)


def test_line_run_window_starts_when_the_hand_moves() -> None:
    start, length, speed = np.array([0.487, 0.109, 0.242]), 0.1, 0.02
    t = _times(START_S + length / speed + 2.0)
    s = np.clip((t - START_S) * speed, 0.0, length)
    target = start + np.outer(s, [1.0, 0.0, 0.0])
    p = target + np.outer(0.004 * np.sin(2.0 * math.pi * t / 2.0), [0.0, 1.0, 0.0])
    rec = Recording.from_columns({"t": t, "p_contact": p, "target": target})
    m = guiding_metrics(rec, LinePath(start, np.array([1.0, 0.0, 0.0]), length))
    # Moved 1 mm at START_S + 0.05 s, plus the 1 s settle delay.
    assert m["window_s"][0] == pytest.approx(START_S + 1e-3 / speed + 1.0, abs=DT)
    assert m["max_deviation_m"] == pytest.approx(0.004, rel=1e-3)


@pytest.mark.parametrize("turn", [1.0, -1.0], ids=["counter-clockwise", "clockwise"])
def test_circle_tip_offset_in_3d_and_lagging_is_closed_form(turn: float) -> None:
    """The tip follows the target τ behind along the circle, δ outside it and h above its plane:
    in-plane δ, 3-D √(δ² + h²), off the plane h, lag r ω τ [m] and τ [s], either way round."""
    delta, height, tau = 0.002, 0.003, 0.4
    omega = turn * 2.0 * math.pi / LAP_S
    t = _times(START_S + 1.5 * LAP_S)
    moving = np.clip(t - START_S, 0.0, None)
    phi_target = omega * moving
    phi_tip = omega * np.clip(t - START_S - tau, 0.0, None)

    def on(phi: np.ndarray, radius: float) -> np.ndarray:
        return CENTRE + radius * np.column_stack([np.cos(phi), np.sin(phi), 0.0 * phi])

    target = on(phi_target, RADIUS)
    tip = on(phi_tip, RADIUS + delta) + height * E_Z
    rec = Recording.from_columns({"t": t, "p_contact": tip, "target": target})
    m = guiding_metrics(rec, CirclePath(CENTRE, RADIUS))
    assert m["max_deviation_m"] == pytest.approx(delta, rel=1e-9)
    assert m["max_deviation_3d_m"] == pytest.approx(math.hypot(delta, height), rel=1e-9)
    assert m["rms_deviation_3d_m"] == pytest.approx(math.hypot(delta, height), rel=1e-9)
    assert m["max_out_of_plane_m"] == pytest.approx(height, rel=1e-9)
    speed = RADIUS * abs(omega)
    assert m["lag_measured"] and m["lag_samples"] == m["n_samples"]
    assert m["target_speed_m_s"] == pytest.approx(speed, rel=1e-6)
    assert m["mean_lag_m"] == pytest.approx(speed * tau, rel=1e-6)
    assert m["max_lag_m"] == pytest.approx(speed * tau, rel=1e-6)
    assert m["mean_lag_s"] == pytest.approx(tau, rel=1e-6)
    assert m["max_lag_s"] == pytest.approx(tau, rel=1e-6)


def test_line_tip_offset_and_lag_count_while_the_target_moves() -> None:
    """Along the line the tip is τ behind, δ to the side and h above; after the target stops
    the tip closes to a standstill 3 mm short (a deadband): that is not a lag in time."""
    start, length, speed = np.array([0.487, 0.109, 0.242]), 0.1, 0.02
    delta, height, tau, short = 0.001, 0.004, 0.6, 0.003
    t = _times(START_S + length / speed + 3.0)
    s_target = np.clip((t - START_S) * speed, 0.0, length)
    s_tip = np.clip((t - START_S - tau) * speed, 0.0, length - short)
    target = start + np.outer(s_target, [1.0, 0.0, 0.0])
    tip = start + np.outer(s_tip, [1.0, 0.0, 0.0]) + delta * np.array([0.0, 1.0, 0.0])
    tip = tip + height * E_Z
    rec = Recording.from_columns({"t": t, "p_contact": tip, "target": target})
    m = guiding_metrics(rec, LinePath(start, np.array([1.0, 0.0, 0.0]), length))
    assert m["max_deviation_m"] == pytest.approx(delta, rel=1e-9)
    assert m["max_deviation_3d_m"] == pytest.approx(math.hypot(delta, height), rel=1e-9)
    assert m["max_out_of_plane_m"] == pytest.approx(height, rel=1e-9)
    # The window (1 s after the target moved 1 mm) to the end; the lag only while it moves:
    # up to the sample of its stop (whose central difference is half the speed).
    t0 = m["window_s"][0]
    t_stop = START_S + length / speed
    assert m["lag_samples"] == np.count_nonzero((t >= t0) & (t <= t_stop + 1e-9))
    assert m["mean_lag_m"] == pytest.approx(speed * tau, rel=1e-6)
    assert m["max_lag_s"] == pytest.approx(tau, rel=1e-6)
    assert m["target_speed_m_s"] == pytest.approx(speed, rel=1e-9)


def test_guiding_lag_is_nan_and_flagged_when_the_target_never_moves_in_the_window() -> None:
    t = _times(4.0)
    target = np.tile(CENTRE + np.array([RADIUS, 0.0, 0.0]), (t.size, 1))
    rec = Recording.from_columns({"t": t, "p_contact": target, "target": target})
    m = guiding_metrics(rec, CirclePath(CENTRE, RADIUS), window_s=(0.0, 4.0))
    assert not m["lag_measured"] and m["lag_samples"] == 0
    assert math.isnan(m["max_lag_s"]) and math.isnan(m["target_speed_m_s"])
    no_target = Recording.from_columns({"t": t, "p_contact": target})
    m = guiding_metrics(no_target, CirclePath(CENTRE, RADIUS), window_s=(0.0, 4.0))
    assert not m["lag_measured"] and math.isnan(m["target_max_deviation_m"])


def test_path_distance_and_arc_length_of_points() -> None:
    circle = CirclePath(CENTRE, RADIUS)
    u, quarter = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    points = np.array(
        [
            CENTRE + (RADIUS + 0.003) * u + 0.004 * E_Z,  # at the start, outside and above
            CENTRE + RADIUS * quarter,  # a quarter round
            CENTRE - (RADIUS - 0.001) * quarter,  # three quarters, inside
        ]
    )
    np.testing.assert_allclose(circle.distance(points), [0.005, 0.0, 0.001], atol=1e-15)
    np.testing.assert_allclose(
        circle.arc_length(points), RADIUS * np.array([0.0, 0.5, 1.5]) * math.pi, atol=1e-15
    )
    assert circle.loop_length == pytest.approx(2.0 * math.pi * RADIUS)
    line = LinePath(CENTRE, np.array([1.0, 0.0, 0.0]), 0.1)
    points = CENTRE + np.array([[0.05, 0.003, 0.004], [-0.02, 0.0, 0.0]])
    np.testing.assert_allclose(line.distance(points), [0.005, 0.02], atol=1e-15)
    np.testing.assert_allclose(line.arc_length(points), [0.05, -0.02], atol=1e-15)
    assert math.isinf(line.loop_length)


def test_paths_reject_bad_geometry() -> None:
    with pytest.raises(ParameterError, match="plane of motion"):
        LinePath(np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.1)
    with pytest.raises(ParameterError, match="radius"):
        CirclePath(np.zeros(3), 0.0)
    with pytest.raises(ParameterError, match="zero vector"):
        CirclePath(np.zeros(3), 0.1, normal=np.zeros(3))


def test_guiding_without_a_moving_target_needs_a_window() -> None:
    t = _times(2.0)
    p = np.tile(CENTRE + np.array([RADIUS, 0.0, 0.0]), (t.size, 1))
    rec = Recording.from_columns({"t": t, "p_contact": p, "target": p})
    path = CirclePath(CENTRE, RADIUS)
    with pytest.raises(ParameterError, match="window_s"):
        guiding_metrics(rec, path)
    nan_target = Recording.from_columns({"t": t, "p_contact": p, "target": p * np.nan})
    with pytest.raises(ParameterError, match="no finite"):
        guiding_metrics(nan_target, path)
    assert guiding_metrics(rec, path, window_s=(0.0, 2.0))["max_deviation_m"] == pytest.approx(0)
    with pytest.raises(ParameterError, match="empty"):
        guiding_metrics(Recording(), path)


# ---------------------------------------------------------------------------------------------
# Experiment 4

R_IN, R_OUT = 0.03, 0.09
R_MID = 0.5 * (R_IN + R_OUT)
PERIOD_S = 8.0


def _multi_run(
    *,
    approaches: int = 6,
    excursion: float = -0.002,
    peak_on: tuple[bool, ...] | None = None,
    false_peaks_at: tuple[float, ...] = (),
    lost: slice | None = None,
    ripple: float = 0.1,
    tilt_deg: float = 1.5,
) -> tuple[Recording, Annulus, dict[str, np.ndarray]]:
    """Radial back-and-forth (a triangle wave, constant speed) of the contact point between the
    cylinders, each turn an approach reaching d = ``excursion``, after standing still 2 s; the
    handle force peaks at the turns listed in ``peak_on``, and at the times ``false_peaks_at``."""
    stand_s = 2.0
    t = _times(stand_s + approaches * PERIOD_S / 2.0)
    cycles = np.clip(t - stand_s, 0.0, None) / PERIOD_S
    triangle = 1.0 - 4.0 * np.abs(np.mod(cycles - 0.25, 1.0) - 0.5)  # 0 at t = stand_s, rising
    amplitude = R_OUT - R_MID + excursion
    rho = R_MID + amplitude * triangle
    p = np.column_stack([rho, np.zeros_like(t), np.zeros_like(t)])
    region = Annulus(
        axis_point=(0.0, 0.0, 0.0), axis_direction=(0.0, 0.0, 1.0), r_in=R_IN, r_out=R_OUT
    )
    # Handle force: 1 N while guiding, plus a 5 N bump around each turn.
    extremes = stand_s + PERIOD_S / 4.0 + PERIOD_S / 2.0 * np.arange(approaches)
    peak_on = peak_on or (True,) * approaches
    f_h = np.where(t > stand_s, 1.0, 0.0)
    for when, on in zip(extremes, peak_on, strict=True):
        if on:
            f_h = f_h + 5.0 * np.exp(-(((t - when) / 0.3) ** 2))
    for when in false_peaks_at:
        f_h = f_h + 5.0 * np.exp(-(((t - when) / 0.3) ** 2))
    f_handle = np.zeros((t.size, 6))
    f_handle[:, 1] = f_h
    # Contact force along +z with a 1 Hz ripple (whole periods while sliding, zero at the turns);
    # a big error while standing still (not sliding, so not counted).
    f_mag = np.where(
        t > stand_s - 0.5, SETPOINT + ripple * np.sin(2.0 * math.pi * (t - stand_s)), 9.0
    )
    in_contact = np.ones_like(t)
    if lost is not None:
        in_contact[lost] = 0.0
    columns = {
        "t": t,
        "p_contact": p,
        "f_contact": np.outer(f_mag, E_Z),
        "surface_normal": np.tile(E_Z, (t.size, 1)),
        "tool_axis": _tilted_axis(E_Z, np.full(t.size, math.radians(tilt_deg))),
        "in_contact": in_contact,
        "f_handle_est": f_handle,
    }
    return Recording.from_columns(columns), region, columns


def test_boundary_episodes_with_hysteresis() -> None:
    m_in, m_out = 0.01, 0.015
    # far, enter, chatter between the margins (same episode), leave, far, enter till the end
    d = np.array([-0.03, -0.005, -0.012, -0.008, -0.014, -0.02, -0.03, -0.009, -0.001])
    assert boundary_episodes(d, m_in, m_out) == [(1, 5), (7, 9)]
    assert boundary_episodes(np.full(5, -0.05), m_in, m_out) == []
    with pytest.raises(ParameterError, match="margin"):
        boundary_episodes(d, 0.02, 0.01)


def test_multi_counts_each_approach_and_its_peak() -> None:
    rec, region, _ = _multi_run(approaches=6)
    m = multi_metrics(rec, region, SETPOINT)
    assert m["boundary_approaches"] == 6
    assert m["boundary_force_peaks"] == 6
    assert m["approaches_without_peak"] == 0
    assert m["force_peaks"] == 6 and m["false_boundary_peaks"] == 0
    extremes = 2.0 + PERIOD_S / 4.0 + PERIOD_S / 2.0 * np.arange(6)
    np.testing.assert_allclose(m["force_peak_times_s"], extremes, atol=1e-9)
    assert m["peak_threshold_N"] == pytest.approx(2.0, abs=1e-3)  # twice the 1 N far inside
    assert m["max_region_violation_m"] == 0.0
    assert m["time_outside_region_s"] == 0.0
    assert m["handle_force_far_median_N"] == pytest.approx(1.0, abs=1e-3)
    assert m["boundary_peak_forces_N"] == pytest.approx([6.0] * 6, abs=1e-3)
    assert not m["contact_lost"]
    assert m["contact_time_s"] == 0.0
    # |f| = f_d + a sin over whole periods while sliding: RMS a/√2; the standing phase is out.
    assert m["force_rms_error_N"] == pytest.approx(0.1 / math.sqrt(2.0), rel=2e-3)
    assert m["normal_force_rms_error_N"] == pytest.approx(m["force_rms_error_N"])
    assert m["max_force_error_N"] == pytest.approx(0.1, rel=1e-3)
    assert m["max_angle_deg"] == pytest.approx(1.5)
    # Each episode holds its turn.
    for k, (start, end) in enumerate(m["boundary_episodes_s"]):
        extreme = 2.0 + PERIOD_S / 4.0 + k * PERIOD_S / 2.0
        assert start < extreme < end


def test_multi_episode_without_a_peak_is_not_counted() -> None:
    peaks = (True, True, False, True, True, True)
    rec, region, _ = _multi_run(approaches=6, peak_on=peaks)
    m = multi_metrics(rec, region, SETPOINT)
    assert m["boundary_approaches"] == 6
    assert m["boundary_force_peaks"] == 5
    assert m["approaches_without_peak"] == 1
    assert m["force_peaks"] == 5 and m["false_boundary_peaks"] == 0
    assert m["boundary_peak_forces_N"][2] == pytest.approx(1.0, abs=1e-3)


def test_multi_peak_far_from_the_boundary_is_false() -> None:
    """A bump of the hand force where the tool crosses the middle of the annulus (d = −30 mm,
    t = 10 s) is a peak of its own, in no approach; so is one 1.2 s after the fourth turn, at
    d = −18.8 mm, although its rise starts before that approach ends (at d = −15 mm, 0.93 s
    after the turn). Every approach still has its own peak."""
    after_turn = 2.0 + PERIOD_S / 4.0 + 3 * PERIOD_S / 2.0 + 1.2
    rec, region, _ = _multi_run(approaches=6, false_peaks_at=(10.0, after_turn))
    m = multi_metrics(rec, region, SETPOINT)
    assert m["boundary_approaches"] == 6 and m["boundary_force_peaks"] == 6
    assert m["approaches_without_peak"] == 0
    assert m["force_peaks"] == 8
    assert m["false_boundary_peaks"] == 2
    assert m["false_peak_times_s"] == pytest.approx([10.0, after_turn], abs=1e-9)
    episode = m["boundary_episodes_s"][3]
    assert episode[1] < after_turn  # the peak's largest is after the episode ...
    first, _ = force_peaks(np.linalg.norm(rec.column("f_handle_est")[:, :3], axis=1), 2.0)[5]
    assert rec.t[first] < episode[1]  # ... its rise in it


def test_multi_force_and_angle_with_and_without_the_turnarounds() -> None:
    """While sliding the error is 0.1 N and the angle 1.5°, except within 0.3 s of each turn,
    where they are 0.5 N and 3°. The turnaround windows (the turn's two neighbours, ±0.5 s)
    hold those; the figures with and without them are counted here by hand."""
    _, region, cols = _multi_run(approaches=6, ripple=0.0)
    t = cols["t"]
    turns = 2.0 + PERIOD_S / 4.0 + PERIOD_S / 2.0 * np.arange(6)
    near_turn = np.min(np.abs(t[:, None] - turns[None, :]), axis=1) <= 0.3 + 1e-9
    error = np.where(near_turn, 0.5, 0.1)
    angle = np.where(near_turn, 3.0, 1.5)
    cols = dict(
        cols,
        f_contact=np.outer(SETPOINT + error, E_Z),
        tool_axis=_tilted_axis(E_Z, np.radians(angle)),
    )
    m = multi_metrics(Recording.from_columns(cols), region, SETPOINT)
    # Sliding: moving after the 2 s stand; the apex of each turn stands still (its central
    # difference is zero).
    apex = np.min(np.abs(t[:, None] - turns[None, :]), axis=1) < 1e-9
    sliding = (t >= 2.0) & ~apex
    spike = sliding & near_turn
    n, n_spike = np.count_nonzero(sliding), np.count_nonzero(spike)
    assert m["sliding_time_s"] == pytest.approx(n * DT, abs=DT)
    assert m["force_rms_error_N"] == pytest.approx(
        math.sqrt((n_spike * 0.25 + (n - n_spike) * 0.01) / n), rel=1e-9
    )
    assert m["max_force_error_N"] == pytest.approx(0.5)
    assert m["max_angle_deg"] == pytest.approx(3.0)
    assert m["p50_angle_deg"] == pytest.approx(1.5)
    assert n_spike / n > 0.05 and m["p95_angle_deg"] == pytest.approx(3.0)
    # Each turn is one reversal, its window from the sample before the apex to the one after,
    # ±0.5 s: it holds the 0.3 s either side, so without the turnarounds all is 0.1 N and 1.5°.
    pad = DEFAULT_TURNAROUND_PAD_S
    assert m["turnarounds"] == 6
    np.testing.assert_allclose(
        m["turnaround_windows_s"],
        np.column_stack([turns - DT - pad, turns + DT + pad]),
        atol=1e-9,
    )
    in_window = np.min(np.abs(t[:, None] - turns[None, :]), axis=1) <= DT + pad + 1e-9
    assert m["cruise_measured"]
    assert m["cruise_time_s"] == pytest.approx(np.count_nonzero(sliding & ~in_window) * DT, abs=DT)
    assert m["cruise_force_rms_error_N"] == pytest.approx(0.1)
    assert m["cruise_normal_force_rms_error_N"] == pytest.approx(0.1)
    assert m["cruise_max_force_error_N"] == pytest.approx(0.1)
    for key in ("cruise_p50_angle_deg", "cruise_p95_angle_deg", "cruise_max_angle_deg"):
        assert m[key] == pytest.approx(1.5), key


def test_force_peaks_with_hysteresis() -> None:
    # below, rise above 2, dip to 1.9 (above the 0.9 release: same peak), fall to 1.7, NaN,
    # rise again and stay till the end
    f = np.array([0.5, 2.5, 1.9, 2.2, 1.7, np.nan, 1.0, 3.0, 2.1])
    assert force_peaks(f, 2.0, 0.9) == [(1, 4), (7, 9)]
    assert force_peaks(f, 2.0, 1.0) == [(1, 2), (3, 4), (7, 9)]
    assert force_peaks(np.ones(4), 2.0) == []
    with pytest.raises(ParameterError, match="release"):
        force_peaks(f, 2.0, 0.0)


def test_turnarounds_find_reversals_not_curves() -> None:
    t = np.arange(9) * 0.1
    v = np.zeros((9, 3))
    v[:, 0] = [0.02, 0.02, 0.001, 0.0, -0.03, -0.03, np.nan, -0.03, -0.03]
    found = turnarounds(t, v, speed_m_s=0.005, pad_s=0.05)
    assert found.reversals == 1
    assert found.windows == [pytest.approx((0.05, 0.45))]
    np.testing.assert_array_equal(found.mask, [0, 1, 1, 1, 1, 0, 0, 0, 0])
    # A circle at constant speed turns all the time but never reverses.
    phi = np.linspace(0.0, 4.0 * math.pi, 400)
    circle = 0.02 * np.column_stack([-np.sin(phi), np.cos(phi), 0.0 * phi])
    assert turnarounds(np.arange(400) * 0.05, circle).reversals == 0


def test_multi_excursion_gives_the_violation() -> None:
    excursion = 0.003
    rec, region, _ = _multi_run(approaches=4, excursion=excursion)
    m = multi_metrics(rec, region, SETPOINT)
    # The turns fall on samples, so the sampled apex is the true one.
    assert m["max_region_violation_m"] == pytest.approx(excursion, abs=1e-12)
    # Outside while A·triangle > R_OUT − R_MID (or < R_IN − R_MID): a fraction 1 − level/A of
    # each half period around each turn.
    amplitude = R_OUT - R_MID + excursion
    outside_per_turn = PERIOD_S / 2.0 * (1.0 - (R_OUT - R_MID) / amplitude)
    assert m["time_outside_region_s"] == pytest.approx(4 * outside_per_turn, abs=4 * 2 * DT)
    assert m["boundary_approaches"] == 4


def test_multi_contact_lost_is_detected() -> None:
    rec, region, _ = _multi_run(approaches=2, lost=slice(1000, 1010))
    m = multi_metrics(rec, region, SETPOINT)
    assert m["contact_lost"]
    assert m["contact_lost_duration_s"] == pytest.approx(10 * DT)


def test_a_bounce_at_first_touch_is_no_loss_but_a_short_break_later_is_a_separation() -> None:
    """The design's contact loss is 50 ms below 30 % of f_d after contact was established; a
    tip thrown back at its first touch (before it pressed) is a bounce, a 16 ms break once
    pressed a separation (barred), neither a loss."""
    rec, region, _ = _multi_run(approaches=2)
    t = rec.column("t")
    f = rec.column("f_contact").copy()
    in_contact = rec.column("in_contact").copy()
    f[:5] = 0.0  # not yet touching
    in_contact[:5] = 0.0
    f[5] = 0.9 * E_Z  # first touch, weak
    f[6:8] = 0.0  # thrown back for 16 ms
    in_contact[6:8] = 0.0
    f[8:12] = np.outer(np.linspace(1.0, 6.0, 4), E_Z)  # pressing from here
    f[1000:1002] = 0.0  # a 16 ms break once pressed
    in_contact[1000:1002] = 0.0
    columns = {name: rec.column(name) for name in rec.names}
    columns.update(f_contact=f, in_contact=in_contact)
    m = multi_metrics(Recording.from_columns(columns), region, SETPOINT)
    assert m["first_touch_bounces"] == 1
    assert m["contact_established_s"] == pytest.approx(t[9])  # 2.67 N ≥ 0.3 · 6 N
    assert m["contact_separations"] == 1
    assert not m["contact_lost"]


def test_multi_parameters_and_empty_recording() -> None:
    rec, region, _ = _multi_run(approaches=2)
    with pytest.raises(ParameterError, match="margin"):
        multi_metrics(
            rec,
            region,
            SETPOINT,
            margin_in_m=DEFAULT_MARGIN_OUT_M,
            margin_out_m=DEFAULT_MARGIN_IN_M,
        )
    with pytest.raises(ValueError, match="empty"):
        multi_metrics(Recording(), region, SETPOINT)

"""Experiment 2's numbers: contact with an unknown surface, no person: settling, the steady
window, overshoot (definitions: :mod:`.metrics`).
"""

from __future__ import annotations

from typing import TypedDict

import numpy as np

from comanip.errors import ParameterError

from .metrics_base import (
    _NAN,
    DEFAULT_ANGLE_BAND_DEG,
    DEFAULT_CONTACT_FORCE_THRESHOLD_N,
    DEFAULT_FIRST_CONTACT_WINDOW_S,
    DEFAULT_FORCE_BAND_N,
    DEFAULT_STEADY_AFTER_CONTACT_S,
    _first_true,
    _in_contact,
    _max_or_nan,
    _optional_column,
    _require_ticks,
    _settle_index,
    _vectors,
    tool_angle_deg,
)
from .recording import Recording

# ---------------------------------------------------------------------------------------------
# Experiment 2: contact with an unknown surface, no person


class ContactMetrics(TypedDict):
    """Experiment 2. Times are those of the ``t`` column [s]; forces on the TRUE contact force."""

    setpoint_N: float
    contact_made: bool  # False: no contact ever, every time below is NaN
    contact_time_s: float  # first contact
    setpoint_reached_s: float  # first time |f·n − f_d| <= force_band_N after contact
    force_settle_time_s: float  # from contact until the force stays in the band
    angle_settle_time_s: float  # from contact until the angle stays in its band
    settle_time_s: float  # the later of the two, from contact
    settled: bool
    steady_after_contact_s: float  # T_a: the steady window starts this long after contact
    steady_window_reached: bool  # False: the run ended before contact + T_a, steady_* NaN
    steady_window_s: list[float]  # [contact + T_a, end of the run]
    steady_force_error_N: float  # max |f·n − f_d| over the steady window (truth)
    steady_force_rms_error_N: float  # RMS of f·n − f_d over it
    steady_force_mean_N: float
    steady_force_error_est_N: float  # max ||f_tool_est| − f_d| (what the controller saw)
    initial_angle_deg: float  # tool angle at the first sample
    steady_angle_deg: float  # max tool angle over the steady window (truth)
    steady_angle_rms_deg: float  # RMS tool angle over it
    steady_angle_est_deg: float  # max tool_angle_est over the steady window
    peak_normal_force_N: float  # max f·n from first contact to the end
    overshoot_N: float  # max(0, peak_normal_force_N − f_d)
    overshoot_pct: float  # 100 overshoot_N / f_d
    first_contact_peak_force_N: float  # max |f| within first_contact_window_s of contact
    first_contact_window_s: float
    force_band_N: float
    angle_band_deg: float


def contact_metrics(
    rec: Recording,
    setpoint: float,
    *,
    contact_force_threshold_N: float = DEFAULT_CONTACT_FORCE_THRESHOLD_N,
    force_band_N: float = DEFAULT_FORCE_BAND_N,
    angle_band_deg: float = DEFAULT_ANGLE_BAND_DEG,
    steady_after_contact_s: float = DEFAULT_STEADY_AFTER_CONTACT_S,
    first_contact_window_s: float = DEFAULT_FIRST_CONTACT_WINDOW_S,
) -> ContactMetrics:
    """Contact time, settling, steady force error and tool angle, §6 experiment 2 (Fig. 7).

    The force is the true contact force on the tool projected on the true normal, f · n; the
    estimated one is |f_tool_est| (sensor II compensated and filtered, as Eq. 28 sees it). The
    steady window is fixed by first contact, [contact + T_a, end], not by the settle instant: a
    window that starts where the error has just entered its band would measure the band.

    Args:
        rec: Columns ``t, f_contact, surface_normal, tool_axis, in_contact``; optional
            ``f_tool_est`` and ``tool_angle_est`` [rad].
        setpoint: Contact force setpoint f_d [N].
        contact_force_threshold_N: Smallest true force that counts as contact [N].
        force_band_N: Force error band of settling [N].
        angle_band_deg: Tool angle band of settling [deg].
        steady_after_contact_s: T_a, start of the steady window after first contact [s].
        first_contact_window_s: Window after first contact of the contact peak [s].

    Raises:
        ParameterError: If the recording is empty, lacks a column, or a parameter is invalid.
    """
    _require_ticks(rec, "contact_metrics")
    for name, value in (
        ("setpoint", setpoint),
        ("force_band_N", force_band_N),
        ("angle_band_deg", angle_band_deg),
    ):
        if not value > 0.0:
            raise ParameterError(f"{name} must be > 0, got {value}")
    if not (
        contact_force_threshold_N >= 0.0
        and steady_after_contact_s >= 0.0
        and first_contact_window_s >= 0.0
    ):
        raise ParameterError(
            "contact_force_threshold_N, steady_after_contact_s and first_contact_window_s "
            "must be >= 0"
        )
    t = rec.t
    f = _vectors(rec, "f_contact", 3)
    n = _vectors(rec, "surface_normal", 3)
    angle = tool_angle_deg(_vectors(rec, "tool_axis", 3), n)
    contact = _in_contact(rec, contact_force_threshold_N)
    result = ContactMetrics(
        setpoint_N=float(setpoint),
        contact_made=False,
        contact_time_s=_NAN,
        setpoint_reached_s=_NAN,
        force_settle_time_s=_NAN,
        angle_settle_time_s=_NAN,
        settle_time_s=_NAN,
        settled=False,
        steady_after_contact_s=float(steady_after_contact_s),
        steady_window_reached=False,
        steady_window_s=[_NAN, _NAN],
        steady_force_error_N=_NAN,
        steady_force_rms_error_N=_NAN,
        steady_force_mean_N=_NAN,
        steady_force_error_est_N=_NAN,
        initial_angle_deg=float(angle[0]),
        steady_angle_deg=_NAN,
        steady_angle_rms_deg=_NAN,
        steady_angle_est_deg=_NAN,
        peak_normal_force_N=_NAN,
        overshoot_N=_NAN,
        overshoot_pct=_NAN,
        first_contact_peak_force_N=_NAN,
        first_contact_window_s=float(first_contact_window_s),
        force_band_N=float(force_band_N),
        angle_band_deg=float(angle_band_deg),
    )
    i_contact = _first_true(contact)
    if i_contact is None:
        return result
    result["contact_made"] = True
    t_contact = float(t[i_contact])
    result["contact_time_s"] = t_contact
    f_normal = np.sum(f * n, axis=1)
    error = np.abs(f_normal - setpoint)
    peak = float(np.max(f_normal[i_contact:]))
    result["peak_normal_force_N"] = peak
    result["overshoot_N"] = max(0.0, peak - setpoint)
    result["overshoot_pct"] = 100.0 * result["overshoot_N"] / setpoint
    impact = (t >= t_contact) & (t <= t_contact + first_contact_window_s)
    result["first_contact_peak_force_N"] = float(np.max(np.linalg.norm(f[impact], axis=1)))
    in_band = error <= force_band_N
    i_reached = _first_true(in_band[i_contact:])
    if i_reached is not None:
        result["setpoint_reached_s"] = float(t[i_contact + i_reached])
    i_force = _settle_index(in_band, i_contact)
    i_angle = _settle_index(angle <= angle_band_deg, i_contact)
    if i_force is not None:
        result["force_settle_time_s"] = float(t[i_force]) - t_contact
    if i_angle is not None:
        result["angle_settle_time_s"] = float(t[i_angle]) - t_contact
    if i_force is not None and i_angle is not None:
        i_settle = max(i_force, i_angle)
        result["settled"] = True
        result["settle_time_s"] = float(t[i_settle]) - t_contact
    t_steady = t_contact + steady_after_contact_s
    result["steady_window_s"] = [t_steady, float(t[-1])]
    steady = t >= t_steady
    if not np.any(steady):
        return result
    result["steady_window_reached"] = True
    result["steady_force_error_N"] = float(np.max(error[steady]))
    result["steady_force_rms_error_N"] = float(np.sqrt(np.mean(error[steady] ** 2)))
    result["steady_force_mean_N"] = float(np.mean(f_normal[steady]))
    result["steady_angle_deg"] = float(np.max(angle[steady]))
    result["steady_angle_rms_deg"] = float(np.sqrt(np.mean(angle[steady] ** 2)))
    # The estimates skip NaN: the run's last tick has none yet (its wrenches follow the state).
    f_est = _optional_column(rec, "f_tool_est")
    if f_est is not None:
        error_est = np.abs(np.linalg.norm(f_est[steady], axis=1) - setpoint)
        result["steady_force_error_est_N"] = _max_or_nan(error_est[np.isfinite(error_est)])
    angle_est = _optional_column(rec, "tool_angle_est")
    if angle_est is not None:
        finite = angle_est[steady][np.isfinite(angle_est[steady])]
        result["steady_angle_est_deg"] = float(np.degrees(_max_or_nan(finite)))
    return result

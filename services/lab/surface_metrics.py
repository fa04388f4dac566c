"""Metrics of a run over an unknown surface (issue 11): force, angle to the normal, contact.

Every figure is graded with the sim's truth (the contact force from MuJoCo's contacts, the true
normal of the surface nearest to the tip, the true tool axis), never with the services'
estimates:

* ``peak_force_N``: the largest |f| of the surface on the tool over the run;
* ``over_2fd_s``: time the tip was on the surface with |f| above 2 f_d;
* while **sliding** (in contact, the force established — the run past its first contact by
  :data:`SETTLE_S` —, the tip moving faster than :data:`SLIDING_SPEED_M_S` over
  :data:`SPEED_WINDOW_S`, and the contact not lost since): the normal force error
  f·n − f_d (RMS, largest |·|), and the angle between the tool axis and −n (p50, p95, max);
* ``contact_lost``: the contact, once made, broken for longer than :data:`LOST_S`; where
  (the tip's position and the time at the first break).
"""

from __future__ import annotations

import math
from typing import Any, Final

import numpy as np

from comanip._typing import FloatArray

from .recording import Recording

#: Time after the first contact before the force counts as established [s].
SETTLE_S: Final = 1.5
#: Tip speed above which it slides [m/s], over this window [s].
SLIDING_SPEED_M_S: Final = 0.005
SPEED_WINDOW_S: Final = 0.1
#: A break in the contact longer than this loses it [s] (the design's 50 ms).
LOST_S: Final = 0.05


def _speed(t: FloatArray, p: FloatArray) -> FloatArray:
    """The tip's speed over the last SPEED_WINDOW_S at each tick [m/s]."""
    out = np.zeros(len(t))
    j = 0
    for i in range(len(t)):
        while t[i] - t[j] > SPEED_WINDOW_S:
            j += 1
        if i > j:
            out[i] = float(np.linalg.norm(p[i] - p[j])) / (t[i] - t[j])
    return out


def _first_break(t: FloatArray, touching: np.ndarray) -> int | None:
    """Index of the first tick of a break longer than LOST_S after the first contact."""
    made = np.flatnonzero(touching)
    if made.size == 0:
        return None
    start: int | None = None
    for i in range(int(made[0]), len(t)):
        if touching[i]:
            start = None
            continue
        if start is None:
            start = i
        if t[i] - t[start] > LOST_S:
            return start
    return None


def _percentiles(values: FloatArray) -> dict[str, float]:
    if values.size == 0:
        return {"p50": math.nan, "p95": math.nan, "max": math.nan}
    return {
        "p50": float(np.percentile(values, 50)),
        "p95": float(np.percentile(values, 95)),
        "max": float(np.max(values)),
    }


def sliding_mask(rec: Recording) -> np.ndarray:
    """The ticks that count as sliding (module docstring)."""
    t = rec.column("t")
    touching = rec.column("in_contact") > 0.5
    made = np.flatnonzero(touching)
    if made.size == 0:
        return np.zeros(len(t), dtype=bool)
    lost = _first_break(t, touching)
    end = len(t) if lost is None else lost
    index = np.arange(len(t))
    speed = _speed(t, rec.column("p_contact"))
    mask: np.ndarray = (
        touching
        & (t >= t[made[0]] + SETTLE_S)
        & (index < end)
        & (speed > SLIDING_SPEED_M_S)
        & np.all(np.isfinite(rec.column("surface_normal")), axis=1)
    )
    return mask


def surface_metrics(rec: Recording, setpoint: float) -> dict[str, Any]:
    """The figures of the module docstring for one run at the setpoint f_d [N]."""
    t = rec.column("t")
    f = rec.column("f_contact")
    magnitude = np.linalg.norm(f, axis=1)
    touching = rec.column("in_contact") > 0.5
    dt = np.diff(t, prepend=t[0])
    n = rec.column("surface_normal")
    axis = rec.column("tool_axis")
    sliding = sliding_mask(rec)
    cos = np.clip(-np.sum(axis * n, axis=1), -1.0, 1.0)
    angle = np.degrees(np.arccos(np.where(np.isfinite(cos), cos, 1.0)))
    error = np.sum(f * n, axis=1) - setpoint
    lost = _first_break(t, touching)
    out: dict[str, Any] = {
        "peak_force_N": float(np.max(magnitude)) if magnitude.size else 0.0,
        "over_2fd_s": float(np.sum(dt[touching & (magnitude > 2.0 * setpoint)])),
        "sliding_s": float(np.sum(dt[sliding])),
        "force_error_rms_N": (
            float(np.sqrt(np.mean(error[sliding] ** 2))) if sliding.any() else math.nan
        ),
        "force_error_max_N": float(np.max(np.abs(error[sliding]))) if sliding.any() else math.nan,
        "angle_deg": _percentiles(angle[sliding]),
        "contact_lost": lost is not None,
        "contact_lost_at_s": None if lost is None else float(t[lost]),
        "contact_lost_where_m": None if lost is None else rec.column("p_contact")[lost].tolist(),
    }
    return out

"""Experiment 3's numbers: hand guiding along a circle and a line: the ideal paths, the
deviation and the lag (definitions: :mod:`.metrics`).
"""

from __future__ import annotations

import math
from typing import TypedDict

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray
from comanip.errors import ParameterError

from .guiding_paths import PlanarPath
from .metrics_base import (
    _NAN,
    DEFAULT_GUIDING_SETTLE_S,
    DEFAULT_MOVED_TOLERANCE_M,
    DEFAULT_ON_PATH_TOLERANCE_M,
    DEFAULT_TARGET_MOVING_M_S,
    _first_true,
    _require_ticks,
    _vectors,
)
from .recording import Recording

# ---------------------------------------------------------------------------------------------
# Experiment 3: hand guiding along a circle and a line


class GuidingMetrics(TypedDict):
    """Experiment 3, one path."""

    path: str  # "circle" or "line"
    window_s: list[float]  # [start, end] of the evaluated samples
    n_samples: int
    max_deviation_m: float  # in-plane distance of the tool tip from the ideal path
    mean_deviation_m: float
    rms_deviation_m: float
    max_deviation_3d_m: float  # distance of the tip from the ideal curve in 3-D
    rms_deviation_3d_m: float
    max_out_of_plane_m: float  # |(p − origin) · plane normal|, the tip's drift off the plane
    target_max_deviation_m: float  # the operator target's own deviation (NaN: no target)
    lag_measured: bool  # False: no window sample with the target moving, lag_* and speed NaN
    lag_samples: int  # window samples with the target moving along the path
    target_speed_m_s: float  # median speed of the target along the path over those samples
    mean_lag_m: float  # arc length of the target − arc length of the tip's projection
    max_lag_m: float
    mean_lag_s: float  # the same divided by target_speed_m_s
    max_lag_s: float


def path_lag(
    path: PlanarPath, t: npt.ArrayLike, tip: npt.ArrayLike, target: npt.ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """The tip's lag behind the target along the path, and the target's speed along it.

    lag = s(target) − s(tip), s the arc length of the projection on the path (modulo a closed
    path's length, taken in (−L/2, L/2]), signed so that it is positive when the tip is behind
    in the direction the target travels (the sign of its net progress).

    Args:
        path: The ideal path.
        t: Times [s], shape (N,), increasing.
        tip: Tool tip, world [m], (N, 3).
        target: The operator's target, world [m], (N, 3), finite.

    Returns:
        lag [m] and the target's speed along the path [m/s] (central differences), each (N,).
    """
    times = np.asarray(t, dtype=np.float64)
    s_tip = path.arc_length(tip)
    s_target = path.arc_length(target)
    loop = path.loop_length
    difference = s_target - s_tip
    if math.isfinite(loop):
        difference = np.mod(difference + 0.5 * loop, loop) - 0.5 * loop
        s_target = np.unwrap(s_target, period=loop)
    rate = np.gradient(s_target, times) if times.size > 1 else np.zeros_like(times)
    progress = float(s_target[-1] - s_target[0])
    direction = -1.0 if progress < 0.0 else 1.0
    lag: FloatArray = direction * difference
    speed: FloatArray = np.abs(rate)
    return lag, speed


def guiding_window(
    rec: Recording,
    path: PlanarPath,
    *,
    settle_delay_s: float = DEFAULT_GUIDING_SETTLE_S,
    on_path_tolerance_m: float = DEFAULT_ON_PATH_TOLERANCE_M,
    moved_tolerance_m: float = DEFAULT_MOVED_TOLERANCE_M,
) -> tuple[float, float]:
    """The evaluation window of experiment 3 from the operator's ``target`` column.

    It starts ``settle_delay_s`` after the first sample at which the target has moved more than
    ``moved_tolerance_m`` from its first finite value and is within ``on_path_tolerance_m`` of the
    path (so a lead-in from the start point to the circle is skipped), and ends with the run.

    Raises:
        ParameterError: If there is no finite target, it never moves onto the path, or the
            window would be empty.
    """
    _require_ticks(rec, "guiding_window")
    target = _vectors(rec, "target", 3)
    finite = np.all(np.isfinite(target), axis=1)
    i_first = _first_true(finite)
    if i_first is None:
        raise ParameterError("guiding: the target column has no finite sample; pass window_s")
    moved = finite & (np.linalg.norm(target - target[i_first], axis=1) > moved_tolerance_m)
    deviation = np.full(len(rec), np.inf)
    deviation[finite] = path.deviation(target[finite])
    i_on = _first_true(moved & (deviation <= on_path_tolerance_m))
    if i_on is None:
        raise ParameterError(
            f"guiding: the target never moved onto the {path.kind} "
            f"(within {on_path_tolerance_m} m); pass window_s"
        )
    start = float(rec.t[i_on]) + settle_delay_s
    end = float(rec.t[-1])
    if start > end:
        raise ParameterError(
            f"guiding: the window would start at {start:.3f} s, after the run ended ({end:.3f} s)"
        )
    return start, end


def guiding_metrics(
    rec: Recording,
    path: PlanarPath,
    *,
    window_s: tuple[float, float] | None = None,
    settle_delay_s: float = DEFAULT_GUIDING_SETTLE_S,
    on_path_tolerance_m: float = DEFAULT_ON_PATH_TOLERANCE_M,
    target_moving_m_s: float = DEFAULT_TARGET_MOVING_M_S,
) -> GuidingMetrics:
    """Deviation of the tool tip from the ideal path and its lag along it, §6 experiment 3
    (Fig. 8).

    The deviation is in the path's plane (the paper's figure is a plan view), in 3-D, and off
    the plane; the lag (:func:`path_lag`) over the window's samples with the target moving
    faster than ``target_moving_m_s`` along the path.

    Args:
        rec: Columns ``t, p_contact`` (the tool tip; no surface in this experiment) and, unless
            ``window_s`` is given, ``target``.
        path: The ideal path (:class:`CirclePath` or :class:`LinePath`).
        window_s: [start, end] of the evaluated samples [s]; default :func:`guiding_window`.
        settle_delay_s: See :func:`guiding_window`.
        on_path_tolerance_m: See :func:`guiding_window`.
        target_moving_m_s: Target speed along the path above which the lag is measured [m/s].

    Raises:
        ParameterError: If the recording is empty, lacks a column, or the window holds no sample.
    """
    _require_ticks(rec, "guiding_metrics")
    if not target_moving_m_s > 0.0:
        raise ParameterError(f"target_moving_m_s must be > 0, got {target_moving_m_s}")
    if window_s is None:
        window_s = guiding_window(
            rec, path, settle_delay_s=settle_delay_s, on_path_tolerance_m=on_path_tolerance_m
        )
    t = rec.t
    inside = (t >= window_s[0]) & (t <= window_s[1])
    if not np.any(inside):
        raise ParameterError(f"guiding: no sample in the window {window_s} s")
    tip = _vectors(rec, "p_contact", 3)
    p = tip[inside]
    deviation = path.deviation(p)
    distance = path.distance(p)
    out_of_plane = np.abs((p - path.origin) @ path.plane_normal)
    result = GuidingMetrics(
        path=path.kind,
        window_s=[float(window_s[0]), float(window_s[1])],
        n_samples=int(inside.sum()),
        max_deviation_m=float(np.max(deviation)),
        mean_deviation_m=float(np.mean(deviation)),
        rms_deviation_m=float(np.sqrt(np.mean(deviation**2))),
        max_deviation_3d_m=float(np.max(distance)),
        rms_deviation_3d_m=float(np.sqrt(np.mean(distance**2))),
        max_out_of_plane_m=float(np.max(out_of_plane)),
        target_max_deviation_m=_NAN,
        lag_measured=False,
        lag_samples=0,
        target_speed_m_s=_NAN,
        mean_lag_m=_NAN,
        max_lag_m=_NAN,
        mean_lag_s=_NAN,
        max_lag_s=_NAN,
    )
    if not rec.has("target"):
        return result
    target = _vectors(rec, "target", 3)
    finite = np.all(np.isfinite(target), axis=1)
    if np.any(finite & inside):
        result["target_max_deviation_m"] = float(np.max(path.deviation(target[finite & inside])))
    usable = inside & finite & np.all(np.isfinite(tip), axis=1)
    if np.count_nonzero(usable) < 2:
        return result
    lag, speed = path_lag(path, t[usable], tip[usable], target[usable])
    measured = speed > target_moving_m_s
    if not np.any(measured):
        return result
    target_speed = float(np.median(speed[measured]))
    result["lag_measured"] = True
    result["lag_samples"] = int(np.count_nonzero(measured))
    result["target_speed_m_s"] = target_speed
    result["mean_lag_m"] = float(np.mean(lag[measured]))
    result["max_lag_m"] = float(np.max(lag[measured]))
    result["mean_lag_s"] = result["mean_lag_m"] / target_speed
    result["max_lag_s"] = result["max_lag_m"] / target_speed
    return result

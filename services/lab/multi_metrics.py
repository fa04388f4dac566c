"""Experiment 4's numbers: person, unknown inclined plane and annular safe region: boundary
approaches, handle-force peaks, turnarounds, sliding (definitions: :mod:`.metrics`).
"""

from __future__ import annotations

import itertools
from typing import NamedTuple, TypedDict

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray
from comanip.errors import ParameterError
from comanip.regions import Region

from .metrics_base import (
    _NAN,
    CONTACT_LOSS_FRACTION,
    CONTACT_LOSS_S,
    DEFAULT_CONTACT_FORCE_THRESHOLD_N,
    DEFAULT_MARGIN_IN_M,
    DEFAULT_MARGIN_OUT_M,
    DEFAULT_MIN_PEAK_FORCE_N,
    DEFAULT_PEAK_RATIO,
    DEFAULT_PEAK_RELEASE,
    DEFAULT_SLIDING_SPEED_M_S,
    DEFAULT_TURNAROUND_PAD_S,
    DEFAULT_TURNAROUND_SPEED_M_S,
    _first_true,
    _in_contact,
    _require_ticks,
    _runs,
    _speed,
    _vectors,
    _velocity,
    tool_angle_deg,
)
from .recording import Recording

# ---------------------------------------------------------------------------------------------
# Experiment 4: person + unknown inclined plane + annular safe region


def boundary_episodes(
    signed_distance: npt.ArrayLike,
    margin_in_m: float = DEFAULT_MARGIN_IN_M,
    margin_out_m: float = DEFAULT_MARGIN_OUT_M,
) -> list[tuple[int, int]]:
    """Episodes near the region's boundary, with hysteresis.

    An episode starts at the first sample with d > −margin_in_m and ends at the first later
    sample with d < −margin_out_m (exclusive); one still open at the end closes there.

    Args:
        signed_distance: d of each sample [m] (negative inside), shape (N,); NaN counts as far.
        margin_in_m: Entry margin [m], >= 0.
        margin_out_m: Exit margin [m], > margin_in_m.

    Returns:
        (first, stop) index pairs, stop exclusive, in time order.
    """
    d = np.asarray(signed_distance, dtype=np.float64)
    if d.ndim != 1:
        raise ParameterError(f"signed_distance: expected shape (N,), got {d.shape}")
    if not (0.0 <= margin_in_m < margin_out_m):
        raise ParameterError(
            f"need 0 <= margin_in_m < margin_out_m, got {margin_in_m} and {margin_out_m}"
        )
    episodes: list[tuple[int, int]] = []
    start: int | None = None
    for i, value in enumerate(d):
        if start is None and value > -margin_in_m:
            start = i
        elif start is not None and value < -margin_out_m:
            episodes.append((start, i))
            start = None
    if start is not None:
        episodes.append((start, d.size))
    return episodes


def force_peaks(
    force: npt.ArrayLike, threshold: float, release: float = DEFAULT_PEAK_RELEASE
) -> list[tuple[int, int]]:
    """Peaks of a force magnitude, with hysteresis, from the signal alone.

    A peak starts at the first sample above ``threshold`` and ends at the first later sample
    below ``release · threshold`` (exclusive); one still open at the end closes there.

    Args:
        force: |f| per sample [N], shape (N,); NaN counts as below.
        threshold: Level a peak rises above [N], >= 0.
        release: Fraction of the threshold a peak falls below to end, in (0, 1].

    Returns:
        (first, stop) index pairs, stop exclusive, in time order.
    """
    f = np.asarray(force, dtype=np.float64)
    if f.ndim != 1:
        raise ParameterError(f"force: expected shape (N,), got {f.shape}")
    if not (threshold >= 0.0 and 0.0 < release <= 1.0):
        raise ParameterError(
            f"need threshold >= 0 and 0 < release <= 1, got {threshold} and {release}"
        )
    above = np.nan_to_num(f, nan=-np.inf)
    peaks: list[tuple[int, int]] = []
    start: int | None = None
    for i, value in enumerate(above):
        if start is None and value > threshold:
            start = i
        elif start is not None and value < release * threshold:
            peaks.append((start, i))
            start = None
    if start is not None:
        peaks.append((start, f.size))
    return peaks


class Turnarounds(NamedTuple):
    """The result of :func:`turnarounds`."""

    mask: npt.NDArray[np.bool_]  # (N,): the sample is in a window
    windows: list[tuple[float, float]]  # [t_start, t_end] [s], merged, in time order
    reversals: int  # reversals found (two may share a merged window)


def turnarounds(
    t: npt.ArrayLike,
    velocity: npt.ArrayLike,
    speed_m_s: float = DEFAULT_TURNAROUND_SPEED_M_S,
    pad_s: float = DEFAULT_TURNAROUND_PAD_S,
) -> Turnarounds:
    """Where the sliding direction reverses: the tool stops and restarts the other way.

    A reversal is a pair of consecutive samples faster than ``speed_m_s`` (all slower samples
    between them) whose velocities point apart (negative dot product); a smooth curve never is
    one. Its window runs from the first of the pair to the second, widened by ``pad_s`` on each
    side; overlapping windows merge.

    Args:
        t: Times [s], shape (N,).
        velocity: Tangential velocity of the tip [m/s], (N, 3); NaN counts as slow.
        speed_m_s: Speed above which the direction is defined [m/s], > 0.
        pad_s: Widening of each window [s], >= 0.

    Returns:
        The samples in a window, the merged windows and the number of reversals.
    """
    times = np.asarray(t, dtype=np.float64)
    v = np.asarray(velocity, dtype=np.float64)
    if v.shape != (times.size, 3):
        raise ParameterError(f"velocity: expected shape ({times.size}, 3), got {v.shape}")
    if not (speed_m_s > 0.0 and pad_s >= 0.0):
        raise ParameterError(f"need speed_m_s > 0 and pad_s >= 0, got {speed_m_s} and {pad_s}")
    fast = np.flatnonzero(np.nan_to_num(np.linalg.norm(v, axis=1), nan=0.0) > speed_m_s)
    windows: list[tuple[float, float]] = []
    reversals = 0
    for a, b in itertools.pairwise(fast):
        if float(v[a] @ v[b]) < 0.0:
            reversals += 1
            start, end = float(times[a]) - pad_s, float(times[b]) + pad_s
            if windows and start <= windows[-1][1]:
                windows[-1] = (windows[-1][0], max(end, windows[-1][1]))
            else:
                windows.append((start, end))
    mask = np.zeros(times.size, dtype=bool)
    for start, end in windows:
        mask |= (times >= start) & (times <= end)
    return Turnarounds(mask, windows, reversals)


class SlidingFigures(NamedTuple):
    """Force and angle over a set of sliding samples."""

    time_s: float
    force_rms_error_N: float  # RMS of |f| − f_d
    normal_force_rms_error_N: float  # RMS of f·n − f_d
    max_force_error_N: float  # max ||f| − f_d|
    p50_angle_deg: float
    p95_angle_deg: float
    max_angle_deg: float
    mean_angle_deg: float


def _sliding_figures(
    chosen: npt.NDArray[np.bool_],
    dt: FloatArray,
    magnitude: FloatArray,
    normal: FloatArray,
    angle: FloatArray,
    setpoint: float,
) -> SlidingFigures:
    if not chosen.any():
        return SlidingFigures(0.0, *([_NAN] * 7))
    error = magnitude[chosen] - setpoint
    p50, p95 = np.percentile(angle[chosen], [50.0, 95.0])
    return SlidingFigures(
        time_s=float(np.sum(dt[chosen])),
        force_rms_error_N=float(np.sqrt(np.mean(error**2))),
        normal_force_rms_error_N=float(np.sqrt(np.mean((normal[chosen] - setpoint) ** 2))),
        max_force_error_N=float(np.max(np.abs(error))),
        p50_angle_deg=float(p50),
        p95_angle_deg=float(p95),
        max_angle_deg=float(np.max(angle[chosen])),
        mean_angle_deg=float(np.mean(angle[chosen])),
    )


class MultiMetrics(TypedDict):
    """Experiment 4."""

    setpoint_N: float
    max_region_violation_m: float  # max(0, max d) of the true contact point
    time_outside_region_s: float
    boundary_approaches: int  # episodes near the boundary, from d alone (hysteresis)
    boundary_force_peaks: int  # approaches with a handle-force peak in them
    approaches_without_peak: int  # boundary_approaches − boundary_force_peaks
    boundary_episodes_s: list[list[float]]  # [t_start, t_end] per episode
    boundary_peak_forces_N: list[float]  # largest |f_h| per episode
    force_peaks: int  # handle-force peaks, from |f_h| alone (hysteresis)
    force_peak_times_s: list[float]  # time of each peak's largest |f_h|
    false_boundary_peaks: int  # peaks whose largest |f_h| is in no approach episode
    false_peak_times_s: list[float]
    handle_force_far_median_N: float  # median |f_h| while sliding far inside
    peak_threshold_N: float
    peak_release_N: float
    contact_made: bool
    contact_time_s: float
    contact_established_s: float  # the force first at 30 % of f_d (the design's loss level)
    first_touch_bounces: int  # separations between the first touch and establishment
    contact_separations: int  # the truth out of contact after establishment, any duration
    contact_lost: bool  # after establishment, below 30 % of f_d for 50 ms (the design's rule)
    contact_lost_duration_s: float
    sliding_time_s: float
    force_rms_error_N: float  # RMS of |f| − f_d while sliding in contact (truth)
    normal_force_rms_error_N: float  # RMS of f·n − f_d, same samples
    max_force_error_N: float  # max ||f| − f_d|, same samples
    max_angle_deg: float  # max tool angle to the true normal, same samples
    mean_angle_deg: float
    p50_angle_deg: float
    p95_angle_deg: float
    turnarounds: int  # reversals of the sliding direction
    turnaround_windows_s: list[list[float]]  # merged windows [t_start, t_end]
    cruise_measured: bool  # False: every sliding sample is in a turnaround, cruise_* NaN
    cruise_time_s: float  # sliding outside the turnaround windows
    cruise_force_rms_error_N: float
    cruise_normal_force_rms_error_N: float
    cruise_max_force_error_N: float
    cruise_p50_angle_deg: float
    cruise_p95_angle_deg: float
    cruise_max_angle_deg: float


def multi_metrics(
    rec: Recording,
    region: Region,
    setpoint: float,
    *,
    margin_in_m: float = DEFAULT_MARGIN_IN_M,
    margin_out_m: float = DEFAULT_MARGIN_OUT_M,
    peak_ratio: float = DEFAULT_PEAK_RATIO,
    min_peak_force_N: float = DEFAULT_MIN_PEAK_FORCE_N,
    peak_release: float = DEFAULT_PEAK_RELEASE,
    sliding_speed_m_s: float = DEFAULT_SLIDING_SPEED_M_S,
    turnaround_speed_m_s: float = DEFAULT_TURNAROUND_SPEED_M_S,
    turnaround_pad_s: float = DEFAULT_TURNAROUND_PAD_S,
    contact_force_threshold_N: float = DEFAULT_CONTACT_FORCE_THRESHOLD_N,
    guided_from_s: float = 0.0,
) -> MultiMetrics:
    """Region, boundary feedback, force and angle while sliding, §6 experiment 4 (Fig. 9–10).

    Approaches and handle-force peaks are found independently, each from its own signal
    (:func:`boundary_episodes` on the true signed distance, :func:`force_peaks` on |f_h|), then
    matched by the instant of each peak's largest |f_h|: an approach has a peak when one falls
    in it; a peak that falls in no approach is false (the tool was then more than the entry
    margin inside the region). Nothing depends on how many approaches the operator was scripted
    to make.

    Args:
        rec: Columns ``t, p_contact, f_contact, surface_normal, tool_axis, in_contact,
            f_handle_est``.
        region: The safe region (the true signed distance of ``p_contact`` is computed from it).
        setpoint: Contact force setpoint f_d [N].
        margin_in_m, margin_out_m: Hysteresis of :func:`boundary_episodes` [m].
        peak_ratio: Peak threshold as a multiple of the far-inside median |f_h|.
        min_peak_force_N: Smallest peak threshold [N].
        peak_release: Hysteresis of :func:`force_peaks`, a fraction of the threshold.
        sliding_speed_m_s: Tip speed above which the tool slides [m/s].
        turnaround_speed_m_s, turnaround_pad_s: See :func:`turnarounds`.
        contact_force_threshold_N: Smallest true force that counts as contact [N].
        guided_from_s: Sliding counts from this time on [s]: when the person starts guiding
            (the scenario's ``operator.start_s``). Before it the tool touches down and turns to
            the normal unguided, which is experiment 2's transient, not sliding.

    Raises:
        ParameterError: If the recording is empty, lacks a column, or a parameter is invalid.
    """
    _require_ticks(rec, "multi_metrics")
    if not (setpoint > 0.0 and peak_ratio > 0.0 and min_peak_force_N >= 0.0):
        raise ParameterError("need setpoint > 0, peak_ratio > 0 and min_peak_force_N >= 0")
    t = rec.t
    dt = np.diff(t, append=t[-1])  # the time each sample stands for
    p = _vectors(rec, "p_contact", 3)
    d = np.array([region.signed_distance(point) for point in p])
    f = _vectors(rec, "f_contact", 3)
    n = _vectors(rec, "surface_normal", 3)
    angle = tool_angle_deg(_vectors(rec, "tool_axis", 3), n)
    f_h = np.linalg.norm(_vectors(rec, "f_handle_est", 6)[:, :3], axis=1)
    contact = _in_contact(rec, contact_force_threshold_N)
    i_contact = _first_true(contact)
    magnitude = np.linalg.norm(f, axis=1)
    # Contact is established when the force first reaches the design's contact-loss level
    # (30 % of f_d); it is lost when it stays below that for the design's 50 ms after that.
    # A tip that bounces at its first touch, before it ever pressed, has lost nothing.
    weak = magnitude < CONTACT_LOSS_FRACTION * setpoint
    i_established = _first_true(contact & ~weak)
    established = np.zeros(len(t), dtype=bool)
    if i_established is not None:
        established[i_established:] = True
    lost = established & (weak | ~contact)
    separations = _runs(established & ~contact)
    losses = [(a, b) for a, b in _runs(lost) if t[min(b, len(t) - 1)] - t[a] >= CONTACT_LOSS_S]
    touching = contact[i_contact:i_established] if i_contact is not None else contact[:0]
    bounces = len(_runs(~touching)) if i_established is not None else 0
    sliding = contact & (_speed(rec) > sliding_speed_m_s) & (t >= guided_from_s)

    episodes = boundary_episodes(d, margin_in_m, margin_out_m)
    near = np.zeros(len(t), dtype=bool)
    for first, stop in episodes:
        near[first:stop] = True
    far = ~near & (d < -margin_out_m)
    far_moving = far & sliding
    reference = f_h[far_moving] if far_moving.any() else f_h[far]
    median = float(np.nanmedian(reference)) if reference.size else 0.0
    threshold = max(peak_ratio * median, min_peak_force_N)
    peaks = force_peaks(f_h, threshold, peak_release)
    # nanmax/nanargmax: the run's last tick has no estimate yet (its wrenches follow the state).
    apex = [a + int(np.nanargmax(f_h[a:b])) for a, b in peaks]
    with_peak = [any(first <= i < stop for i in apex) for first, stop in episodes]
    false = [k for k, i in enumerate(apex) if not near[i]]
    peak_times = [float(t[i]) for i in apex]

    velocity = _velocity(rec)
    normal_finite = np.all(np.isfinite(n), axis=1)
    n_or_zero = np.where(normal_finite[:, None], n, 0.0)
    tangential = velocity - np.sum(velocity * n_or_zero, axis=1)[:, None] * n_or_zero
    turning = turnarounds(t, tangential, turnaround_speed_m_s, turnaround_pad_s)
    normal_force = np.sum(f * n, axis=1)
    every = _sliding_figures(sliding, dt, magnitude, normal_force, angle, setpoint)
    cruise = _sliding_figures(sliding & ~turning.mask, dt, magnitude, normal_force, angle, setpoint)

    return MultiMetrics(
        setpoint_N=float(setpoint),
        max_region_violation_m=max(0.0, float(np.max(d))),
        time_outside_region_s=float(np.sum(dt[d > 0.0])),
        boundary_approaches=len(episodes),
        boundary_force_peaks=sum(with_peak),
        approaches_without_peak=len(episodes) - sum(with_peak),
        boundary_episodes_s=[[float(t[a]), float(t[b - 1])] for a, b in episodes],
        boundary_peak_forces_N=[float(np.nanmax(f_h[a:b])) for a, b in episodes],
        force_peaks=len(peaks),
        force_peak_times_s=peak_times,
        false_boundary_peaks=len(false),
        false_peak_times_s=[peak_times[k] for k in false],
        handle_force_far_median_N=median,
        peak_threshold_N=threshold,
        peak_release_N=peak_release * threshold,
        contact_made=i_contact is not None,
        contact_time_s=_NAN if i_contact is None else float(t[i_contact]),
        contact_established_s=_NAN if i_established is None else float(t[i_established]),
        first_touch_bounces=bounces,
        contact_separations=len(separations),
        contact_lost=bool(losses),
        contact_lost_duration_s=float(np.sum(dt[lost])),
        sliding_time_s=every.time_s,
        force_rms_error_N=every.force_rms_error_N,
        normal_force_rms_error_N=every.normal_force_rms_error_N,
        max_force_error_N=every.max_force_error_N,
        max_angle_deg=every.max_angle_deg,
        mean_angle_deg=every.mean_angle_deg,
        p50_angle_deg=every.p50_angle_deg,
        p95_angle_deg=every.p95_angle_deg,
        turnarounds=turning.reversals,
        turnaround_windows_s=[[start, end] for start, end in turning.windows],
        cruise_measured=bool(np.any(sliding & ~turning.mask)),
        cruise_time_s=cruise.time_s,
        cruise_force_rms_error_N=cruise.force_rms_error_N,
        cruise_normal_force_rms_error_N=cruise.normal_force_rms_error_N,
        cruise_max_force_error_N=cruise.max_force_error_N,
        cruise_p50_angle_deg=cruise.p50_angle_deg,
        cruise_p95_angle_deg=cruise.p95_angle_deg,
        cruise_max_angle_deg=cruise.max_angle_deg,
    )

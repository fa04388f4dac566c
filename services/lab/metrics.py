"""The numbers of the paper's four experiments (§6), each from a recording of one run.

One pure function an experiment; each returns a plain dict (a :class:`~typing.TypedDict`, so its
keys are documented and checked) ready for ``metrics.json``. Everything is SI: m, s, N, N·m,
except angles, which are in degrees like the paper's. Quantities that do not exist in a run
(no contact ever, never settled) are NaN and a flag says why; ``metrics.json`` writes them null.

Definitions (where the paper gives a number but not how it was measured):

* **Tool angle**: the angle between the tool axis (the true z axis of sensor II, pointing from
  the sensor to the tip) and −n, the surface normal n pointing out of the surface: 0 when the tool
  is perpendicular to the surface, computed as atan2(|a × (−n)|, a · (−n)) so small angles keep
  their precision.
* **Compensation residuals** (experiment 1): at rest on the validation poses (``rms_*``,
  ``max_*``), and apart over the readings taken while the arm moves between them
  (``moving_*``): the paper's Fig. 6 is taken as the posture changes, and those readings hold
  the tool's inertial forces, which Eq. (27) does not model.
* **Contact** (experiments 2 and 4): the sim's truth ``in_contact`` and |f_contact| above
  ``contact_force_threshold_N``.
* **Settling** (experiment 2): the first sample after which the normal force error
  |f · n − f_d| stays within ``force_band_N`` (default 0.2 N, the paper's accuracy) for the rest of
  the run, and the same for the tool angle within ``angle_band_deg`` (default 1°); the settle
  time is the later of the two, counted from contact.
* **Steady window** (experiment 2): from ``steady_after_contact_s`` (T_a, default 4 s, the settle
  bar) after first contact to the end of the run, whether or when the run settled: the steady
  force error (max and RMS of |f · n − f_d|) and angle (max and RMS) are over it. A window that
  started at the settle instant would start where the error has just entered its band, and a run
  that settled late would be judged only after it had.
* **Overshoot** (experiment 2): the largest f · n from first contact to the end, above f_d
  (0 if never above), in N and in % of f_d; the **first-contact peak** is the largest |f|
  within ``first_contact_window_s`` (0.5 s) of first contact, the impact.
* **Path deviation** (experiment 3): the distance of the tool tip from the ideal curve, in the
  plane of motion (the paper's figure is a plan view), in 3-D, and off the plane, over a window
  that starts ``settle_delay_s`` after the operator's target has started moving and is on the
  path. **Lag**: the arc length of the target minus that of the tip's projection on the path
  (positive when the tip is behind), over the window's samples where the target moves along the
  path faster than ``target_moving_m_s``; in seconds, divided by the target's median speed.
* **Boundary approaches** (experiment 4): episodes with hysteresis on the true signed distance d
  of the contact point to the region: an episode starts when d > −``margin_in_m`` and ends when
  d < −``margin_out_m``. **Handle-force peaks**, found from |f_h| alone: a peak starts when
  |f_h| exceeds ``peak_ratio`` times its median while sliding far inside (and
  ``min_peak_force_N``) and ends below ``peak_release`` times that threshold. An approach has a
  peak when the instant of a peak's largest |f_h| falls in it; a peak whose instant falls in no
  approach is a false peak. No count of approaches is assumed.
* **Sliding in contact**: in contact (truth) and the tip's speed above ``sliding_speed_m_s``
  (default 1 mm/s), the speed from central differences of the true contact point.
  **Turnarounds**: each reversal of the tangential velocity of the tip (two consecutive samples
  faster than ``turnaround_speed_m_s``, 5 mm/s, pointing apart), from the first to the second,
  widened by ``turnaround_pad_s`` (0.5 s) each side; ``cruise_*`` are the sliding figures
  without the samples in those windows.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol, TypedDict

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray, as_array, frozen, unit_vector
from comanip.compensation import ToolParams
from comanip.errors import ParameterError
from comanip.regions import Region

from .recording import Recording

#: Smallest true contact force that counts as contact [N] (MuJoCo reports tiny forces at a graze).
DEFAULT_CONTACT_FORCE_THRESHOLD_N = 0.1

#: Band of the normal force error that counts as settled [N]: the paper's accuracy (§6, exp. 2).
DEFAULT_FORCE_BAND_N = 0.2

#: Band of the tool angle that counts as settled [deg].
DEFAULT_ANGLE_BAND_DEG = 1.0

#: Start of the steady window after first contact [s]: the settle bar (experiment 2 must have
#: settled within 4 s of contact), so from then on the force and angle must be steady whenever the
#: run settled, and a run that settles late is judged on its transient.
DEFAULT_STEADY_AFTER_CONTACT_S = 4.0

#: Window after first contact in which the contact peak is taken [s]: the impact, before the
#: force loop has had time to act (it filters at the sensor's rate and acts over a few periods).
DEFAULT_FIRST_CONTACT_WINDOW_S = 0.5

#: Delay from the operator's target reaching the path to the start of the guiding window [s]:
#: the tool follows the hand through the handle's spring-damper and K_h with a lag.
DEFAULT_GUIDING_SETTLE_S = 1.0

#: Distance from the path within which the operator's target counts as on the path [m].
DEFAULT_ON_PATH_TOLERANCE_M = 1e-3

#: Displacement of the operator's target that counts as "started moving" [m].
DEFAULT_MOVED_TOLERANCE_M = 1e-3

#: Speed of the operator's target along the path above which the lag is measured [m/s]: once
#: the target has stopped, a distance behind it is no longer a lag in time.
DEFAULT_TARGET_MOVING_M_S = 1e-3

#: Boundary-approach hysteresis: enter when the signed distance exceeds −margin_in [m] ...
DEFAULT_MARGIN_IN_M = 0.01

#: ... leave when it falls below −margin_out [m] (must exceed margin_in).
DEFAULT_MARGIN_OUT_M = 0.015

#: A handle-force peak rises above this many times the far-inside median |f_h| ...
DEFAULT_PEAK_RATIO = 2.0

#: ... and at least this large [N] (so a run with no hand force far inside has no free peaks).
DEFAULT_MIN_PEAK_FORCE_N = 1.0

#: ... and ends when |f_h| falls below this fraction of that threshold (hysteresis: noise about
#: the threshold is one peak, not many).
DEFAULT_PEAK_RELEASE = 0.9

#: The design's contact loss: below this fraction of f_d ...
CONTACT_LOSS_FRACTION = 0.3

#: ... for this long [s] (design.md, "defaults for safe operation").
CONTACT_LOSS_S = 0.05

#: Tip speed above which the tool counts as sliding [m/s].
DEFAULT_SLIDING_SPEED_M_S = 1e-3

#: Tangential tip speed above which the direction of sliding is defined, for turnarounds [m/s]:
#: well above the sim's stick–slip jitter at rest, well below the hand's 0.02–0.03 m/s.
DEFAULT_TURNAROUND_SPEED_M_S = 5e-3

#: A turnaround window extends this far before and after the reversal's slow part [s]: the
#: deceleration into the stop and the acceleration out of it, where friction flips.
DEFAULT_TURNAROUND_PAD_S = 0.5

_NAN = math.nan


# ---------------------------------------------------------------------------------------------
# Shared helpers


def _require_ticks(rec: Recording, what: str) -> int:
    n = len(rec)
    if n == 0:
        raise ParameterError(f"{what}: the recording is empty (no ticks), nothing to measure")
    return n


def _vectors(rec: Recording, name: str, width: int) -> FloatArray:
    arr = rec.column(name)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ParameterError(f"column {name!r}: expected {width} components, got {arr.shape}")
    return arr


def tool_angle_deg(tool_axis: npt.ArrayLike, normal: npt.ArrayLike) -> FloatArray:
    """Angle between the tool axis and −n, per sample, in [deg].

    Args:
        tool_axis: Tool axis (sensor II's z, from the sensor toward the tip), world, (N, 3) or
            (3,); need not be unit.
        normal: Surface normal out of the surface, world, same shape; NaN rows give NaN.

    Returns:
        Angles in [0, 180] deg, shape (N,) (or () for single vectors).
    """
    a = np.asarray(tool_axis, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    if a.shape != n.shape or a.shape[-1] != 3:
        raise ParameterError(f"tool_axis {a.shape} and normal {n.shape} must both be (..., 3)")
    sine = np.linalg.norm(np.cross(a, -n), axis=-1)
    cosine = np.sum(a * -n, axis=-1)
    angles: FloatArray = np.degrees(np.arctan2(sine, cosine))
    return angles


def _in_contact(rec: Recording, threshold_N: float) -> npt.NDArray[np.bool_]:
    f = _vectors(rec, "f_contact", 3)
    flag = rec.column("in_contact")
    contact: npt.NDArray[np.bool_] = (flag > 0.5) & (np.linalg.norm(f, axis=1) > threshold_N)
    return contact


def _runs(mask: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """The [start, stop) index ranges where ``mask`` is true."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


def _first_true(mask: npt.NDArray[np.bool_]) -> int | None:
    hits = np.flatnonzero(mask)
    return int(hits[0]) if hits.size else None


def _settle_index(ok: npt.NDArray[np.bool_], start: int) -> int | None:
    """First index k >= start with ok[k:] all true; None if the last sample is not ok."""
    bad = np.flatnonzero(~ok[start:])
    if not bad.size:
        return start
    last_bad = start + int(bad[-1])
    return None if last_bad == ok.size - 1 else last_bad + 1


def _velocity(rec: Recording) -> FloatArray:
    """Velocity of the true contact point [m/s], central differences, shape (N, 3)."""
    p = _vectors(rec, "p_contact", 3)
    t = rec.t
    if len(t) < 2:
        return np.zeros((len(t), 3))
    velocity: FloatArray = np.gradient(p, t, axis=0)
    return velocity


def _speed(rec: Recording) -> FloatArray:
    """Speed of the true contact point [m/s], central differences, shape (N,)."""
    speed: FloatArray = np.linalg.norm(_velocity(rec), axis=1)
    return speed


def _max_or_nan(values: FloatArray) -> float:
    return float(np.max(values)) if values.size else _NAN


def _optional_column(rec: Recording, name: str) -> FloatArray | None:
    return rec.column(name) if rec.has(name) else None


# ---------------------------------------------------------------------------------------------
# Experiment 1: gravity and zero-drift compensation of sensor II


class CompensationMetrics(TypedDict):
    """Experiment 1; residual = compensated reading − true contact wrench (sensor frame).

    ``rms_*`` and ``max_*`` are over the readings at rest on the validation poses; ``moving_*``
    over the readings taken while the arm moves between them (the paper's Fig. 6 is taken while
    the posture changes), which hold the tool's inertial forces that Eq. (27) does not model.
    """

    n_samples: int
    rms_force_N: list[float]  # per axis x, y, z
    rms_torque_Nm: list[float]  # per axis x, y, z
    max_force_error_N: float  # largest |component| of a force residual
    max_torque_error_Nm: float  # largest |component| of a torque residual
    moving_measured: bool  # False: no reading while moving, every moving_* is NaN
    moving_n_samples: int
    moving_rms_force_N: list[float]  # per axis, over the readings while moving
    moving_rms_torque_Nm: list[float]
    moving_max_force_error_N: float
    moving_max_torque_error_Nm: float
    noise_force_N: float  # σ of the sensor's force noise per axis (the scenario's)
    noise_torque_Nm: float  # σ of the sensor's torque noise per axis
    identified: dict[str, float | list[float]]  # G [N], r [m], f0 [N], tau0 [N·m]
    true: dict[str, float | list[float]]
    G_error_N: float  # identified − true
    r_error_m: list[float]
    f0_error_N: list[float]
    tau0_error_Nm: list[float]


def _residual(comp: npt.ArrayLike, true_contact: npt.ArrayLike | None, name: str) -> FloatArray:
    measured = as_array(comp, (-1, 6), name)
    if true_contact is None:
        return measured
    truth = as_array(true_contact, (measured.shape[0], 6), f"{name} true_contact")
    residual: FloatArray = measured - truth
    return residual


def compensation_metrics(
    comp: npt.ArrayLike,
    true_contact: npt.ArrayLike,
    noise_force: float,
    noise_torque: float,
    identified: ToolParams,
    true: ToolParams,
    *,
    moving_comp: npt.ArrayLike | None = None,
    moving_true_contact: npt.ArrayLike | None = None,
) -> CompensationMetrics:
    """Residuals of gravity and zero-drift compensation, Eq. (22)–(27), §6 experiment 1.

    Args:
        comp: Compensated readings of sensor II at rest on the validation poses, [f; τ] in the
            sensor frame [N, N·m], shape (N, 6).
        true_contact: The true contact wrench at the same samples, shape (N, 6) (zeros: no
            contact during calibration).
        noise_force: σ of the white force noise the sensor was given [N].
        noise_torque: σ of the white torque noise [N·m].
        identified: Parameters identified from the readings.
        true: The sim's truth (its offsets at the time that matters to the caller).
        moving_comp: Compensated readings taken while the arm moves between the poses, shape
            (M, 6); None or M = 0: none (``moving_measured`` False, ``moving_*`` NaN).
        moving_true_contact: Their true contact wrench, shape (M, 6); None: zeros.

    Returns:
        Per-axis RMS and largest residuals at rest and while moving, the noise, and identified
        vs true parameters.

    Raises:
        ParameterError: If there are no samples at rest or the noise is negative.
        ShapeError: If an array is not (N, 6) or not finite.
    """
    residual = _residual(comp, true_contact, "comp")
    if not residual.shape[0]:
        raise ParameterError("compensation_metrics: no samples, nothing to measure")
    if not (noise_force >= 0.0 and noise_torque >= 0.0):
        raise ParameterError(
            f"noise must be >= 0, got noise_force={noise_force}, noise_torque={noise_torque}"
        )
    moving = (
        np.zeros((0, 6))
        if moving_comp is None
        else _residual(moving_comp, moving_true_contact, "moving_comp")
    )
    rms = np.sqrt(np.mean(residual**2, axis=0))
    moving_rms = np.sqrt(np.mean(moving**2, axis=0)) if moving.size else np.full(6, _NAN)
    return CompensationMetrics(
        n_samples=int(residual.shape[0]),
        rms_force_N=rms[:3].tolist(),
        rms_torque_Nm=rms[3:].tolist(),
        max_force_error_N=float(np.max(np.abs(residual[:, :3]))),
        max_torque_error_Nm=float(np.max(np.abs(residual[:, 3:]))),
        moving_measured=bool(moving.size),
        moving_n_samples=int(moving.shape[0]),
        moving_rms_force_N=moving_rms[:3].tolist(),
        moving_rms_torque_Nm=moving_rms[3:].tolist(),
        moving_max_force_error_N=_max_or_nan(np.abs(moving[:, :3]).ravel()),
        moving_max_torque_error_Nm=_max_or_nan(np.abs(moving[:, 3:]).ravel()),
        noise_force_N=float(noise_force),
        noise_torque_Nm=float(noise_torque),
        identified=identified.to_dict(),
        true=true.to_dict(),
        G_error_N=identified.G - true.G,
        r_error_m=(identified.r - true.r).tolist(),
        f0_error_N=(identified.f0 - true.f0).tolist(),
        tau0_error_Nm=(identified.tau0 - true.tau0).tolist(),
    )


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


# ---------------------------------------------------------------------------------------------
# Experiment 3: hand guiding along a circle and a line


class PlanarPath(Protocol):
    """An ideal path in a plane: what the operator was asked to follow."""

    @property
    def kind(self) -> str:
        """A label: ``"circle"`` or ``"line"``."""

    @property
    def plane_normal(self) -> FloatArray:
        """Unit normal of the plane of motion, world, shape (3,)."""

    @property
    def origin(self) -> FloatArray:
        """A point of the path, world [m], shape (3,)."""

    @property
    def loop_length(self) -> float:
        """Length of a closed path [m] (arc lengths are modulo it); ``math.inf`` if open."""

    def deviation(self, points: npt.ArrayLike) -> FloatArray:
        """In-plane distance of each point from the path [m], (N, 3) → (N,)."""

    def distance(self, points: npt.ArrayLike) -> FloatArray:
        """Distance of each point from the path in 3-D [m], (N, 3) → (N,)."""

    def arc_length(self, points: npt.ArrayLike) -> FloatArray:
        """Arc length of each point's projection on the path from its start [m], (N,)."""

    def sample(self, count: int) -> FloatArray:
        """``count`` points along the path, world [m], shape (count, 3) (for plots)."""


def _in_plane(points: npt.ArrayLike, origin: FloatArray, normal: FloatArray) -> FloatArray:
    v = as_array(points, (-1, 3), "points") - origin
    projected: FloatArray = v - np.outer(v @ normal, normal)
    return projected


def _plane_basis(normal: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors spanning the plane; the first is world x projected when possible."""
    e = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = e - (e @ normal) * normal
    u /= np.linalg.norm(u)
    return u, np.cross(normal, u)


@dataclass(frozen=True)
class CirclePath:
    """A circle of ``radius`` about ``centre`` in the plane with unit normal ``normal``.

    Attributes:
        centre: Centre, world [m], shape (3,).
        radius: Radius [m], > 0.
        normal: Normal of the circle's plane, world (normalised on construction).
    """

    centre: FloatArray
    radius: float
    normal: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        centre = as_array(self.centre, (3,), "centre").copy()
        centre.setflags(write=False)
        object.__setattr__(self, "centre", centre)
        object.__setattr__(self, "normal", frozen(unit_vector(self.normal, "normal")))
        if not (math.isfinite(self.radius) and self.radius > 0.0):
            raise ParameterError(f"radius must be > 0 m, got {self.radius}")

    @property
    def kind(self) -> str:
        """``"circle"``."""
        return "circle"

    @property
    def plane_normal(self) -> FloatArray:
        """Unit normal of the circle's plane, shape (3,)."""
        return self.normal

    @property
    def origin(self) -> FloatArray:
        """The centre [m], shape (3,)."""
        return self.centre

    @property
    def loop_length(self) -> float:
        """The circumference 2πr [m]."""
        return 2.0 * math.pi * self.radius

    def deviation(self, points: npt.ArrayLike) -> FloatArray:
        """| ρ − radius | with ρ the in-plane distance from the centre [m], shape (N,)."""
        rho = np.linalg.norm(_in_plane(points, self.centre, self.normal), axis=1)
        deviation: FloatArray = np.abs(rho - self.radius)
        return deviation

    def distance(self, points: npt.ArrayLike) -> FloatArray:
        """√((ρ − radius)² + h²), h the height above the circle's plane [m], shape (N,)."""
        v = as_array(points, (-1, 3), "points") - self.centre
        height = v @ self.normal
        distance: FloatArray = np.hypot(self.deviation(points), height)
        return distance

    def arc_length(self, points: npt.ArrayLike) -> FloatArray:
        """radius · φ, φ in [0, 2π) the angle of the projection from the first point of
        :meth:`sample`, counter-clockwise about ``normal`` [m], shape (N,)."""
        v = _in_plane(points, self.centre, self.normal)
        u, w = _plane_basis(self.normal)
        phi = np.mod(np.arctan2(v @ w, v @ u), 2.0 * math.pi)
        arc: FloatArray = self.radius * phi
        return arc

    def sample(self, count: int) -> FloatArray:
        """``count`` points around the circle, the first and last equal, shape (count, 3)."""
        u, v = _plane_basis(self.normal)
        phi = np.linspace(0.0, 2.0 * math.pi, count)
        points: FloatArray = self.centre + self.radius * (
            np.outer(np.cos(phi), u) + np.outer(np.sin(phi), v)
        )
        return points


@dataclass(frozen=True)
class LinePath:
    """The segment from ``start`` along unit ``direction`` for ``length``, in a plane.

    Attributes:
        start: First point, world [m], shape (3,).
        direction: Direction of travel, world (normalised on construction).
        length: Length of the segment [m], > 0.
        normal: Normal of the plane of motion (normalised); must be perpendicular to direction.
    """

    start: FloatArray
    direction: FloatArray
    length: float
    normal: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    #: Largest |direction · normal| accepted.
    PERPENDICULAR_TOLERANCE = 1e-6

    def __post_init__(self) -> None:
        start = as_array(self.start, (3,), "start").copy()
        start.setflags(write=False)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "direction", frozen(unit_vector(self.direction, "direction")))
        object.__setattr__(self, "normal", frozen(unit_vector(self.normal, "normal")))
        if not (math.isfinite(self.length) and self.length > 0.0):
            raise ParameterError(f"length must be > 0 m, got {self.length}")
        if abs(float(self.direction @ self.normal)) > self.PERPENDICULAR_TOLERANCE:
            raise ParameterError(
                "direction must lie in the plane of motion (perpendicular to normal), "
                f"got direction·normal = {float(self.direction @ self.normal):.3g}"
            )

    @property
    def kind(self) -> str:
        """``"line"``."""
        return "line"

    @property
    def plane_normal(self) -> FloatArray:
        """Unit normal of the plane of motion, shape (3,)."""
        return self.normal

    @property
    def origin(self) -> FloatArray:
        """The start point [m], shape (3,)."""
        return self.start

    @property
    def loop_length(self) -> float:
        """``math.inf``: a segment is open."""
        return math.inf

    def deviation(self, points: npt.ArrayLike) -> FloatArray:
        """In-plane distance from the segment (its ends included) [m], shape (N,)."""
        v = _in_plane(points, self.start, self.normal)
        along = np.clip(v @ self.direction, 0.0, self.length)
        deviation: FloatArray = np.linalg.norm(v - np.outer(along, self.direction), axis=1)
        return deviation

    def distance(self, points: npt.ArrayLike) -> FloatArray:
        """Distance from the segment (its ends included) in 3-D [m], shape (N,)."""
        v = as_array(points, (-1, 3), "points") - self.start
        along = np.clip(v @ self.direction, 0.0, self.length)
        distance: FloatArray = np.linalg.norm(v - np.outer(along, self.direction), axis=1)
        return distance

    def arc_length(self, points: npt.ArrayLike) -> FloatArray:
        """(p − start) · direction [m], not clipped to the segment, shape (N,)."""
        arc: FloatArray = (as_array(points, (-1, 3), "points") - self.start) @ self.direction
        return arc

    def sample(self, count: int) -> FloatArray:
        """``count`` points from start to end, shape (count, 3)."""
        s = np.linspace(0.0, self.length, count)
        points: FloatArray = self.start + np.outer(s, self.direction)
        return points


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

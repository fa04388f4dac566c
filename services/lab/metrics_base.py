"""What the experiments' metrics share: the definitions' defaults and the helpers over a
recording (contact mask, runs of a mask, settling, the tip's velocity, the tool angle).

The definitions are in :mod:`.metrics`' docstring.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray
from comanip.errors import ParameterError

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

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

from .compensation_metrics import CompensationMetrics, compensation_metrics
from .contact_metrics import ContactMetrics, contact_metrics
from .guiding_metrics import GuidingMetrics, guiding_metrics, guiding_window, path_lag
from .guiding_paths import CirclePath, LinePath, PlanarPath
from .metrics_base import (
    CONTACT_LOSS_FRACTION,
    CONTACT_LOSS_S,
    DEFAULT_ANGLE_BAND_DEG,
    DEFAULT_CONTACT_FORCE_THRESHOLD_N,
    DEFAULT_FIRST_CONTACT_WINDOW_S,
    DEFAULT_FORCE_BAND_N,
    DEFAULT_GUIDING_SETTLE_S,
    DEFAULT_MARGIN_IN_M,
    DEFAULT_MARGIN_OUT_M,
    DEFAULT_MIN_PEAK_FORCE_N,
    DEFAULT_MOVED_TOLERANCE_M,
    DEFAULT_ON_PATH_TOLERANCE_M,
    DEFAULT_PEAK_RATIO,
    DEFAULT_PEAK_RELEASE,
    DEFAULT_SLIDING_SPEED_M_S,
    DEFAULT_STEADY_AFTER_CONTACT_S,
    DEFAULT_TARGET_MOVING_M_S,
    DEFAULT_TURNAROUND_PAD_S,
    DEFAULT_TURNAROUND_SPEED_M_S,
    tool_angle_deg,
)
from .multi_metrics import (
    MultiMetrics,
    SlidingFigures,
    Turnarounds,
    boundary_episodes,
    force_peaks,
    multi_metrics,
    turnarounds,
)

__all__ = [
    "CONTACT_LOSS_FRACTION",
    "CONTACT_LOSS_S",
    "DEFAULT_ANGLE_BAND_DEG",
    "DEFAULT_CONTACT_FORCE_THRESHOLD_N",
    "DEFAULT_FIRST_CONTACT_WINDOW_S",
    "DEFAULT_FORCE_BAND_N",
    "DEFAULT_GUIDING_SETTLE_S",
    "DEFAULT_MARGIN_IN_M",
    "DEFAULT_MARGIN_OUT_M",
    "DEFAULT_MIN_PEAK_FORCE_N",
    "DEFAULT_MOVED_TOLERANCE_M",
    "DEFAULT_ON_PATH_TOLERANCE_M",
    "DEFAULT_PEAK_RATIO",
    "DEFAULT_PEAK_RELEASE",
    "DEFAULT_SLIDING_SPEED_M_S",
    "DEFAULT_STEADY_AFTER_CONTACT_S",
    "DEFAULT_TARGET_MOVING_M_S",
    "DEFAULT_TURNAROUND_PAD_S",
    "DEFAULT_TURNAROUND_SPEED_M_S",
    "CirclePath",
    "CompensationMetrics",
    "ContactMetrics",
    "GuidingMetrics",
    "LinePath",
    "MultiMetrics",
    "PlanarPath",
    "SlidingFigures",
    "Turnarounds",
    "boundary_episodes",
    "compensation_metrics",
    "contact_metrics",
    "force_peaks",
    "guiding_metrics",
    "guiding_window",
    "multi_metrics",
    "path_lag",
    "tool_angle_deg",
    "turnarounds",
]

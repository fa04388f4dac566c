"""The contact-force ceiling: above it the controller stops pushing, holds, and latches.

The F/T fault at 90 % of the sensor's range (200 N on the default tool) protects the sensor,
not what the tool touches. A person guiding a tool over a part, or a limb, needs a bound tied
to the task: the design's default is max(2 f_d, f_d + 10 N) — 16 N at the 6 N setpoint — twice
the setpoint, and never closer to it than 10 N, so the force loop's ordinary overshoot and a
person's firm push through the handle do not trip it.

The bound is checked on the *unfiltered* compensated force (sensor_io's ``force_peak``, the
largest |f| of the readings folded into one state's wrench): the 5 Hz filter of §3.2 would
take about 5 robot periods to pass a step, the raw readings reach the controller at the tick
they were sampled in.

Pure logic; the controller latches ``contact_force_ceiling`` when :meth:`ForceCeiling.update`
says so, and a reset clears it only when the force is back below the bound
(:attr:`ForceCeiling.above`).
"""

from __future__ import annotations

import math

from comanip.errors import ParameterError

#: The ceiling is at least this far above the setpoint [N] (design.md's defaults).
MIN_MARGIN_N = 10.0
#: And at least this multiple of the setpoint [-].
SETPOINT_FACTOR = 2.0


def default_ceiling(setpoint: float) -> float:
    """max(2 f_d, f_d + 10 N) for the setpoint f_d [N] (design.md's default)."""
    if not (math.isfinite(setpoint) and setpoint >= 0.0):
        raise ParameterError(f"setpoint must be finite and >= 0 N, got {setpoint!r}")
    return max(SETPOINT_FACTOR * setpoint, setpoint + MIN_MARGIN_N)


class ForceCeiling:
    """Says when the contact force goes above the ceiling.

    Args:
        ceiling: The bound on |f| [N], > 0.
    """

    def __init__(self, ceiling: float) -> None:
        if not (math.isfinite(ceiling) and ceiling > 0.0):
            raise ParameterError(f"ceiling must be finite and > 0 N, got {ceiling!r}")
        self.ceiling = ceiling
        self.above = False
        """The newest force was above the ceiling (a reset keeps the fault while it is)."""
        self.peak = 0.0
        """The largest force seen above the ceiling since the last trip [N] (0 before one)."""

    def update(self, force: float) -> bool:
        """Take one contact force magnitude [N]; True at the reading that crosses the ceiling
        (once per excursion: it must fall back below before it trips again)."""
        was_above = self.above
        self.above = not force <= self.ceiling  # NaN counts as above: fail safe
        if self.above:
            self.peak = force if not was_above else max(self.peak, force)
        return self.above and not was_above

    def detail(self, force: float) -> str:
        """The fault's detail for people: the force against the bound."""
        return f"contact force {force:.1f} N above the ceiling {self.ceiling:.1f} N"

"""Where the tool touches, measured: the contact force's line of action meets the tool axis.

Not in the paper. Eq. 3 puts the contact point {C2} on the Z axis of {S2} at L − δx, with L and
k_s from the tool's description. A real tool is known to a tolerance (a few millimetres of
length, 10–15 % of spring stiffness), and the orientation loop turns the tool about the point
it believes is the tip: about a point 3 mm off, the real tip is dragged sideways, stick
friction builds up, tilts the measured force and so the estimated normal (``docs/choices.md``).

Sensor II measures the torque too. A point contact at p = d z (z the tool axis, d the distance
from the sensor's origin) with force f gives τ = d (z × f), so in the sensor frame (z = e₃)

    d = (z × f) · τ / |z × f|² = (f_x τ_y − f_y τ_x) / (f_x² + f_y²),

the least-squares distance along the axis (friction at the tip acts at the tip too, so it does
not bias d). A ball-ended tip of radius r is pushed through its centre, so d is the centre's
distance; the point the tool must turn about for the ball to roll rather than slide on the
surface is r further, the contact point. It is observable only while the force has a component
across the axis, |z × f|: with σ_τ the torque noise, one sample's d has σ_d = σ_τ / |z × f|.
The estimator averages d over the samples where |z × f| ≥ ``min_across_N`` and keeps, as the
tool's correction, the offset of the measured lever from the nominal one, so that it holds at
other forces and after the contact ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ParameterError


def axis_crossing(f: tuple[float, float, float], tau: tuple[float, float, float]) -> float:
    """d with τ ≈ d (e₃ × f): where a point force's line meets the sensor's Z axis, [m].

    Args:
        f: Contact force in the sensor frame [N].
        tau: Contact torque about the sensor's origin, sensor frame [N·m].

    Returns:
        The distance along +Z; NaN when the force is along the axis (|e₃ × f| = 0).
    """
    across2 = f[0] * f[0] + f[1] * f[1]
    if across2 == 0.0:
        return math.nan
    return (f[0] * tau[1] - f[1] * tau[0]) / across2


@dataclass(frozen=True)
class LeverEstimatorParams:
    """Settings of :class:`LeverEstimator`.

    Attributes:
        min_across_N: Smallest force across the tool axis that measures the lever [N]: at the
            default sensor's torque noise (0.7 mN·m) one sample then has σ_d ≈ 1.4 mm.
        time_constant_s: Averaging time of the lever's offset [s].
        max_offset_m: Largest believable offset from the nominal lever [m]; a larger one is not
            a point contact at the tip (the tool's side touching, a cable) and is ignored.
    """

    min_across_N: float = 0.5
    time_constant_s: float = 0.5
    max_offset_m: float = 0.02

    def __post_init__(self) -> None:
        for name in ("min_across_N", "time_constant_s", "max_offset_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name}: must be finite and > 0, got {value}")


class LeverEstimator:
    """The offset of the measured contact lever from the nominal L − δx, averaged in time.

    Args:
        tool_length: Nominal L [m].
        spring_stiffness: Nominal k_s [N/m] (δx = |f_z| / k_s, Eq. 2).
        params: Gate and averaging.
        tip_radius: Radius of the tip's ball [m] (0: a point).
    """

    def __init__(
        self,
        tool_length: float,
        spring_stiffness: float,
        params: LeverEstimatorParams | None = None,
        tip_radius: float = 0.0,
    ) -> None:
        if not (math.isfinite(tool_length) and tool_length > 0.0):
            raise ParameterError(f"tool_length: must be finite and > 0, got {tool_length}")
        if not (math.isfinite(spring_stiffness) and spring_stiffness > 0.0):
            raise ParameterError(f"spring_stiffness: must be > 0, got {spring_stiffness}")
        if not (math.isfinite(tip_radius) and 0.0 <= tip_radius < tool_length):
            raise ParameterError(f"tip_radius: must be in [0, tool_length), got {tip_radius}")
        self.tool_length = tool_length
        self.spring_stiffness = spring_stiffness
        self.tip_radius = tip_radius
        self.params = params or LeverEstimatorParams()
        self.offset = 0.0
        """The current correction to the nominal lever [m] (0 until measured)."""
        self.samples = 0
        """How many samples have measured it."""

    def update(self, wrench_sensor: tuple[float, ...], dt: float) -> float:
        """Take one compensated tool wrench in contact; return the lever offset [m].

        Args:
            wrench_sensor: [f; τ] of the contact in {S2}, about its origin [N, N·m].
            dt: Time since the previous wrench [s], > 0.
        """
        fx, fy, fz, tx, ty, tz = wrench_sensor
        across = math.hypot(fx, fy)
        if across < self.params.min_across_N:
            return self.offset
        d = axis_crossing((fx, fy, fz), (tx, ty, tz)) + self.tip_radius
        nominal = self.tool_length - abs(fz) / self.spring_stiffness
        offset = d - nominal
        if not math.isfinite(offset) or abs(offset) > self.params.max_offset_m:
            return self.offset
        gain = dt / (self.params.time_constant_s + dt)
        self.offset += gain * (offset - self.offset)
        self.samples += 1
        return self.offset

"""Where the tool touches, measured: the contact force's line of action meets the tool axis.

Not in the paper. Eq. 3 puts the contact point {C2} on the Z axis of {S2} at L − δx, with L and
k_s from the tool's description. A real tool is known to a tolerance (a few millimetres of
length, 10–15 % of spring stiffness), and the orientation loop turns the tool about the point
it believes is the tip: about a point 3 mm off, the real tip is dragged sideways, stick
friction builds up, tilts the measured force and so the estimated normal (``docs/choices.md``).

Sensor II measures the torque too. A point contact at p = d z (z the tool axis, d the distance
from the sensor's origin) with force f gives τ = d (z × f), so in the sensor frame (z = e₃)

    d = (z × f) · τ / |z × f|² = (f_x τ_y − f_y τ_x) / (f_x² + f_y²),

the least-squares distance along the axis. A ball-ended tip of radius r is pushed through its
centre, so d is the centre's distance; the point the tool must turn about for the ball to roll
rather than slide on the surface is r further, the contact point. It is observable only while
the force has a component across the axis, |z × f|: with σ_τ the torque noise, one sample's d
has σ_d = σ_τ / |z × f|, and a torque bias b (the compensation's residual, a few mN·m in a
lab) biases it by b / |z × f|.

So the estimator is the least-squares fit over the samples, each weighted by |z × f|² (what
the ratio's variance asks for): Σ |z × f|² (d − d_nom) / (Σ |z × f|² + w₀), its sums decaying
with ``memory_s``. The samples of a tool turning from 19° to the normal dominate it, those of a
nearly aligned tool (where a torque bias of 1 mN·m at 0.5 N across moves d by 2 mm) barely
move it, and the prior w₀ keeps the nominal lever until a few well-conditioned samples have
spoken. It keeps, as the tool's correction, the offset of the measured lever from the nominal
one, so that it holds at other forces and after the contact ends.

Measured (``docs/choices.md``): the friction at a ball tip acts r off its centre and biases d
by about 1 mm at μ = 0.1; the compensation's residual with identified loads about 2 mm.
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
        memory_s: Time constant with which old samples are forgotten while new ones arrive [s]:
            long against a contact's alignment, so that the lever measured while the tool
            turned is kept once it is aligned (then no sample passes the gate, nothing decays).
        prior_weight_N2: w₀, the weight of the nominal lever in the fit [N²]: the sum of
            |z × f|² the samples need to move the estimate half-way (4 N²: one sample at
            2 N across, 16 at 0.5 N).
        max_offset_m: Largest believable offset from the nominal lever [m]; a larger one is not
            a point contact at the tip (the tool's side touching, a cable) and is ignored.
    """

    min_across_N: float = 0.5
    memory_s: float = 10.0
    prior_weight_N2: float = 4.0
    max_offset_m: float = 0.02

    def __post_init__(self) -> None:
        for name in ("min_across_N", "memory_s", "prior_weight_N2", "max_offset_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name}: must be finite and > 0, got {value}")


class LeverEstimator:
    """The offset of the measured contact lever from the nominal L − δx, a weighted fit.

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
        self._weighted = 0.0  # Σ |z × f|² (d − d_nom), decayed
        self._weight = 0.0  # Σ |z × f|², decayed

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
        keep = math.exp(-dt / self.params.memory_s)
        weight = across * across
        self._weighted = keep * self._weighted + weight * offset
        self._weight = keep * self._weight + weight
        self.offset = self._weighted / (self._weight + self.params.prior_weight_N2)
        self.samples += 1
        return self.offset

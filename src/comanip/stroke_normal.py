"""The contact normal from a tip that slid out and back: friction cancels, no chord needed.

sensor_io's sliding normal takes the force's component along the tip's travel out (kinetic
friction lies along it). Its error along the travel is the chord's tilt out of the surface, one
to one: the nominal tip's height carries δx's error (the spring's stiffness known to some
per cent, the force's noise), ±0.4° over a 3 mm stroke. A stroke that comes back along the same
line tells the normal apart without any direction of travel: the friction flips sign with the
travel, the normal reaction does not. So the force's unit direction, sample by sample, is fitted
as

    u = a + b s + c σ,

s the tip's position along the line and σ = ±1 the leg: c is the friction, atan μ_k to either
side; a + b s the normal at s, b its turn along the line (the surface's curvature). The normal
where the tip stopped is a + b s there, whatever μ_k, the path's height and each leg's normal
force (the force loop holds one leg a few per cent harder than the other; a fit of forces
rather than directions would leave that few per cent of the friction in). Under
``MIN_CURVATURE`` the slope is the fit's noise and the fit is redone as u = a + c σ: the normal
of the legs' middle (half a 3 mm stroke from its ends, nothing on a plane).

**Across the tool's axis, from the torque.** The force channels' cross-talk (±0.5 % of the
load on each other channel, what a datasheet's 1 % measurement uncertainty leaves) tilts the
force read with the tool 10° off the normal by 0.25° (p50), 0.47° (p95) — gravity, the only
load calibration has, cannot tell it from the mounting. A ball tip is pushed through its
centre, on the tool's axis at the lever d (L − r − δx), so the contact's torque about the
sensor is τ = d (a × f): the force across the axis is (τ × a) / d, read on the torque channels,
whose coupling from the 3 N along the axis is 20 times smaller. What this costs is the lever's
tolerance (a tool 3 mm off its drawing: 2 % of the across force, 0.2° at 10°); what the force
along the axis is, the force channels still say (their cross-talk changes its size, not the
direction). Only for a point or ball contact; a tool that touches with a face has no such
lever (sensor_io's ``stroke_torque``).

A leg's first ``settle_s`` is left out: the fast filter's lag and the breakaway from static to
kinetic friction (at a turnaround the force swings through zero). Only the newest leg of each
sign is kept, and the two must be one back-and-forth (the newer begun within ``max_gap_s`` of
the older's end, both over common ground): a person's drag after the probe's stroke is not its
pair. No I/O; sensor_io feeds it once a robot state (``services/sensor_io/core.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import vec3
from ._typing import FloatArray

#: Share of the longer leg's extent that the two legs must cover both: out and back over the
#: same ground (a stroke that ends where it began covers all of it).
MIN_OVERLAP = 0.5

#: Smallest turn of the normal along the line [rad/m] taken for the surface's curvature (a
#: radius under 0.2 m); below it the slope is the fit's noise (about 1 rad/m over a 3 mm stroke).
MIN_CURVATURE = 5.0

#: Smallest |cos| between a sliding direction and the stroke's line for the sample to count on
#: a leg (25°: the stroke projected on a surface turning under it stays well within).
LINE_COSINE = math.cos(math.radians(25.0))


@dataclass
class _Leg:
    """One leg: when it began and last moved, its extent along the line, and the sum of its
    settled forces and torques, their count and extent."""

    start: float
    last: float
    begin: float
    xtx: FloatArray = field(default_factory=lambda: np.zeros((3, 3)))
    xtu: FloatArray = field(default_factory=lambda: np.zeros((3, 3)))
    count: int = 0
    low: float = math.inf
    high: float = -math.inf
    reach_low: float = math.inf
    reach_high: float = -math.inf

    def __post_init__(self) -> None:
        self.reach_low = self.reach_high = self.begin

    def extend(self, stamp: float, s: float) -> None:
        self.last = stamp
        self.reach_low = min(self.reach_low, s)
        self.reach_high = max(self.reach_high, s)

    def add(self, s: float, sigma: float, direction: FloatArray) -> None:
        x = np.array((1.0, s, sigma))
        self.xtx += np.outer(x, x)
        self.xtu += np.outer(x, direction)
        self.count += 1
        self.low = min(self.low, s)
        self.high = max(self.high, s)


class StrokeNormal:
    """The normal from the newest two opposite legs of a tip sliding along one line.

    Args:
        min_samples: Settled samples each leg needs before the pair gives a normal.
        min_length_m: Length along the line that each leg's settled samples must cover [m].
        reach_m: How far beyond the legs' span a tip may be and still get their normal [m]
            (the tip decelerates to its stop after its last moving sample).
        settle_s: Time from a leg's first sample before its samples count [s].
        max_gap_s: Longest pause between the older leg's last motion and the newer leg's
            first for the two to be one back-and-forth [s].
    """

    def __init__(
        self,
        min_samples: int,
        min_length_m: float,
        reach_m: float,
        settle_s: float,
        max_gap_s: float = 0.5,
    ) -> None:
        if (
            min_samples < 1
            or not min_length_m > 0.0
            or not reach_m >= 0.0
            or not settle_s >= 0.0
            or not max_gap_s >= 0.0
        ):
            raise ValueError(
                "StrokeNormal: min_samples >= 1, min_length_m > 0, reach_m >= 0, "
                "settle_s >= 0 and max_gap_s >= 0 needed"
            )
        self.max_gap_s = max_gap_s
        self.min_samples = min_samples
        self.min_length_m = min_length_m
        self.reach_m = reach_m
        self.settle_s = settle_s
        self.clear()

    def clear(self) -> None:
        """Forget the line and both legs (contact lost, or the travel left the line)."""
        self._origin: vec3.Vec3 | None = None
        self._line: vec3.Vec3 | None = None
        self._legs: dict[float, _Leg] = {}
        self._sign = 0.0

    def _s(self, tip: vec3.Vec3) -> float:
        o, line = self._origin, self._line
        assert o is not None and line is not None
        return vec3.dot((tip[0] - o[0], tip[1] - o[1], tip[2] - o[2]), line)

    def push(
        self,
        stamp: float,
        tip: vec3.Vec3,
        direction: vec3.Vec3 | None,
        force: vec3.Vec3,
        torque: vec3.Vec3 = (0.0, 0.0, 0.0),
        axis: vec3.Vec3 | None = None,
        lever: float = 0.0,
    ) -> None:
        """One robot state: its stamp [s], the tip (world), the unit direction it moves now
        (None when it does not: nothing is added, the leg goes on) and the contact force
        (world)."""
        if direction is None:
            return
        line = self._line
        if line is None:
            self._origin, self._line = tip, direction
            line = direction
        cos = vec3.dot(direction, line)
        if abs(cos) < LINE_COSINE:  # travel across the line: a new line from here
            self.clear()
            self._origin, self._line, cos = tip, direction, 1.0
        sigma = 1.0 if cos > 0.0 else -1.0
        s = self._s(tip)
        if sigma != self._sign:  # a new leg replaces the older one of its sign
            self._legs[sigma] = _Leg(stamp, stamp, s)
            self._sign = sigma
        leg = self._legs[sigma]
        leg.extend(stamp, s)
        if stamp - leg.start >= self.settle_s:
            f = np.array(force)
            if axis is not None and lever > 0.0:
                a = np.array(axis)
                f = (f @ a) * a + np.cross(np.array(torque), a) / lever
            size = float(np.linalg.norm(f))
            if size > 0.0 and math.isfinite(size):
                leg.add(s, sigma, f / size)

    def normal_at(self, tip: vec3.Vec3) -> FloatArray | None:
        """The unit normal from the two legs for a tip stopped at ``tip``; None until both
        have ``min_samples`` settled samples over ``min_length_m``, or with the tip further
        than ``reach_m`` off their span.

        With the tool's unit ``axis`` (world) and ``lever`` > 0, the distance from the sensor's
        origin to the tip ball's centre along it [m], each leg's force across the axis is its
        torque's, (τ × axis) / lever (module docstring); else the force's own.
        """
        out, back = self._legs.get(1.0), self._legs.get(-1.0)
        if out is None or back is None or self._line is None:
            return None
        if min(out.count, back.count) < self.min_samples:
            return None
        if min(out.high - out.low, back.high - back.low) < self.min_length_m:
            return None
        older, newer = (out, back) if out.start < back.start else (back, out)
        if newer.start - older.last > self.max_gap_s:
            return None  # not one back-and-forth: a drag long after a stroke
        low, high = max(out.reach_low, back.reach_low), min(out.reach_high, back.reach_high)
        longer = max(out.reach_high - out.reach_low, back.reach_high - back.reach_low)
        if high - low < MIN_OVERLAP * longer:
            return None  # the legs cover different ground (and so, on a curve, normals)
        s, reach = self._s(tip), self.reach_m
        if not low - reach <= s <= high + reach:
            return None
        xtx, xtu = out.xtx + back.xtx, out.xtu + back.xtu
        coeffs = np.linalg.solve(xtx, xtu)  # rows a, b, c of u = a + b s + c σ
        if float(np.linalg.norm(coeffs[1])) >= MIN_CURVATURE:
            reaction = coeffs[0] + s * coeffs[1]  # the normal turns along the line
        else:
            # A plane, the slope the fit's noise: u = a + c σ, a the legs' mean normal.
            keep = [0, 2]
            reaction = np.linalg.solve(xtx[np.ix_(keep, keep)], xtu[keep])[0]
        size = float(np.linalg.norm(reaction))
        if not size > 0.0 or not math.isfinite(size):
            return None
        normal: FloatArray = reaction / size
        return normal


__all__ = ["StrokeNormal"]

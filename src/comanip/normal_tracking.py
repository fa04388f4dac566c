"""Following a surface that turns under a moving tool: the normal's rate and a lead on its lag.

Eq. (28) gives n from the contact force; sensor_io low-passes the force whose direction is n
(``normal_cutoff_hz``, 1 Hz: a 2nd-order Butterworth), which averages friction chatter out but
delays n by about √2 / (2π f_c) = 0.23 s. On a surface whose normal turns at ω (ω = v κ: a tool
sliding at v over a radius 1/κ), the estimate then trails the normal by ω · 0.23 s, and the
orientation loop ω_r = k_angle θ of :mod:`comanip.safety` trails its input by ω / k_angle more:
at 0.02 m/s on a 0.1 m sphere (ω = 0.2 rad/s) 2.6° + 5.7°, on a 5 cm cylinder twice that.

:class:`NormalTracker` takes the published normals tick by tick and returns

* ω_n, the rate at which n turns, from the chord of n over ``window_s`` (n_old × n_new / Δt,
  the rotation taking one to the other, perpendicular to both); and
* n ahead: n turned on by ω_n · ``lead_s``, where the filtered estimate lags.

The safety service aims the tool at n ahead and adds ω_n to its turning speed (feed-forward),
so the orientation loop only has to correct what the feed-forward misses. On a plane ω_n is
noise: |ω_n| below ``min_rate`` counts as zero, so the paper's behaviour on a plane is kept.

Only a turn the tip's travel explains is fed forward. When the tool turns about a stuck tip
(experiment 2's alignment), the measured force — friction included — turns with it, and
feeding that forward would turn the tool further: a loop with itself. So the rate is taken
only while the tip slides (its tangential speed over the window above ``min_speed``), only its
component about n × v̂ (a surface turning under a tip moving along v̂ turns n about that axis),
and at most ``max_curvature`` · |v_t|.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pinocchio as pin

from comanip import vec3
from comanip._typing import FloatArray
from comanip.errors import ParameterError


def _rotate(n: FloatArray, omega: FloatArray, angle_scale: float) -> FloatArray:
    """n turned by the rotation vector ω · ``angle_scale`` (Pinocchio's ``exp3``), unit."""
    rotation = omega * angle_scale
    if not rotation.any():
        return n
    turned = pin.exp3(rotation) @ n
    out: FloatArray = turned / vec3.norm(turned.tolist())
    return out


class NormalTracker:
    """The contact normal's rate of turn and the normal a lead ahead.

    Args:
        lead_s: How far ahead to turn n [s] (the normal filter's delay), >= 0.
        window_s: The chord of n over this long gives the rate [s], > 0.
        min_rate: Rates below this are taken as zero [rad/s], >= 0.
        max_rate: The rate is capped at this [rad/s], > 0.
        min_speed: The tip slides above this tangential speed [m/s], > 0.
        max_curvature: The rate is at most this times the tip's speed [1/m], > 0.
    """

    def __init__(
        self,
        lead_s: float,
        window_s: float,
        min_rate: float,
        max_rate: float,
        min_speed: float = 0.005,
        max_curvature: float = 50.0,
    ) -> None:
        if not (min_speed > 0.0 and max_curvature > 0.0):
            raise ParameterError("min_speed and max_curvature must be > 0")
        for name, value, low in (
            ("lead_s", lead_s, 0.0),
            ("min_rate", min_rate, 0.0),
        ):
            if not (math.isfinite(value) and value >= low):
                raise ParameterError(f"{name} must be finite and >= 0, got {value!r}")
        for name, value in (("window_s", window_s), ("max_rate", max_rate)):
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name} must be finite and > 0, got {value!r}")
        self.lead_s = lead_s
        self.window_s = window_s
        self.min_rate = min_rate
        self.max_rate = max_rate
        self.min_speed = min_speed
        self.max_curvature = max_curvature
        self._history: deque[tuple[float, FloatArray, FloatArray]] = deque()
        self.rate = np.zeros(3)

    def reset(self) -> None:
        """Out of contact: no history, no rate."""
        self._history.clear()
        self.rate = np.zeros(3)

    def update(
        self, t: float, normal: FloatArray, tip: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Take the normal and the tip's position [m] at time ``t`` [s]; returns
        (n ahead, ω_n [rad/s])."""
        history = self._history
        history.append((t, normal, tip))
        while len(history) > 1 and t - history[0][0] > self.window_s:
            history.popleft()
        t0, n0, tip0 = history[0]
        span = t - t0
        rate = np.zeros(3)
        if span >= 0.5 * self.window_s:
            # The 3-vector algebra on floats (comanip.vec3): numpy's bits, without np.cross's
            # 10–25 µs a call.
            travel = ((tip - tip0) / span).tolist()
            n = normal.tolist()
            along_n = vec3.dot(travel, n)
            v_t = [travel[i] - along_n * n[i] for i in range(3)]
            speed = vec3.norm(v_t)
            axis = vec3.cross(n0.tolist(), n)
            s = vec3.norm(axis)
            if speed >= self.min_speed and s > 0.0:
                # The turn a moving tip explains.
                about = vec3.cross(n, [v / speed for v in v_t])
                angle = math.atan2(s, vec3.dot(n0.tolist(), n))
                along = vec3.dot([a / s for a in axis], about) * angle / span
                cap = min(self.max_rate, self.max_curvature * speed)
                if abs(along) >= self.min_rate:
                    rate = np.array(about) * max(-cap, min(cap, along))
        self.rate = rate
        return _rotate(normal, rate, self.lead_s), rate

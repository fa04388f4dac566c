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

:class:`PathNormalTracker` (``normal_lead_from_path``, off by default) takes the lag and the rate
from the path instead: while the tip slides, sensor_io's estimate is the normal at the middle
of the chord of the tip's last ``sliding_window_s`` (the chord of an arc is the tangent at its
middle), so its lag is half that chord, an arc length, not a time. It measures the curvature
κ̂ along the travel (the estimate's turn about n × v̂ over the distance the chord's middle
travelled in the last ``window_s``), leads by κ̂ · |chord| / 2 and feeds κ̂ v forward, v the
tip's speed over the last 50 ms; κ̂ is taken from normals measured since the tip broke away only
(the stuck friction's tilt that sensor_io takes out at the breakaway would read as a turn of the
wrong sign). On curves it follows the normal much closer; on planes the estimate's wobble in
the first millimetres after a breakaway (a short chord) reads as curvature and turns the tool
(docs/choices.md has both sets of figures).
"""

from __future__ import annotations

import bisect
import math
from collections import deque

import numpy as np

from comanip import vec3
from comanip._typing import FloatArray
from comanip.errors import ParameterError


def _rotate(n: FloatArray, omega: FloatArray, angle_scale: float) -> FloatArray:
    """n turned by the rotation vector ω · ``angle_scale``, unit.

    Rodrigues on floats, n cos θ + (k × n) sin θ + k (k · n)(1 − cos θ) with θ k the rotation
    vector: Pinocchio's ``exp3`` applied to n to rounding (tests hold them to 1e-15), for a
    fifth of the cost of building the matrix through Pinocchio and multiplying it in numpy.
    """
    r0, r1, r2 = (omega * angle_scale).tolist()
    theta = math.sqrt((r0 * r0 + r1 * r1) + r2 * r2)
    if theta == 0.0:
        return n
    k0, k1, k2 = r0 / theta, r1 / theta, r2 / theta
    a, b, c = n.tolist()
    cos, sin = math.cos(theta), math.sin(theta)
    along = (k0 * a + k1 * b + k2 * c) * (1.0 - cos)
    x = a * cos + (k1 * c - k2 * b) * sin + k0 * along
    y = b * cos + (k2 * a - k0 * c) * sin + k1 * along
    z = c * cos + (k0 * b - k1 * a) * sin + k2 * along
    size = math.sqrt((x * x + y * y) + z * z)
    return np.array([x / size, y / size, z / size])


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


class PathNormalTracker:
    """The normal's lead and rate from the path's geometry: the curvature κ̂ along the travel.

    sensor_io's estimate while sliding is the normal at the middle of the chord of the tip's
    last ``path_window_s`` (the chord of an arc is the tangent at its middle), whatever the
    tip's speed. So its lag is an arc length, half the chord, not a time: the lead is
    κ̂ · |chord| / 2. The curvature κ̂ is the estimate's turn about n × v̂ over the travel of
    that middle during the last ``window_s``, and the rate fed forward is κ̂ times the tip's
    speed now (over ``speed_window_s``), so a tip breaking away from rest turns the tool at once
    with its speed, where the chord of n in time (:class:`NormalTracker`) starts from zero.

    Args:
        path_window_s: sensor_io's ``sliding_window_s`` [s], > 0.
        window_s: The estimate's turn is taken over this long [s], > 0.
        min_rate: Rates below this are taken as zero [rad/s], >= 0.
        max_rate: The rate is capped at this [rad/s], > 0.
        min_speed: The tip slides above this tangential speed [m/s], > 0.
        max_curvature: |κ̂| is at most this [1/m], > 0.
        min_travel: The middle must travel this far in ``window_s`` for a κ̂ [m], > 0.
        speed_window_s: The tip's speed now is taken over this long [s], > 0.
        min_chord: The tip slides once the chord is this long (sensor_io's
            ``sliding_distance_m``) [m], > 0.
    """

    def __init__(
        self,
        path_window_s: float,
        window_s: float,
        min_rate: float,
        max_rate: float,
        min_speed: float = 0.005,
        max_curvature: float = 50.0,
        min_travel: float = 1e-3,
        speed_window_s: float = 0.05,
        min_chord: float = 0.001,
    ) -> None:
        for name, value in (
            ("path_window_s", path_window_s),
            ("window_s", window_s),
            ("max_rate", max_rate),
            ("min_speed", min_speed),
            ("max_curvature", max_curvature),
            ("min_travel", min_travel),
            ("speed_window_s", speed_window_s),
            ("min_chord", min_chord),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(min_rate) and min_rate >= 0.0):
            raise ParameterError(f"min_rate must be finite and >= 0, got {min_rate!r}")
        self.path_window_s = path_window_s
        self.window_s = window_s
        self.min_rate = min_rate
        self.max_rate = max_rate
        self.min_speed = min_speed
        self.max_curvature = max_curvature
        self.min_travel = min_travel
        self.speed_window_s = speed_window_s
        self.min_chord = min_chord
        self._times: list[float] = []
        self._normals: list[list[float]] = []
        self._tips: list[list[float]] = []
        self._start = 0
        self._since: float | None = None  # when the tip broke away (slides since), or None
        self.rate = np.zeros(3)
        self.curvature = 0.0

    def reset(self) -> None:
        """Out of contact: no history, no rate."""
        self._times.clear()
        self._normals.clear()
        self._tips.clear()
        self._start = 0
        self._since = None
        self.rate = np.zeros(3)
        self.curvature = 0.0

    def _at(self, t: float) -> int | None:
        """The index of the newest sample at or before ``t``, None if there is none."""
        i = bisect.bisect_right(self._times, t, lo=self._start) - 1
        return i if i >= self._start else None

    def update(
        self, t: float, normal: FloatArray, tip: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Take the normal and the tip's position [m] at time ``t`` [s]; returns
        (n ahead, ω_n [rad/s])."""
        n = normal.tolist()
        p = tip.tolist()
        self._times.append(t)
        self._normals.append(n)
        self._tips.append(p)
        horizon = t - self.window_s - self.path_window_s - 0.05
        while self._start < len(self._times) - 1 and self._times[self._start] < horizon:
            self._start += 1
        if self._start > 4096:
            del self._times[: self._start], self._normals[: self._start], self._tips[: self._start]
            self._start = 0
        self.rate = np.zeros(3)
        self.curvature = 0.0
        i_speed = self._at(t - self.speed_window_s)
        if i_speed is None or t - self._times[i_speed] <= 0.0:
            return normal, self.rate
        tips = self._tips
        span = t - self._times[i_speed]
        speed = vec3.norm(_tangential([(p[k] - tips[i_speed][k]) / span for k in range(3)], n))
        i_old = self._at(t - self.path_window_s)
        if i_old is None:
            return normal, self.rate
        chord = _tangential([p[k] - tips[i_old][k] for k in range(3)], n)
        length = vec3.norm(chord)
        if speed < self.min_speed or length < self.min_chord:
            self._since = None
            return normal, self.rate
        if self._since is None:
            # Breaking away: the normals measured at rest carry the stuck friction's tilt,
            # which sensor_io takes out once its chord is min_chord long; differenced with the
            # sliding ones they would read as a turn. The turn is taken from here on only.
            self._since = t
        t_prev = max(t - self.window_s, self._since)
        i_prev, i_prev_old = self._at(t_prev), self._at(t_prev - self.path_window_s)
        if i_prev is None or i_prev_old is None:
            return normal, self.rate
        about = vec3.cross(n, [c / length for c in chord])  # n turns about n × v̂ when convex
        middle_travel = _tangential(
            [
                0.5 * (p[k] + tips[i_old][k] - tips[i_prev][k] - tips[i_prev_old][k])
                for k in range(3)
            ],
            n,
        )
        ds = vec3.norm(middle_travel)
        if ds < self.min_travel:
            return normal, self.rate
        n0 = self._normals[i_prev]
        axis = vec3.cross(n0, n)
        s = vec3.norm(axis)
        turn = math.atan2(s, vec3.dot(n0, n))
        along = vec3.dot(axis, about) / s * turn if s > 0.0 else 0.0
        curvature = max(-self.max_curvature, min(self.max_curvature, along / ds))
        rate = curvature * speed
        if abs(rate) < self.min_rate:
            return normal, self.rate
        rate = max(-self.max_rate, min(self.max_rate, rate))
        self.curvature = curvature
        self.rate = np.array(about) * rate
        return _rotate(normal, np.array(about), curvature * 0.5 * length), self.rate


def _tangential(v: list[float], n: list[float]) -> list[float]:
    """v without its part along the unit n."""
    along = vec3.dot(v, n)
    return [v[k] - along * n[k] for k in range(3)]

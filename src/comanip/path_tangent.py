"""The direction a sliding tip moves, from its recent path: a local fit, not a chord.

sensor_io takes the kinetic friction out of the contact force along the tip's direction of
travel (docs/choices.md). On a plane any chord of the path is that direction. On a curve the
chord over a window T is the tangent at the window's middle, T/2 old: removing the force's part
along it leaves the normal of T/2 ago, on a 0.1 m sphere at 0.02 m/s (0.2 rad/s) 2.9° behind for
T = 0.5 s. A least-squares quadratic through the same samples, p(τ) = a + b τ + c τ² with
τ = t − t_now, moves along b + 2 c τ: the tangent at any τ of the window, exact for a path of
constant acceleration (on a circle at constant speed off by a fraction of (ω T)², 0.05° there),
and every sample averages the tip's noise — least at the window's end, so the slope is taken a
little before it.

Off by default in sensor_io (``sliding_fit``): the fit's direction error passes into the normal
one to one, and on experiment 4's plane its noise cost more than the chord's lag saves on a
curve (docs/choices.md).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from comanip._typing import FloatArray


def path_tangent(t: FloatArray, points: FloatArray, age: float = 0.0) -> FloatArray | None:
    """The unit velocity direction ``age`` before the newest sample of a path (module
    docstring).

    Args:
        t: Sample times [s], increasing, (N,).
        points: Positions [m], (N, 3).
        age: How long before the newest sample [s], >= 0 (the fit's end is its noisiest
            point: a little back, the slope averages more samples on both sides).

    Returns:
        The unit direction, or None with fewer than 3 samples, no time span or no motion.
    """
    if len(t) < 3 or len(t) != len(points):
        return None
    tau = t - t[-1]
    span = float(-tau[0])
    if span <= 0.0:
        return None
    s = tau / span  # scaled to [-1, 0] for conditioning
    A = np.stack((np.ones_like(s), s, s * s), axis=1)
    coeffs, _, rank, _ = np.linalg.lstsq(A, points - points[-1], rcond=None)
    if rank < 3:
        return None
    velocity = coeffs[1] - 2.0 * coeffs[2] * (age / span)
    size = float(np.linalg.norm(velocity))
    if size == 0.0 or not np.isfinite(size):
        return None
    out: FloatArray = velocity / size
    return out


class WindowSlope:
    """The least-squares velocity of a path over the last ``window`` seconds, by running sums.

    p(t) ≈ a + b t over the samples in the window; ``b`` is the mean velocity, tangent at the
    window's middle like the chord from its first sample to its last, but every sample
    averages the noise where the chord takes it from two: the tip's position jitters with the
    spring's δx (the force's noise over k_s), which tilts a chord out of the surface
    (``docs/choices.md``).

    Times and positions are summed relative to the window's first sample since it was last
    empty, and the sums are rebuilt from the samples every ``REBUILD`` pushes, so a long slide
    loses no precision.

    Args:
        window: The window's length [s] > 0: a sample older than the newest by more than this
            is dropped.
    """

    REBUILD = 1024

    def __init__(self, window: float) -> None:
        if not window > 0.0:
            raise ValueError(f"window must be > 0 s, got {window!r}")
        self.window = window
        self._samples: deque[tuple[float, FloatArray]] = deque()
        self.clear()

    def clear(self) -> None:
        """Forget every sample."""
        self._samples.clear()
        self._t0 = 0.0
        self._p0 = np.zeros(3)
        self._st = 0.0
        self._stt = 0.0
        self._sp = np.zeros(3)
        self._stp = np.zeros(3)
        self._pushes = 0

    def __len__(self) -> int:
        return len(self._samples)

    def push(self, t: float, p: FloatArray) -> None:
        """Add the sample (t, p), newest; drop those older than t − window."""
        samples = self._samples
        if not samples:
            self._t0, self._p0 = t, np.array(p, dtype=float)
        samples.append((t, p))
        self._accumulate(t, p, 1.0)
        while len(samples) > 1 and t - samples[0][0] > self.window:
            old_t, old_p = samples.popleft()
            self._accumulate(old_t, old_p, -1.0)
        self._pushes += 1
        if self._pushes % self.REBUILD == 0:
            self._rebuild()

    def slope(self) -> FloatArray | None:
        """The fitted velocity [m/s], (3,); None with fewer than 3 samples or no time span."""
        n = len(self._samples)
        if n < 3:
            return None
        var = self._stt - self._st * self._st / n
        if not var > 0.0:
            return None
        out: FloatArray = (self._stp - self._st * self._sp / n) / var
        return out

    def _accumulate(self, t: float, p: FloatArray, sign: float) -> None:
        tau = t - self._t0
        rel = np.asarray(p) - self._p0
        self._st += sign * tau
        self._stt += sign * tau * tau
        self._sp += sign * rel
        self._stp += sign * tau * rel

    def _rebuild(self) -> None:
        first_t, first_p = self._samples[0]
        self._t0, self._p0 = first_t, np.array(first_p, dtype=float)
        self._st, self._stt = 0.0, 0.0
        self._sp, self._stp = np.zeros(3), np.zeros(3)
        for t, p in self._samples:
            self._accumulate(t, p, 1.0)

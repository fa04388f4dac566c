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

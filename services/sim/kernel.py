"""The sim's per-step arithmetic compiled: the sensors' readings, the speedJ servo, the tremor.

Every physics step the sim evaluated, in Python floats, what a real lab does in hardware: each
F/T sensor's reading (the sensitivity matrix, offset, drift, noise, resolution, range), the UR's
speedJ servo (delay, lag, acceleration limit, the reference's integral) and the person's
tremor and impedance wander (sums of sinusoids). That was some 100–150 µs of Python a 500 Hz
tick for a few hundred flops, several times MuJoCo's own physics. Here each is one compiled call
on float64 arrays the caller owns:

* :func:`measure` — one reading of one sensor from MuJoCo's sensor data
  (:meth:`.sensors.SensorSimulator.measure`);
* :func:`servo_rows` — the servo's inputs of a tick's physics steps
  (:meth:`.speedj.SpeedjServo.rows`), its command queue a ring the caller writes;
* :func:`sum_of_sines3` — the tremor's Σ sin(ω t + φ) on three axes (:class:`.hand.Tremor`).

The arithmetic is the Python functions' in the same order (no fused multiply-adds: numba does
not contract without fastmath; Python's round-half-even is ``np.rint``), so the two agree to
the bit on the inputs ``tests/test_sim_kernel.py`` draws. Nothing is checked here: the callers
hold validated settings and MuJoCo's arrays. Compiled at import (explicit signatures, cached
on disk), never in a tick; ``comanip.services.runtime.kernels.warm_kernels`` imports this
module with the library's kernels.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_F8 = nb.float64
_I8 = nb.int64


@nb.njit(_F8(_F8, _F8[::1], _F8[::1]), cache=True)
def sum_of_sines(t: float, omega: np.ndarray, phase: np.ndarray) -> float:
    """Σ_k sin(ω_k t + φ_k), added in k's order from 0.0 (as Python's ``sum`` of a list)."""
    s = 0.0
    for k in range(omega.size):
        s += math.sin(omega[k] * t + phase[k])
    return s


@nb.njit("UniTuple(float64, 3)(float64, float64[:, ::1], float64[:, ::1])", cache=True)
def sum_of_sines3(t: float, omega: np.ndarray, phase: np.ndarray) -> tuple[float, float, float]:
    """:func:`sum_of_sines` of each of three rows."""
    x = sum_of_sines(t, omega[0], phase[0])
    y = sum_of_sines(t, omega[1], phase[1])
    z = sum_of_sines(t, omega[2], phase[2])
    return x, y, z


@nb.njit(
    nb.boolean(
        _F8[::1], _F8[::1], _F8, _F8[::1], _F8[:, ::1], nb.boolean, _F8[:, ::1], _F8, _F8[::1]
    ),
    cache=True,
)
def measure(
    force: np.ndarray,
    torque: np.ndarray,
    factor: float,
    noise: np.ndarray,
    C: np.ndarray,
    coupled: bool,
    channel: np.ndarray,
    t: float,
    out: np.ndarray,
) -> bool:
    """One raw reading into ``out`` (6,); whether any channel was clipped.

    true = factor · [force; torque]; with ``coupled`` it becomes C · true (C (6, 6), each
    row's products added in order from 0.0); then per channel i

        value = true_i + offset_i + drift_i · t + σ_i · noise_i,

    rounded to the resolution if it is > 0 (half to even, as Python's ``round``) and clipped
    to ± range_i. ``channel`` (5, 6) holds the rows offset, drift, σ, range, resolution.
    """
    w = np.empty(6)
    for i in range(3):
        w[i] = factor * force[i]
        w[i + 3] = factor * torque[i]
    if coupled:
        v = np.empty(6)
        for i in range(6):
            s = 0.0
            for j in range(6):
                s += C[i, j] * w[j]
            v[i] = s
        w = v
    saturated = False
    for i in range(6):
        value = w[i] + channel[0, i] + channel[1, i] * t + channel[2, i] * noise[i]
        step = channel[4, i]
        if step > 0.0:
            value = step * np.rint(value / step)
        limit = channel[3, i]
        if value > limit:
            value = limit
            saturated = True
        elif value < -limit:
            value = -limit
            saturated = True
        out[i] = value
    return saturated


@nb.njit(
    nb.void(
        _F8[::1],
        _F8[::1],
        _F8[::1],
        _F8[::1],
        _F8[:, ::1],
        _I8[::1],
        _I8[::1],
        _I8,
        _F8,
        _F8,
        _F8,
        _F8[:, ::1],
    ),
    cache=True,
)
def servo_rows(
    q: np.ndarray,
    v: np.ndarray,
    u: np.ndarray,
    acting: np.ndarray,
    pending: np.ndarray,
    pending_at: np.ndarray,
    ring: np.ndarray,
    step: int,
    gain: float,
    step_limit: float,
    dt: float,
    out: np.ndarray,
) -> None:
    """The servo's inputs (q_ref, v) of the out.shape[0] physics steps after ``step`` into
    ``out`` (n, 12); advances q, v (the reference), u (the lagged command) and ``acting`` (the
    command in effect) in place.

    The queue is a ring: ``pending`` (cap, 6) commands, ``pending_at`` (cap,) the step each
    acts from, ``ring`` = (head, count). Each step the newest queued command whose time has come
    becomes ``acting``; then (see :meth:`.speedj.SpeedjServo.rows`)
    u ← u + gain (c − u); v moves toward u by at most step_limit on every joint, the change
    scaled as a whole; q ← q + 0.5 dt (v_old + v_new).
    """
    cap = pending.shape[0]
    half_dt = 0.5 * dt
    delta = np.empty(6)
    for j in range(out.shape[0]):
        step_j = step + j + 1
        while ring[1] > 0 and pending_at[ring[0]] <= step_j:
            for i in range(6):
                acting[i] = pending[ring[0], i]
            ring[0] = (ring[0] + 1) % cap
            ring[1] -= 1
        largest = 0.0
        for i in range(6):
            u[i] = u[i] + gain * (acting[i] - u[i])
            delta[i] = u[i] - v[i]
            largest = max(largest, abs(delta[i]))
        scale = 1.0 if largest <= step_limit else step_limit / largest
        for i in range(6):
            v_next = v[i] + scale * delta[i]
            q[i] = q[i] + half_dt * (v[i] + v_next)
            v[i] = v_next
            out[j, i] = q[i]
            out[j, i + 6] = v_next

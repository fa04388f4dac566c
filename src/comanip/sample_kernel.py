"""sensor_io's per-sample work compiled: Eq. 27, the world rotation, the §3.2 filters, and the
contact normal with its friction and cone rules, one call a reading.

At the sensor's rate sensor_io compensated a reading (Eq. 27, the arithmetic of
:func:`comanip.compensation.compensate`), turned it to world axes, stepped two 6-channel
filters (world and sensor axes) and, for the tool, the normal's slower 3-channel filter, the
contact hysteresis (:class:`comanip.hybrid.ContactNormalEstimator`), the friction removal along
the tip's travel, the held normal and the friction cone
(:func:`comanip.friction_cone.within_cone`): some 50 µs of Python for a few hundred flops.
Here each is one compiled call on float64 arrays the caller owns:

* :func:`channel_sample` — one reading of one sensor: the saturation test, Eq. 27, the mount's
  rotation (handle), the world rotation, both filters (state in place) and the unfiltered |f|;
* :func:`normal_sample` — the tool's filtered force into the normal's state (layout ``N_*``).

The arithmetic is that of the Python functions named above, in the same order where it matters
to the rounding (no fused multiply-adds: numba does not contract without fastmath), so the two
agree to a few ulps; ``tests/test_sample_kernel.py`` holds them to 1e-12 on random inputs and
through the whole state machine. Nothing is checked here: the codec checked the reading, R
comes from a checked q, the constants from validated settings. Compiled at import (explicit
signatures, cached on disk), never in a tick.
"""

from __future__ import annotations

import math
from typing import Final

import numba as nb
import numpy as np

from ._typing import FloatArray

# Constants of channel_sample, vector ``c``.
C_MOUNTED: Final = 0  # 1: the mount rotation is applied to "up" (ToolParams.sensor_up)
C_SPRING: Final = 1  # spring compliance c of the tool's torque term [rad/(N·m)]
C_G: Final = 2  # the load's weight G [N]
C_TURNED: Final = 3  # 1: the compensated wrench is turned by R_mount (the handle)
C_AD: Final = 4  # the filter's Ad, row-major (4 entries)
C_BD: Final = 8  # the filter's Bd (2 entries)
C_FAULT_FORCE: Final = 10  # |f| above which a reading counts as saturated [N]
C_FAULT_TORQUE: Final = 11  # |τ| above which a reading counts as saturated [N·m]
C_SIZE: Final = 12

# Results of channel_sample, vector ``r``.
R_RAW_FORCE: Final = 0  # |f| of the raw reading [N]
R_OVER: Final = 1  # 1: beyond the fault fraction of the range (not filtered)
R_PEAK: Final = 2  # |f| of the compensated reading (when not over) [N]
R_SIZE: Final = 3

# The filters' state of one channel, matrix ``s`` (7, 6): rows y, ẏ of the world filter, the
# previous world input, then y, ẏ, previous input of the sensor-axes filter, then row 6[0] = 1
# once started.
S_WORLD: Final = 0
S_SENSOR: Final = 3
S_STARTED: Final = 6
S_ROWS: Final = 7

# The normal's state, vector ``n``.
N_IN_CONTACT: Final = 0
N_HAS_NORMAL: Final = 1
N_NORMAL: Final = 2  # 3
N_HAS_HELD: Final = 5
N_HELD: Final = 6  # 3: the normal measured while sliding
N_HAS_HELD_TIP: Final = 9
N_HELD_TIP: Final = 10  # 3: where the tip was then
N_HAS_SLIDING: Final = 13
N_SLIDING: Final = 14  # 3: the tip's direction of travel (set per state)
N_HAS_TIP: Final = 17
N_TIP: Final = 18  # 3: the tip now (set per state)
N_FILTER: Final = 21  # 9: the slow filter's y, ẏ, previous input
N_FILTER_STARTED: Final = 30
N_FORCE: Final = 31  # 3: the slow filter's output (the force the cone is about)
N_IS_HELD: Final = 34  # 1: the normal now is the held one (the tip near where it was measured)
N_SIZE: Final = 35

# Constants of normal_sample, vector ``k``.
K_AD: Final = 0  # 4
K_BD: Final = 4  # 2
K_ON: Final = 6  # contact on threshold [N]
K_OFF: Final = 7  # contact off threshold [N]
K_CONE: Final = 8  # friction cone half angle [rad], 0: off
K_HOLD_RADIUS: Final = 9  # [m]
K_SIZE: Final = 10

_F8 = nb.float64


@nb.njit(cache=True)
def _norm3(a: float, b: float, c: float) -> float:  # pragma: no cover (compiled)
    # vec3.norm: math.sqrt of the sum of squares in order (np.linalg.norm's bits for 3).
    return math.sqrt(a * a + b * b + c * c)


@nb.njit(cache=True)
def _filter_step(
    x: FloatArray, row: int, u: FloatArray, dim: int, ad: FloatArray, bd: FloatArray, first: bool
) -> None:  # pragma: no cover (compiled)
    """LowPassFilter.step on rows row (y), row+1 (ẏ), row+2 (previous u) of ``x``."""
    for j in range(dim):
        if first:
            x[row, j] = u[j]
            x[row + 1, j] = 0.0
        else:
            s = x[row + 2, j] + u[j]
            y, yd = x[row, j], x[row + 1, j]
            x[row, j] = (ad[0] * y + ad[1] * yd) + bd[0] * s
            x[row + 1, j] = (ad[2] * y + ad[3] * yd) + bd[1] * s
        x[row + 2, j] = u[j]


@nb.njit(
    nb.void(
        _F8[::1], _F8[:, :], _F8[:, ::1], _F8[::1], _F8[:, ::1], _F8[::1], _F8[:, ::1], _F8[::1]
    ),
    cache=True,
)
def channel_sample(
    w: FloatArray,
    R: FloatArray,
    gravity_map: FloatArray,
    offset: FloatArray,
    R_mount: FloatArray,
    c: FloatArray,
    s: FloatArray,
    r: FloatArray,
) -> None:  # pragma: no cover (compiled)
    """One reading ``w`` [f; τ] of a sensor at orientation ``R`` into its filters ``s``.

    ``gravity_map``, ``offset`` and ``R_mount`` are the identified parameters' (ToolParams);
    ``c`` the constants (``C_*``). Results in ``r`` (``R_*``); a reading over the fault
    fraction is not filtered (the caller latches the flag).
    """
    raw_force = _norm3(w[0], w[1], w[2])
    over = raw_force > c[C_FAULT_FORCE] or _norm3(w[3], w[4], w[5]) > c[C_FAULT_TORQUE]
    r[R_RAW_FORCE] = raw_force
    r[R_OVER] = 1.0 if over else 0.0
    if over:
        return
    # Eq. 27 as compensate(): up = R[2, :] (@ R_mount), f − up @ map.T − offset.
    u0, u1, u2 = R[2, 0], R[2, 1], R[2, 2]
    if c[C_MOUNTED] != 0.0:
        m0 = u0 * R_mount[0, 0] + u1 * R_mount[1, 0] + u2 * R_mount[2, 0]
        m1 = u0 * R_mount[0, 1] + u1 * R_mount[1, 1] + u2 * R_mount[2, 1]
        m2 = u0 * R_mount[0, 2] + u1 * R_mount[1, 2] + u2 * R_mount[2, 2]
        u0, u1, u2 = m0, m1, m2
    contact = np.empty(6)
    for k in range(6):
        g = u0 * gravity_map[k, 0] + u1 * gravity_map[k, 1] + u2 * gravity_map[k, 2]
        contact[k] = (w[k] - g) - offset[k]
    spring = c[C_SPRING]
    if spring > 0.0:
        lifted = -contact[2]
        push = lifted if lifted > 0.0 else 0.0
        G = c[C_G]
        scale = -spring * G * (G * (1.0 + u2) + push)
        contact[3] -= scale * u1
        contact[4] -= -scale * u0
    r[R_PEAK] = _norm3(contact[0], contact[1], contact[2])
    if c[C_TURNED] != 0.0:
        turned = np.empty(6)
        for h in range(2):
            for i in range(3):
                turned[3 * h + i] = (
                    R_mount[i, 0] * contact[3 * h]
                    + R_mount[i, 1] * contact[3 * h + 1]
                    + R_mount[i, 2] * contact[3 * h + 2]
                )
        contact = turned
    world = np.empty(6)
    for h in range(2):
        for i in range(3):
            a, b, c3 = contact[3 * h], contact[3 * h + 1], contact[3 * h + 2]
            world[3 * h + i] = R[i, 0] * a + R[i, 1] * b + R[i, 2] * c3
    first = s[S_STARTED, 0] == 0.0
    _filter_step(s, S_WORLD, world, 6, c[C_AD : C_AD + 4], c[C_BD : C_BD + 2], first)
    _filter_step(s, S_SENSOR, contact, 6, c[C_AD : C_AD + 4], c[C_BD : C_BD + 2], first)
    s[S_STARTED, 0] = 1.0


@nb.njit(cache=True)
def _near(n: FloatArray, radius: float) -> bool:  # pragma: no cover (compiled)
    """SensorIOLogic._near: the tip within ``radius`` of the held normal's tip."""
    if n[N_HAS_HELD_TIP] == 0.0 or n[N_HAS_TIP] == 0.0:
        return False
    d0 = n[N_TIP] - n[N_HELD_TIP]
    d1 = n[N_TIP + 1] - n[N_HELD_TIP + 1]
    d2 = n[N_TIP + 2] - n[N_HELD_TIP + 2]
    return _norm3(d0, d1, d2) <= radius


@nb.njit(cache=True)
def _within_cone(
    e0: float, e1: float, e2: float, f0: float, f1: float, f2: float, half_angle: float
) -> tuple[float, float, float]:  # pragma: no cover (compiled)
    """comanip.friction_cone.within_cone on floats."""
    size = _norm3(f0, f1, f2)
    if size == 0.0:
        return e0, e1, e2
    h0, h1, h2 = f0 / size, f1 / size, f2 / size
    cos = (e0 * h0 + e1 * h1) + e2 * h2
    if cos >= math.cos(half_angle):
        return e0, e1, e2
    a0, a1, a2 = e0 - cos * h0, e1 - cos * h1, e2 - cos * h2
    across = _norm3(a0, a1, a2)
    if across < 1e-12:
        return h0, h1, h2
    c, s = math.cos(half_angle), math.sin(half_angle)
    return c * h0 + s * a0 / across, c * h1 + s * a1 / across, c * h2 + s * a2 / across


@nb.njit(nb.void(_F8[::1], _F8[::1], _F8[::1]), cache=True)
def normal_sample(f: FloatArray, n: FloatArray, k: FloatArray) -> None:  # pragma: no cover
    """The tool's filtered force ``f`` (3,) into the normal's state ``n`` (``N_*``): the slow
    filter, the contact hysteresis, the normal (friction along the travel removed, held where
    the tip stopped, the fast direction at first) and the friction cone; constants ``k``."""
    filt = n[N_FILTER : N_FILTER + 9].reshape((3, 3))
    _filter_step(filt, 0, f, 3, k[K_AD : K_AD + 4], k[K_BD : K_BD + 2], n[N_FILTER_STARTED] == 0.0)
    n[N_FILTER_STARTED] = 1.0
    force0, force1, force2 = filt[0, 0], filt[0, 1], filt[0, 2]
    n[N_FORCE], n[N_FORCE + 1], n[N_FORCE + 2] = force0, force1, force2
    magnitude = _norm3(f[0], f[1], f[2])
    was = n[N_IN_CONTACT] != 0.0
    contact = magnitude >= k[K_OFF] if was else magnitude > k[K_ON]
    n[N_IN_CONTACT] = 1.0 if contact else 0.0
    slow0, slow1, slow2 = force0, force1, force2
    sliding = n[N_HAS_SLIDING] != 0.0
    if sliding:
        v0, v1, v2 = n[N_SLIDING], n[N_SLIDING + 1], n[N_SLIDING + 2]
        along = (slow0 * v0 + slow1 * v1) + slow2 * v2
        slow0, slow1, slow2 = slow0 - along * v0, slow1 - along * v1, slow2 - along * v2
    size = _norm3(slow0, slow1, slow2)
    off = k[K_OFF]
    n[N_IS_HELD] = 0.0
    if not contact:
        n[N_HAS_NORMAL] = 0.0
        n[N_HAS_HELD] = 0.0
        return
    if size > off and sliding:
        e0, e1, e2 = slow0 / size, slow1 / size, slow2 / size
        n[N_HAS_HELD] = 1.0
        n[N_HELD], n[N_HELD + 1], n[N_HELD + 2] = e0, e1, e2
        n[N_HAS_HELD_TIP] = n[N_HAS_TIP]
        for i in range(3):
            n[N_HELD_TIP + i] = n[N_TIP + i]
    elif n[N_HAS_HELD] != 0.0 and _near(n, k[K_HOLD_RADIUS]):
        e0, e1, e2 = n[N_HELD], n[N_HELD + 1], n[N_HELD + 2]
        n[N_IS_HELD] = 1.0
    elif size > off:
        e0, e1, e2 = slow0 / size, slow1 / size, slow2 / size
    else:
        e0, e1, e2 = f[0] / magnitude, f[1] / magnitude, f[2] / magnitude
    cone = k[K_CONE]
    if cone > 0.0:
        e0, e1, e2 = _within_cone(e0, e1, e2, force0, force1, force2, cone)
    n[N_HAS_NORMAL] = 1.0
    n[N_NORMAL], n[N_NORMAL + 1], n[N_NORMAL + 2] = e0, e1, e2


def filter_constants(Ad: FloatArray, Bd: FloatArray) -> FloatArray:
    """A LowPassFilter's discrete matrices as the kernels take them: Ad row-major, then Bd."""
    return np.concatenate([np.asarray(Ad, dtype=np.float64).ravel(), np.asarray(Bd).ravel()])


__all__ = ["channel_sample", "filter_constants", "normal_sample"]

"""Limits that keep the direction: a vector too large is scaled down whole, never clipped per axis.

Clipping each component separately changes the direction of a velocity, so a tool commanded
along a surface would veer off it. Every limit here scales the whole vector instead.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray
from comanip.errors import ParameterError


def _check_limit(limit: float, name: str) -> None:
    if not (math.isfinite(limit) and limit > 0.0):
        raise ParameterError(f"{name} must be finite and > 0, got {limit!r}")


@nb.njit(nb.void(nb.float64[:], nb.float64), cache=True)
def cap_norm(v: FloatArray, limit: float) -> None:  # pragma: no cover (compiled)
    """``v`` scaled down in place so that its Euclidean norm is at most ``limit``; nothing
    checked (the controller's tick calls it)."""
    size = 0.0
    for i in range(v.shape[0]):
        size += v[i] * v[i]
    size = math.sqrt(size)
    if size > limit:
        k = limit / size
        for i in range(v.shape[0]):
            v[i] = v[i] * k


def scale_to_norm(v: npt.ArrayLike, limit: float) -> FloatArray:
    """v scaled down so that its Euclidean norm is at most ``limit`` (unchanged if it already is;
    :func:`cap_norm`).

    Args:
        v: Any vector, e.g. a linear velocity [m/s].
        limit: Largest norm, > 0.
    """
    _check_limit(limit, "limit")
    arr = np.array(v, dtype=np.float64)
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ParameterError(f"v: need a finite vector, got {arr!r}")
    cap_norm(arr, float(limit))
    return arr


def scale_to_box(v: npt.ArrayLike, limits: npt.ArrayLike) -> FloatArray:
    """v scaled down whole so that |vᵢ| <= limitsᵢ for every i.

    Args:
        v: Vector, e.g. joint speeds [rad/s], shape (n,).
        limits: Per-component bounds > 0, shape (n,) or scalar.
    """
    arr = np.asarray(v, dtype=np.float64)
    lim = np.broadcast_to(np.asarray(limits, dtype=np.float64), arr.shape)
    if not (np.all(np.isfinite(lim)) and np.all(lim > 0.0)):
        raise ParameterError(f"limits must be finite and > 0, got {limits!r}")
    ratio = float(np.max(np.abs(arr) / lim)) if arr.size else 0.0
    if ratio <= 1.0:
        return arr.copy()
    return np.asarray(arr / ratio, dtype=np.float64)


# An explicit signature: compiled when this module is imported (cached on disk), never in the
# middle of a tick.
@nb.njit(nb.void(nb.float64[::1], nb.float64[:], nb.float64, nb.float64, nb.float64), cache=True)
def limit_joints(
    qd: FloatArray, qd_previous: FloatArray, dt: float, qd_max: float, qdd_max: float
) -> None:  # pragma: no cover (compiled; tested through its wrapper)
    """:func:`limit_joint_velocity` in place on ``qd`` for one speed limit on every joint;
    nothing checked (the caller's job). The controller's compiled tick calls it."""
    n = qd.shape[0]
    largest = 0.0
    for i in range(n):
        largest = max(largest, abs(qd[i]))
    ratio = largest / qd_max
    if ratio > 1.0:
        for i in range(n):
            qd[i] = qd[i] / ratio
    biggest = 0.0
    for i in range(n):
        biggest = max(biggest, abs(qd[i] - qd_previous[i]))
    allowed = qdd_max * dt
    if biggest > allowed:
        k = allowed / biggest
        for i in range(n):
            qd[i] = qd_previous[i] + (qd[i] - qd_previous[i]) * k


def limit_joint_velocity(
    qd_desired: npt.ArrayLike,
    qd_previous: npt.ArrayLike,
    dt: float,
    qd_max: npt.ArrayLike,
    qdd_max: float,
) -> FloatArray:
    """Joint velocity within speed and acceleration limits, directions kept.

    The speed limit scales the desired vector whole. The acceleration limit then moves from the
    previous command toward it along the straight line, q̇ = q̇_prev + s (q̇_des − q̇_prev) with the
    largest s in [0, 1] for which every |Δq̇ᵢ| <= q̈_max dt, so the change keeps its direction.

    Args:
        qd_desired: Desired joint velocity [rad/s], shape (n,).
        qd_previous: The previous command [rad/s], shape (n,).
        dt: Time since the previous command [s], > 0.
        qd_max: Joint speed limits [rad/s], shape (n,) or scalar, > 0.
        qdd_max: Joint acceleration limit [rad/s²], > 0.

    Returns:
        The command to send [rad/s], shape (n,).
    """
    _check_limit(dt, "dt")
    _check_limit(qdd_max, "qdd_max")
    if np.ndim(qd_max) == 0:  # one limit on every joint: the controller's own path
        _check_limit(float(qd_max), "qd_max")  # type: ignore[arg-type]
        qd = np.array(qd_desired, dtype=np.float64)
        previous_arr = np.ascontiguousarray(qd_previous, dtype=np.float64)
        if qd.ndim != 1 or previous_arr.shape != qd.shape:
            raise ParameterError(f"qd_previous: shape {previous_arr.shape}, expected {qd.shape}")
        limit_joints(qd, previous_arr, float(dt), float(qd_max), float(qdd_max))  # type: ignore[arg-type]
        return qd
    target = scale_to_box(qd_desired, qd_max)
    previous = np.asarray(qd_previous, dtype=np.float64)
    step = target - previous
    largest = float(np.max(np.abs(step))) if step.size else 0.0
    allowed = qdd_max * dt
    if largest <= allowed:
        return target
    return np.asarray(previous + step * (allowed / largest), dtype=np.float64)

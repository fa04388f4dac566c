"""Hand guiding: the handle wrench mapped to a velocity, Eq. (18) and (31).

The paper replaces the pose-dependent compliance by a constant matrix K_h so the person feels the
same damper everywhere: ẏ = K_h f_h. Before the map, the handle wrench passes a deadband (so sensor
noise and a resting hand do not creep the arm) and a clamp (so a shove cannot command a fast
motion). Both act on the magnitude of the force and of the torque separately and keep their
direction; the deadband shrinks the magnitude continuously, |f| → max(|f| − d, 0), so the
commanded velocity has no step at the deadband's edge.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from comanip import gains, vec3
from comanip._typing import FloatArray, as_array
from comanip.errors import ParameterError


@dataclass(frozen=True)
class GuidingParams:
    """Parameters of hand guiding.

    Attributes:
        K_h: Diagonal of K_h, shape (6,): [m/(N·s)] ×3 on force, [rad/(N·m·s)] ×3 on torque, >= 0.
        force_deadband: Deadband on |f_h| in [N] (design default 2 N).
        force_clamp: Largest |f_h| used, in [N] (design default 50 N), > force_deadband.
        torque_deadband: Deadband on |τ_h| in [N·m].
        torque_clamp: Largest |τ_h| used, in [N·m], > torque_deadband.
    """

    K_h: tuple[float, float, float, float, float, float]
    force_deadband: float = gains.FORCE_DEADBAND_N
    force_clamp: float = gains.FORCE_CLAMP_N
    torque_deadband: float = gains.TORQUE_DEADBAND_NM
    torque_clamp: float = gains.TORQUE_CLAMP_NM

    def __post_init__(self) -> None:
        K = np.asarray(self.K_h, dtype=np.float64)
        if K.shape != (6,) or not np.all(np.isfinite(K)) or np.any(K < 0.0):
            raise ParameterError(f"K_h: need 6 finite gains >= 0, got {self.K_h!r}")
        for name, dead, clamp in (
            ("force", self.force_deadband, self.force_clamp),
            ("torque", self.torque_deadband, self.torque_clamp),
        ):
            if not (math.isfinite(dead) and dead >= 0.0):
                raise ParameterError(f"{name}_deadband must be finite and >= 0, got {dead!r}")
            if not (math.isfinite(clamp) and clamp > dead):
                raise ParameterError(
                    f"{name}_clamp must be finite and > {name}_deadband ({dead}), got {clamp!r}"
                )


def magnitude_factor(norm: float, deadband: float, clamp: float) -> float:
    """What a vector of length ``norm`` is multiplied by: (min(norm, clamp) − deadband) / norm,
    and 0 for norm <= deadband (:func:`shape_magnitude`)."""
    if norm <= deadband:
        return 0.0
    return (min(norm, clamp) - deadband) / norm


def shape_magnitude(v: FloatArray, deadband: float, clamp: float) -> FloatArray:
    """Clamp |v| to ``clamp``, then shrink it by ``deadband``, keeping the direction of v.

    Returns:
        v · max(min(|v|, clamp) − deadband, 0) / |v|, and 0 for |v| <= deadband.
    """
    norm = float(np.linalg.norm(v))
    if norm <= deadband:
        return np.zeros_like(v)
    return np.asarray(v * magnitude_factor(norm, deadband, clamp), dtype=np.float64)


def shaped_wrench(f_h: npt.ArrayLike, params: GuidingParams) -> FloatArray:
    """The handle wrench after deadband and clamp, shape (6,)."""
    w = as_array(f_h, (6,), "f_h")
    return np.concatenate(
        [
            shape_magnitude(w[:3], params.force_deadband, params.force_clamp),
            shape_magnitude(w[3:], params.torque_deadband, params.torque_clamp),
        ]
    )


def guiding_velocity(f_h: npt.ArrayLike, params: GuidingParams) -> FloatArray:
    """Hand-guiding velocity ẏ = K_h f_h, Eq. (18), after deadband and clamp.

    Args:
        f_h: Handle wrench [f; τ] applied by the person, world axes, [N, N·m], shape (6,).
        params: Gains, deadbands and clamps.

    Returns:
        ẏ_h [m/s, rad/s], shape (6,). Its linear speed is at most K_h · (clamp − deadband).
    """
    w = as_array(f_h, (6,), "f_h")
    return guiding_velocity_floats(w.tolist(), params)


def guiding_velocity_floats(f_h: Sequence[float], params: GuidingParams) -> FloatArray:
    """:func:`guiding_velocity` of six floats already known finite (a decoded wrench), the
    magnitudes by :mod:`comanip.vec3`: the same operations in the same order, so the same bits
    (``tests/test_guiding.py``), for a tenth of the numpy calls."""
    K = params.K_h
    out = [0.0] * 6
    for start, dead, clamp in (
        (0, params.force_deadband, params.force_clamp),
        (3, params.torque_deadband, params.torque_clamp),
    ):
        v = f_h[start : start + 3]
        norm = vec3.norm(v)
        if norm <= dead:
            continue  # shape_magnitude's zeros, and K_h 0 = +0
        factor = magnitude_factor(norm, dead, clamp)
        for i in range(3):
            out[start + i] = K[start + i] * (v[i] * factor)
    return np.array(out)

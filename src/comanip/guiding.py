"""Hand guiding: the handle wrench mapped to a velocity, Eq. (18) and (31).

The paper replaces the pose-dependent compliance by a constant matrix K_h so the person feels the
same damper everywhere: ẏ = K_h f_h. Before the map, the handle wrench passes a deadband (so sensor
noise and a resting hand do not creep the arm) and a clamp (so a shove cannot command a fast
motion). Both act on the magnitude of the force and of the torque separately and keep their
direction; the deadband shrinks the magnitude continuously, |f| → max(|f| − d, 0), so the
commanded velocity has no step at the deadband's edge.

:func:`guide` is the law, compiled (the controller's tick and safety's push prediction call
it); :func:`guiding_velocity` is its checked wrapper.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numba as nb
import numpy as np
import numpy.typing as npt

from comanip import gains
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


_F8 = nb.float64


@nb.njit(_F8[::1](_F8[:], _F8[:], _F8, _F8, _F8, _F8), cache=True)
def guide(
    f_h: FloatArray,
    K_h: FloatArray,
    force_deadband: float,
    force_clamp: float,
    torque_deadband: float,
    torque_clamp: float,
) -> FloatArray:  # pragma: no cover (compiled; tested through its wrapper)
    """ẏ_h = K_h f_h (Eq. 18) after deadband and clamp, shape (6,); nothing checked.

    The force and the torque each keep their direction and their length |v| becomes
    min(|v|, clamp) − deadband: v times (min(|v|, clamp) − deadband) / |v|, and +0 inside the
    deadband.
    """
    out = np.zeros(6)
    for start in (0, 3):
        dead = force_deadband if start == 0 else torque_deadband
        clamp = force_clamp if start == 0 else torque_clamp
        a0, a1, a2 = f_h[start], f_h[start + 1], f_h[start + 2]
        norm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if norm <= dead:
            continue
        factor = (min(norm, clamp) - dead) / norm
        for i in range(start, start + 3):
            out[i] = K_h[i] * (f_h[i] * factor)
    return out


def guiding_velocity(f_h: npt.ArrayLike, params: GuidingParams) -> FloatArray:
    """Hand-guiding velocity ẏ = K_h f_h, Eq. (18), after deadband and clamp (:func:`guide`).

    Args:
        f_h: Handle wrench [f; τ] applied by the person, world axes, [N, N·m], shape (6,).
        params: Gains, deadbands and clamps.

    Returns:
        ẏ_h [m/s, rad/s], shape (6,). Its linear speed is at most K_h · (clamp − deadband).
    """
    return guiding_velocity_floats(as_array(f_h, (6,), "f_h"), params)


def guiding_velocity_floats(f_h: Sequence[float] | FloatArray, params: GuidingParams) -> FloatArray:
    """:func:`guiding_velocity` of six floats already known finite (a decoded wrench)."""
    return guide(
        np.array(f_h, dtype=np.float64),  # a copy: a read-only array would not match
        np.array(params.K_h, dtype=np.float64),
        params.force_deadband,
        params.force_clamp,
        params.torque_deadband,
        params.torque_clamp,
    )

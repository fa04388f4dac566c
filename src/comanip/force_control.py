"""Contact-force PD law in velocity form, Eq. (17) and (32).

    ẏ_fc = P_f [K_p C_y (f_cd − f_c) + K_d C_y (ḟ_cd − ḟ_c)]

Sign convention (the paper leaves it implicit). In y = C_y f (Eq. 8) f is the force the robot
applies, so a larger f moves the arm further along f. The tool sensor measures the opposite: the
force of the surface on the tool. This module therefore works with the force the tool *exerts on
the surface*, f_c = −f_measured, and a setpoint of magnitude f_d pressed into the surface:
f_cd = f_d · (−n). When the measured force is too small, (f_cd − f_c) points into the surface
and so does ẏ_fc. Only the force part enters (a point contact transmits no torque, §5.1), and the
default H of :mod:`comanip.compliance` keeps only the linear rows.

With that H, C_y's force block is C₁₁ = J_v K_q⁻¹ J_vᵀ (Eq. 13, 16) and P_f's is n nᵀ
(Eq. 29), so Eq. (32) is a speed along n:

    ẏ_fc = n · nᵀ [K_p C₁₁ (f_t − f_d n) + K_d C₁₁ ḟ_t]

with f_t the measured force (f_c = −f_t) and ḟ_d = 0. :func:`normal_speed` is that speed,
compiled, without forming C_y or P_f (the controller's tick calls it);
:func:`force_velocity` is its checked wrapper. ``tests/test_force_control.py`` holds it to the
matrices of Eq. (13), (16), (29) and (32) as the paper writes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray, as_array, checked_unit_vector
from comanip.errors import ParameterError


@dataclass(frozen=True)
class ForceGains:
    """Diagonal gains of Eq. (17).

    Attributes:
        K_p: Diagonal of K_p, shape (6,), >= 0, dimensionless (C_y carries the units).
        K_d: Diagonal of K_d, shape (6,), >= 0, in [s].
    """

    K_p: tuple[float, float, float, float, float, float]
    K_d: tuple[float, float, float, float, float, float]

    def __post_init__(self) -> None:
        for name in ("K_p", "K_d"):
            g = np.asarray(getattr(self, name), dtype=np.float64)
            if g.shape != (6,) or not np.all(np.isfinite(g)) or np.any(g < 0.0):
                raise ParameterError(
                    f"{name}: need 6 finite gains >= 0, got {getattr(self, name)!r}"
                )


_F8 = nb.float64


@nb.njit(_F8(_F8[:, ::1], _F8[:], _F8[:], _F8[:], _F8[:], _F8[:], _F8[:], _F8), cache=True)
def normal_speed(
    J: FloatArray,
    K_q: FloatArray,
    K_p: FloatArray,
    K_d: FloatArray,
    f: FloatArray,
    fdot: FloatArray,
    n: FloatArray,
    setpoint: float,
) -> float:  # pragma: no cover (compiled; tested through its wrapper)
    """nᵀ [K_p C₁₁ (f − f_d n) + K_d C₁₁ ḟ], C₁₁ e = J_v K_q⁻¹ J_vᵀ e: Eq. (32)'s speed along
    the unit n [m/s]; nothing checked."""
    e0, e1, e2 = f[0] - setpoint * n[0], f[1] - setpoint * n[1], f[2] - setpoint * n[2]
    d0, d1, d2 = fdot[0], fdot[1], fdot[2]
    u = np.empty(6)
    u_rate = np.empty(6)
    for j in range(6):
        u[j] = (J[0, j] * e0 + J[1, j] * e1 + J[2, j] * e2) / K_q[j]
        u_rate[j] = (J[0, j] * d0 + J[1, j] * d1 + J[2, j] * d2) / K_q[j]
    v = np.empty(3)
    for i in range(3):
        c = 0.0
        c_rate = 0.0
        for j in range(6):
            c += J[i, j] * u[j]
            c_rate += J[i, j] * u_rate[j]
        v[i] = K_p[i] * c + K_d[i] * c_rate
    return float(n[0] * v[0] + n[1] * v[1] + n[2] * v[2])


def force_velocity(
    J: npt.ArrayLike,
    K_q: npt.ArrayLike,
    gains: ForceGains,
    f_measured: npt.ArrayLike,
    fdot_measured: npt.ArrayLike,
    normal: npt.ArrayLike,
    setpoint: float,
) -> FloatArray:
    """Force-control velocity along the normal, Eq. (32) (:func:`normal_speed`).

    Args:
        J: The contact point's Jacobian (6, 6), rows [v; ω] (C_y of Eq. 13, 16 with H linear).
        K_q: Joint drive gains of Eq. (9), (6,), > 0.
        gains: K_p and K_d.
        f_measured: Low-pass-filtered contact force of the surface on the tool, world axes,
            [N], shape (3,).
        fdot_measured: Its time derivative from the same filter, [N/s], shape (3,).
        normal: Unit surface normal n (out of the surface), shape (3,).
        setpoint: Desired contact force magnitude f_d in [N], >= 0 (constant: ḟ_d = 0).

    Returns:
        ẏ_fc [m/s, rad/s], shape (6,): along n, no angular part.
    """
    if not (math.isfinite(setpoint) and setpoint >= 0.0):
        raise ParameterError(f"setpoint must be finite and >= 0 N, got {setpoint!r}")
    K = as_array(K_q, (6,), "K_q")
    if np.any(K <= 0.0):
        raise ParameterError(f"K_q: need 6 gains > 0, got {K}")
    n = checked_unit_vector(normal, "normal")
    along = normal_speed(  # copies: a read-only array would not match the kernel's types
        np.array(as_array(J, (6, 6), "J"), order="C"),
        np.array(K),
        np.array(gains.K_p, dtype=np.float64),
        np.array(gains.K_d, dtype=np.float64),
        np.array(as_array(f_measured, (3,), "f_measured")),
        np.array(as_array(fdot_measured, (3,), "fdot_measured")),
        n,
        float(setpoint),
    )
    ydot_fc = np.zeros(6)
    ydot_fc[:3] = n * along
    return ydot_fc

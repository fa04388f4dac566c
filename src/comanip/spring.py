"""The spring between sensor II and the tool (Fig. 2), Eq. (2), (3), (5), (6): its deflection,
the contact point it moves, and the velocity maps that carry it.

Functions of the tool's numbers only, no kinematics: :mod:`comanip.model` places {S2} and uses
these to reach {C2} (it re-exports them, their historical home).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray, as_array
from comanip.errors import ParameterError
from comanip.tool import ToolDescription


def spring_deflection(f_s: float, tool: ToolDescription) -> float:
    """Spring compression δx = |f_s| / k_s, clipped to the spring's travel, Eq. (2).

    The spring only compresses (Eq. 2 uses the magnitude), so the sign convention of the sensor
    does not matter here. Beyond ``tool.spring_travel`` the spring rests on its stop and the tool
    is rigid: δx stays at the travel however hard it is pushed.

    Args:
        f_s: Axial force on the spring, the Z component of sensor II's reading, [N].
        tool: The end structure (k_s, travel).

    Returns:
        δx in [m], within [0, spring_travel].
    """
    if not math.isfinite(f_s):
        raise ParameterError(f"f_s: must be finite, got {f_s}")
    return min(abs(f_s) / tool.spring_stiffness, tool.spring_travel)


def contact_lever(f_s: float, tool: ToolDescription, *, to_centre: bool = False) -> float:
    """Distance from sensor II's origin along its Z axis to the contact point, L − δx (Eq. 3),
    or with ``to_centre`` to the centre of the tip's ball, L − r − δx: where a ball tip is
    pushed through (the lever of the force's torque), [m].

    Args:
        f_s: Axial force on the spring [N] (:func:`spring_deflection`).
        tool: The end structure (L, r, k_s, travel).
        to_centre: The ball's centre instead of the contact point.
    """
    lever = tool.tool_length - spring_deflection(f_s, tool)
    return lever - tool.tip_radius if to_centre else lever


def weight_sag(tool: ToolDescription, R_world_S2: npt.ArrayLike) -> float:
    """Compression of the spring by the tool's own weight, G (1 + u_z) / k_s, [m].

    Not in the paper, whose Eq. (2) counts the contact force only. The spring is preloaded to
    carry the weight G with the tool hanging straight down (Z of {S2} along world −Z, where this
    is 0); tilted, the part of the weight along the axis falls short of the preload by
    G (1 + u_z), u the world's up in {S2} (u_z = R[2, 2]), and the spring gives way by that over
    k_s: G/k_s with the tool horizontal. The same convention as the sag of
    :class:`comanip.tool_params.ToolParams` (``spring_compliance``). Left out, the contact point
    the controller pivots about sits that far beyond the real tip (0.2 mm for a 0.8 kg tool at 19°
    on the default spring), and turning the tool drags the tip against friction.

    Args:
        tool: The end structure (tool weight, k_s).
        R_world_S2: Orientation of sensor II, shape (3, 3).

    Returns:
        The sag in [m], >= 0 (clipping to the travel is :func:`spring_deflection`'s job).
    """
    R = as_array(R_world_S2, (3, 3), "R_world_S2")
    return max(tool.weight_N * (1.0 + float(R[2, 2])), 0.0) / tool.spring_stiffness


def spring_deflection_rate(f_s: float, f_s_dot: float, tool: ToolDescription) -> float:
    """Time derivative of δx (Eq. 2), one-sided forward in time where δx has a kink.

    d|f_s|/dt is sign(f_s) ḟ_s, and |ḟ_s| at f_s = 0 (the spring compresses whichever way the
    force starts to grow). On the stop the deflection cannot grow, so the rate is 0 there unless
    the force falls back below the stop force.

    Args:
        f_s: Axial force on the spring, [N].
        f_s_dot: Its rate, [N/s].
        tool: The end structure (k_s, travel).

    Returns:
        dδx/dt in [m/s]; positive while the spring compresses.
    """
    if not (math.isfinite(f_s) and math.isfinite(f_s_dot)):
        raise ParameterError(f"f_s, f_s_dot: must be finite, got {f_s}, {f_s_dot}")
    magnitude_rate = abs(f_s_dot) if f_s == 0.0 else math.copysign(1.0, f_s) * f_s_dot
    stop_force = tool.max_spring_force
    if abs(f_s) > stop_force:
        return 0.0
    rate = magnitude_rate / tool.spring_stiffness
    return min(rate, 0.0) if abs(f_s) == stop_force else rate


def T_S2_C2(delta_x: float, L: float) -> FloatArray:
    """Placement of the contact point {C2} in sensor II, Eq. (3).

    Args:
        delta_x: Spring compression δx, [m], in [0, L].
        L: Unloaded tool length, [m], > 0.

    Returns:
        T_S2_C2: a translation by L − δx along Z of {S2}, shape (4, 4).

    Raises:
        ParameterError: If L ≤ 0 or δx is outside [0, L].
    """
    if not (math.isfinite(L) and L > 0.0):
        raise ParameterError(f"L: must be finite and > 0, got {L}")
    if not (math.isfinite(delta_x) and 0.0 <= delta_x <= L):
        raise ParameterError(f"delta_x: must be in [0, L = {L}] m, got {delta_x}")
    T = np.eye(4)
    T[2, 3] = L - delta_x
    return T


def velocity_transform(R_world_S2: npt.ArrayLike) -> FloatArray:
    """Velocity transform T_v of Eq. (5): a twist [v; ω] in {S2} axes to world axes.

    Only the axes change, not the reference point, so T_v = blockdiag(R, R).

    Args:
        R_world_S2: Orientation of sensor II in the world, shape (3, 3).

    Returns:
        T_v, shape (6, 6).
    """
    return _block_diagonal(as_array(R_world_S2, (3, 3), "R_world_S2"))


def _block_diagonal(R: FloatArray) -> FloatArray:
    T_v = np.zeros((6, 6))
    T_v[:3, :3] = R
    T_v[3:, 3:] = R
    return T_v


def spring_compliance(k_s: float) -> FloatArray:
    """K_s = diag(0, 0, 1/k_s, 0, 0, 0) of Eq. (6), [m/N] on the Z row.

    Args:
        k_s: Spring stiffness, [N/m], > 0.

    Returns:
        K_s, shape (6, 6).
    """
    if not (math.isfinite(k_s) and k_s > 0.0):
        raise ParameterError(f"k_s: must be finite and > 0, got {k_s}")
    return np.diag([0.0, 0.0, 1.0 / k_s, 0.0, 0.0, 0.0])

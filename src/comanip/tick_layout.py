"""The controller tick's inputs and parameters as float64 vectors, by name.

The compiled law (:func:`comanip.control_law.law`) and tick (:func:`comanip.tick_kernel.tick`)
take one per-tick input vector ``x`` and one constant parameter vector ``p``: numba compiles a
call on a few flat arrays once, where a structured argument would cost a conversion a tick.
The offsets below name every entry; :func:`pack_inputs` fills ``x`` by keyword and
:func:`comanip.control_law.pack_params` fills ``p`` from the checked
:class:`~comanip.control_law.ControlLawParams`, so no caller writes a position by hand.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np

from ._typing import FloatArray

#: A vector: a float64 array or a sequence of floats (a message's tuple, as it is).
Vector = FloatArray | Sequence[float]

#: Layout of the per-tick input vector ``x``.
X_Q: Final = 0  # q [rad], 6 (the contact kinematics)
X_FS: Final = 6  # f_s, sensor II's axial force [N] (δx of Eq. 2)
X_F: Final = 7  # f_tool, contact force, world axes [N], 3
X_FDOT: Final = 10  # its rate [N/s], 3
X_N: Final = 13  # the contact normal n, 3 (ignored unless X_HAS_N)
X_HAS_N: Final = 16  # 1.0 in contact (n given), 0.0 in free space
X_FH: Final = 17  # handle wrench, world axes [N, N·m], 6
X_W: Final = 23  # W, 6
X_YR: Final = 29  # ẏ_r, 6
X_QDP: Final = 35  # the previous command [rad/s], 6
X_DT: Final = 41  # the period [s]
X_LEVER_OFFSET: Final = 42  # measured minus nominal lever to C2 [m] (comanip.contact_point)
X_LIFT: Final = 43  # > 0 lifting off: retraction speed along n [m/s]; no n: no approach
X_SETPOINT: Final = 44  # this tick's contact force setpoint [N] (comanip.touch)
X_PROBE: Final = 45  # the probe's stroke velocity [m/s], world, 3 (comanip.probe); 0 if none
X_SIZE: Final = 48

#: Layout of the law's constant parameter vector ``p``.
P_KQ: Final = 0  # K_q, 6
P_KP: Final = 6  # K_p, 6
P_KD: Final = 12  # K_d, 6
P_KH: Final = 18  # K_h, 6
P_F_DB: Final = 24  # handle force deadband [N]
P_F_CL: Final = 25  # handle force clamp [N]
P_T_DB: Final = 26  # handle torque deadband [N·m]
P_T_CL: Final = 27  # handle torque clamp [N·m]
P_APPROACH: Final = 28  # approach speed out of contact [m/s]
P_KT: Final = 29  # tangential contact admittance [m/(N·s)]
P_MAX_NORMAL: Final = 30  # speed cap along n [m/s]
P_MAX_TCP: Final = 31  # speed cap of the contact point [m/s]
P_DLS_M: Final = 32  # m of Eq. (21)
P_DLS_LMAX: Final = 33  # λ_max of Eq. (21)
P_QD_MAX: Final = 34  # joint speed limit [rad/s]
P_QDD_MAX: Final = 35  # joint acceleration limit [rad/s²]
P_KS: Final = 36  # the tool spring's k_s for the force gain's schedule [N/m]
P_KENV: Final = 37  # the stiffest contact the force gain is scheduled for [N/m]; 0: none
P_SIZE: Final = 38

_NO_NORMAL: Final = (0.0, 0.0, 0.0)
"""A zero 3-vector: no normal, no probe."""


def pack_inputs(
    *,
    q: Vector,
    f_s: float,
    f_tool: Vector,
    f_tool_rate: Vector,
    normal: Vector | None,
    handle: Vector,
    W: Vector,
    ydot_r: Vector,
    qd_previous: Vector,
    dt: float,
    lever_offset: float,
    lift_speed: float,
    setpoint: float,
    probe: Vector | None = None,
) -> FloatArray:
    """The per-tick input vector ``x``, by name (layout ``X_*``).

    Args:
        q: Joint positions [rad], 6.
        f_s: Sensor II's axial force [N] (its z reading).
        f_tool: The contact force, world axes [N], 3.
        f_tool_rate: Its rate [N/s], 3.
        normal: The contact normal n (unit), or None in free space.
        handle: The handle wrench, world axes [N, N·m], 6.
        W: The safety weights (diagonal of W), 6.
        ydot_r: The safety reference velocity ẏ_r, 6.
        qd_previous: The previous command [rad/s], 6.
        dt: The period [s].
        lever_offset: Measured minus nominal lever to C2 [m] (:mod:`comanip.contact_point`).
        lift_speed: > 0 lifting off: the retraction speed along n [m/s]; 0 otherwise.
        setpoint: This tick's contact force setpoint [N]: f_d, or the light touch a new
            contact starts with (:mod:`comanip.touch`).
        probe: The probe's stroke velocity [m/s], world axes, 3 (:mod:`comanip.probe`),
            added to the guiding velocity before Eq. 31; None: no stroke.
    """
    return np.array(
        (
            *q,
            f_s,
            *f_tool,
            *f_tool_rate,
            *(normal if normal is not None else _NO_NORMAL),
            0.0 if normal is None else 1.0,
            *handle,
            *W,
            *ydot_r,
            *qd_previous,
            dt,
            lever_offset,
            lift_speed,
            setpoint,
            *(probe if probe is not None else _NO_NORMAL),
        )
    )


__all__ = ["P_SIZE", "X_SIZE", "pack_inputs"]

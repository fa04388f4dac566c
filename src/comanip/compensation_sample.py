"""Eq. (27) for one reading at the sensor rate, on inputs that are valid by construction.

:func:`comanip.compensation.compensate` takes anything array-like, checks the shapes, the
finiteness and that R is a rotation, then handles a batch or one reading: some 35 µs a call on
the project's machine, for about 3 µs of arithmetic. sensor_io calls it for every raw sample,
with a wrench that the codec has checked (six finite floats) and R_world_sensor from the
kinematics of a checked q, so :func:`compensate_reading` skips the checks.

It does the same floating point operations in the same order as ``compensate`` (the product with
the gravity map is the same numpy call on the same arrays, the spring's torque the same scalar
expression), so its result is the same to the bit (``tests/test_sensor_io_fast.py``).
"""

from __future__ import annotations

from comanip._typing import FloatArray
from comanip.tool_params import ToolParams


def compensate_reading(
    wrench: FloatArray, R_world_sensor: FloatArray, params: ToolParams
) -> FloatArray:
    """f_c = f − f_g − f_0 (Eq. 27) of one reading, sensor frame, unchecked.

    Args:
        wrench: The raw reading [f; τ], a finite float64 array of shape (6,).
        R_world_sensor: The sensor's orientation at the reading, a rotation, shape (3, 3).
        params: The identified load and offsets.

    Returns:
        The contact wrench, a new array of shape (6,).
    """
    up = R_world_sensor[2, :]
    if params.mount_rotation.any():  # ToolParams.sensor_up
        up = up @ params.R_mount
    # The same product as compensate()'s, on the same arrays (the map is ToolParams' own).
    result: FloatArray = wrench - up @ params._gravity_map.T - params.offset_wrench
    c = params.spring_compliance
    if c > 0.0:
        # ToolParams.spring_torque(up, push) on floats: −c G (G (1 + u_z) + p) (u × ẑ).
        lifted = -float(result[2])
        push = lifted if lifted > 0.0 else 0.0  # np.maximum(−f_z, 0), +0 for −0 as numpy's
        u0, u1, u2 = up.tolist()
        G = params.G
        scale = -c * G * (G * (1.0 + u2) + push)
        result[3] -= scale * u1
        result[4] -= -scale * u0
    return result

"""Gravity and zero-drift compensation of a 6-axis F/T sensor, Eq. (22)–(27), and identification.

A sensor's raw reading is the sum of its zero drift, the weight of what hangs on it and the
contact wrench, all in the sensor frame {S} (Eq. 22):

    f = f_0 + f_g + f_c,    f_g = [R_world_sensorᵀ [0, 0, −G]ᵀ ;  r × (R_world_sensorᵀ [0, 0, −G]ᵀ)]

with G the tool's weight in [N], r its centre of mass in {S} in [m] and f_0 = [f0; tau0] the
offsets (Eq. 23–26). World Z points up (Eq. 23), so the direction of gravity needs no identifying:
in {S} it is −u with u = R_world_sensorᵀ e_z, the third row of R_world_sensor.

Identification (the paper defers to Bassi et al. 2009) is two decoupled linear least-squares
problems, one per block of the reading:

    force:   f_i   = f0   − G u_i          unknowns (f0, G),        regressor [I, −u_i]
    torque:  tau_i = tau0 + u_i × m        unknowns (tau0, m = G r), regressor [I, [u_i]×]

and r = m / G. Why this route rather than fitting r against the estimated gravity force
(tau_i = tau0 − [f̂_g,i]× r): both give the same r, since −[f̂_g,i]× = Ĝ [u_i]×, but here the
regressors hold only the kinematics u_i, so the noise is in the observations alone (no
errors-in-variables), their conditioning does not depend on G (a light tool does not make the
torque fit singular), and each block has unknowns of one unit (N or N·m), so its condition number
is unit-free and can be compared to a fixed threshold.

Identifiability (both regressors are dimensionless): with the gravity directions u_i of all poses
evenly around a cone of half-angle α, the force regressor has condition number cot(α/2); all poses
alike (or rotations about the vertical axis only, which leave u unchanged) make it singular: only
f0 − G u is observed. Gravity directions on one straight line (a line meets the unit sphere
twice: two distinct orientations, e.g. a flip by 180° about a horizontal axis) make the torque
regressor singular: a centre of mass shifted along that line changes every torque by the same
amount, which tau0 absorbs. Any three distinct gravity directions determine everything (three
points of a sphere are never collinear), so rotations about one horizontal axis through three or
more angles are enough: r along that axis is found too, from the torque it makes about the
perpendicular axes.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray, as_array
from comanip.tool_params import ToolParams, _check_rotations, _wrench_and_rotation


def gravity_wrench(rotation: npt.ArrayLike, params: ToolParams) -> FloatArray:
    """The load's weight as the sensor feels it, f_g of Eq. (23)–(25), sensor frame.

    Args:
        rotation: R_world_sensor, shape (3, 3), or (N, 3, 3) for a batch.
        params: The identified load.

    Returns:
        [R_world_sensorᵀ [0, 0, −G]; r × that] in [N], [N·m], shape (6,) or (N, 6).
    """
    R = np.asarray(rotation, dtype=np.float64)
    R = as_array(R, (-1, 3, 3) if R.ndim == 3 else (3, 3), "rotation")
    _check_rotations(R, "rotation")
    up = params.sensor_up(R[..., 2, :])
    wrench: FloatArray = up @ params._gravity_map.T
    if params.spring_compliance > 0.0:
        wrench[..., 3:] += params.spring_torque(up)
    return wrench


def compensate(wrench: npt.ArrayLike, rotation: npt.ArrayLike, params: ToolParams) -> FloatArray:
    """The contact wrench f_c = f − f_g − f_0, Eq. (27), sensor frame.

    Args:
        wrench: Raw reading [f; tau] in [N], [N·m], shape (6,), or (N, 6) for a batch.
        rotation: R_world_sensor at the time of the reading, shape (3, 3), or (N, 3, 3).
        params: The identified load and offsets.

    Returns:
        The contact wrench in the sensor frame, same shape as ``wrench``.

    Raises:
        ShapeError: On bad shapes, non-finite values, or a matrix that is not a rotation.
    """
    w, R = _wrench_and_rotation(wrench, rotation, "wrench")
    up = params.sensor_up(R[..., 2, :])
    result: FloatArray = w - up @ params._gravity_map.T - params._offset
    if params.spring_compliance > 0.0:
        # The contact's push along the spring compresses it too and moves the load's centre
        # of mass toward the sensor: its weight's torque changes as the sag's does. The force
        # part of f_c does not depend on r, so the push is read off it first.
        push = np.maximum(-result[..., 2], 0.0)
        result[..., 3:] -= params.spring_torque(up, push)
    return result


def wrench_to_world(wrench_sensor: npt.ArrayLike, R_world_sensor: npt.ArrayLike) -> FloatArray:
    """Rotate a wrench [f; tau] into world axes, same point of application (no translation).

    Args:
        wrench_sensor: Wrench in sensor coordinates, shape (6,) or (N, 6).
        R_world_sensor: Sensor orientation, shape (3, 3) or (N, 3, 3).

    Returns:
        [R f; R tau], same shape as ``wrench_sensor``.
    """
    w, R = _wrench_and_rotation(wrench_sensor, R_world_sensor, "wrench_sensor")
    # Rows [fᵀ; tauᵀ] times Rᵀ give [(R f)ᵀ; (R tau)ᵀ], for one pose or a batch.
    rotated: FloatArray = (w.reshape(*w.shape[:-1], 2, 3) @ np.swapaxes(R, -1, -2)).reshape(w.shape)
    return rotated

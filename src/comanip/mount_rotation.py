"""The rotation of a sensor in its mount, from readings at rest in several poses: the
rotation that best aligns the measured gravity directions with the model's (a tool's sensor
mounted a degree off would otherwise read part of the weight as contact).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from comanip._typing import FloatArray, as_array
from comanip.errors import NotIdentifiableError
from comanip.least_squares import DEFAULT_MAX_CONDITION, solve
from comanip.tool_params import _skews

MOUNT_ITERATIONS = 8
MOUNT_TOLERANCE_RAD = 1e-10


def mount_rotation(
    rotations: npt.ArrayLike,
    forces: npt.ArrayLike,
    *,
    max_condition: float = DEFAULT_MAX_CONDITION,
) -> FloatArray:
    """R_mount: the sensor's own axes in the frame the kinematics give it, from readings at rest.

    Not in the paper. The weight is felt along the gravity direction in the sensor's own axes,
    R_mountᵀ u (u = R_world_sensorᵀ e_z from the kinematics): f = f0 − G R_mountᵀ u. The
    rotation that best aligns the predicted with the measured directions is Wahba's problem;
    with f0 unknown it is solved by Gauss–Newton on R_mount ← R_mount exp([δ]×): to first order
    in δ, f = f0 − G u' − [u']× (G δ) with u' = R_mountᵀ u, linear in (f0, G, G δ).

    Args:
        rotations: R_world_sensor of each pose, shape (N, 3, 3).
        forces: Force readings in the sensor frame [N], shape (N, 3), nothing touching.
        max_condition: Largest condition number of the regressor.

    Returns:
        R_mount, shape (3, 3) (the identity for a sensor mounted as described).

    Raises:
        NotIdentifiableError: If the gravity directions do not determine the rotation (fewer
            than two distinct directions in the sensor frame) or no weight is felt.
    """
    R = as_array(rotations, (-1, 3, 3), "rotations")
    f = as_array(forces, (-1, 3), "forces")
    n = R.shape[0]
    up = R[:, 2, :]
    R_mount = np.eye(3)
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    for _ in range(MOUNT_ITERATIONS):
        u = up @ R_mount
        A = np.concatenate([eye, -u[:, :, None], -_skews(u)], axis=2).reshape(3 * n, 7)
        x, _cov, cond = solve(A, f.ravel())
        if cond > max_condition or x[3] <= 0.0:
            raise NotIdentifiableError(
                f"the sensor's mounting rotation is not determined by these poses (regressor "
                f"condition {cond:.3g}, weight {x[3]:.3g} N): tilt the sensor about two "
                f"horizontal axes, by 30° or more"
            )
        delta = x[4:] / x[3]
        R_mount = R_mount @ pin.exp3(delta)
        if float(np.linalg.norm(delta)) < MOUNT_TOLERANCE_RAD:
            break
    return R_mount

"""The readings' full linear response to the world's up: the sensor's gain errors and cross-talk
acting on its own load, which (G, r, mounting) cannot express (:func:`fit_coupling`).

At rest a sensor reads C w_g(u) + o, with w_g = −G [I; [r]×] u the load's weight (u the world's
up in the sensor's axes) and C = I + gain errors + cross-talk its sensitivity against the one its
factory calibration assumes. C w_g is still linear in u, but its torque part is no longer skew:
a gain error ε on τ_y alone adds ε G r_z u_x to τ_y with nothing on τ_x, and a cross-talk from
f_z into τ_x adds a term along u_z. Such a reading fits −G [r]× u only to within the non-skew
part, |ε| G |r| (1 % of 3.9 N at 67 mm: 2.6 mN·m, four times a 0.64 mN·m σ), and the fit's r
and tau0 are biased to spread it.

:func:`fit_coupling` regresses what the physical fit leaves, channel by channel, on [1, u]: the
offset's correction and a (6, 3) map, so the compensated reading of the load's weight is exact
to first order whatever C is. It needs the gravity directions to span an affine 3-space: poses
on one cone about an axis a (u·a the same for all, as on the cone plan without its start pose)
leave the offset along a and the map's response to a indistinguishable.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from comanip._typing import FloatArray
from comanip.compensation import gravity_wrench
from comanip.errors import NotIdentifiableError
from comanip.least_squares import solve
from comanip.tool_params import ToolParams

if TYPE_CHECKING:
    from comanip.identification import Residuals


class CouplingFit(NamedTuple):
    """Result of :func:`fit_coupling`.

    Attributes:
        offset: Correction of [f0; tau0] [N, N·m], shape (6,).
        coupling: The map of the residual on u [N, N·m], shape (6, 3).
        residual: What is left, shape (N, 6).
        condition: Condition number of the regressor [1, u] (N, 4).
        std_offset: Standard error of ``offset`` [N, N·m], shape (6,).
        sigma_force, sigma_torque: The residual's σ per force and torque axis [N, N·m].
    """

    offset: FloatArray
    coupling: FloatArray
    residual: FloatArray
    condition: float
    std_offset: FloatArray
    sigma_force: float
    sigma_torque: float


def _not_identifiable(X: FloatArray, cond: float, max_condition: float) -> str:
    weakest = np.linalg.svd(X, full_matrices=False)[2][-1]
    axis = weakest[1:] / np.linalg.norm(weakest[1:])
    along = X[:, 1:] @ axis
    if along.mean() < 0.0:
        axis, along = -axis, -along
    tilt = float(np.degrees(np.arccos(np.clip(along.mean(), -1.0, 1.0))))
    return (
        f"cannot separate the sensor's coupling on its load from its offsets: the gravity "
        f"directions of all {len(X)} readings lie (nearly) on one cone about the sensor axis "
        f"a ≈ [{', '.join(f'{v:+.3f}' for v in axis)}] (all at {tilt:.3g}° from it; regressor "
        f"[1, u] condition number {cond:.3g} > {max_condition:g}), so an offset and a response "
        f"to u along a read the same. Add poses at a second tilt from a (the start pose, or a "
        f"cone of another angle), or identify without estimate_coupling."
    )


def fit_coupling(up: FloatArray, residual: FloatArray, max_condition: float) -> CouplingFit:
    """The offset correction and (6, 3) map that best explain ``residual`` as δo + M u.

    Args:
        up: The world's up in the sensor's axes at each reading, shape (N, 3).
        residual: What the physical fit leaves of each reading, shape (N, 6).
        max_condition: Largest condition number of [1, u] accepted, > 1.

    Raises:
        NotIdentifiableError: If the readings' gravity directions do not span an affine
            3-space (fewer than 4 distinct ones, or all on one cone or plane); the message
            names the axis and says which poses to add.
    """
    n = len(up)
    X = np.hstack([np.ones((n, 1)), up])
    if n < 4:
        raise NotIdentifiableError(
            f"need readings in at least 4 gravity directions off one plane to identify the "
            f"sensor's coupling on its load, got {n} readings"
        )
    B = np.empty((4, 6))
    cond, cov = 1.0, np.eye(4)
    for j in range(6):
        B[:, j], cov, cond = solve(X, residual[:, j])
    if cond > max_condition:
        raise NotIdentifiableError(_not_identifiable(X, cond, max_condition))
    left = residual - X @ B
    dof = max(3 * n - 12, 1)
    sigma_f = math.sqrt(float(np.sum(left[:, :3] ** 2)) / dof)
    sigma_t = math.sqrt(float(np.sum(left[:, 3:] ** 2)) / dof)
    std0 = math.sqrt(float(cov[0, 0]))
    std_offset = np.array([sigma_f * std0] * 3 + [sigma_t * std0] * 3)
    return CouplingFit(B[0].copy(), B[1:].T.copy(), left, cond, std_offset, sigma_f, sigma_t)


def with_coupling(
    params: ToolParams, res: Residuals, R: FloatArray, W: FloatArray, max_condition: float
) -> tuple[ToolParams, Residuals]:
    """A physical fit's ``params`` with the coupling of what they leave of the readings ``W``
    at the poses ``R`` (:func:`comanip.identification.identify` with ``estimate_coupling``):
    offsets corrected, residuals and σ the final ones, the standard errors of G and r kept."""
    left = W - gravity_wrench(R, params) - params.offset_wrench
    fit = fit_coupling(params.sensor_up(R[:, 2, :]), left, max_condition)
    params = replace(
        params,
        f0=params.f0 + fit.offset[:3],
        tau0=params.tau0 + fit.offset[3:],
        coupling=params.coupling + fit.coupling,
    )
    residuals = replace(
        res,
        rms_force=np.sqrt(np.mean(fit.residual[:, :3] ** 2, axis=0)),
        rms_torque=np.sqrt(np.mean(fit.residual[:, 3:] ** 2, axis=0)),
        max_abs_force=float(np.max(np.abs(fit.residual[:, :3]))),
        max_abs_torque=float(np.max(np.abs(fit.residual[:, 3:]))),
        sigma_force=fit.sigma_force,
        sigma_torque=fit.sigma_torque,
        std_f0=fit.std_offset[:3],
        std_tau0=fit.std_offset[3:],
        condition_coupling=fit.condition,
    )
    return params, residuals

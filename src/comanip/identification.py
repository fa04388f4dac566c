"""Identification of a sensor's load and zero drift from readings in several poses (the paper
defers to Bassi et al. 2009): :func:`identify`, :func:`identify_offsets`, :func:`mount_rotation`.
The method, and why it is identifiable, is :mod:`comanip.compensation`'s docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from comanip._typing import FloatArray, as_array, frozen
from comanip.coupling import with_coupling
from comanip.errors import NotIdentifiableError, ParameterError, ShapeError
from comanip.least_squares import DEFAULT_MAX_CONDITION, solve
from comanip.mount_rotation import mount_rotation
from comanip.tool_params import ToolParams, _check_rotations, _skews

#: Default number of standard errors by which the weight G must exceed 0 for r = m / G to be
#: reported (below it r is undetermined, see :func:`identify`).
DEFAULT_MIN_WEIGHT_SNR = 3.0

#: The fewest poses that can determine (G, r, f0, tau0): three distinct gravity directions.
MIN_POSES = 3

#: Relative round-off floor: a weight below this times the largest force reading is zero.
_ROUND_OFF = 1e3 * float(np.finfo(np.float64).eps)


@dataclass(frozen=True, eq=False)
class Residuals:
    """How well the identified model explains the calibration readings, and how sure it is.

    The residual of pose i is its reading minus the identified f_0 + f_g (it is what
    :func:`compensate` returns for that reading, the contact wrench the calibration assumed zero).
    Standard errors assume white noise of one variance per block (pooled over the three axes).

    Attributes:
        rms_force: Per-axis RMS of the force residuals in [N], shape (3,).
        rms_torque: Per-axis RMS of the torque residuals in [N·m], shape (3,).
        max_abs_force: Largest |component| of a force residual in [N].
        max_abs_torque: Largest |component| of a torque residual in [N·m].
        n_poses: Number of readings used.
        condition_force: Condition number of the (dimensionless) force regressor [I, −u_i].
        condition_torque: Condition number of the torque regressor [I, [u_i]×] (1 when not used).
        sigma_force: Noise estimate √(RSS / degrees of freedom) of one force component in [N].
        sigma_torque: Same for one torque component in [N·m].
        std_G: Standard error of G in [N] (inf when G was not estimated).
        std_r: Standard error of r in [m], shape (3,) (inf where r is undetermined).
        std_f0: Standard error of f0 in [N], shape (3,).
        std_tau0: Standard error of tau0 in [N·m], shape (3,).
        r_identified: False when G is not significantly above 0: r is then reported as 0.
        condition_coupling: Condition number of the coupling's regressor [1, u_i] (1 when
            not used).
    """

    rms_force: FloatArray
    rms_torque: FloatArray
    max_abs_force: float
    max_abs_torque: float
    n_poses: int
    condition_force: float
    condition_torque: float
    sigma_force: float
    sigma_torque: float
    std_G: float
    std_r: FloatArray
    std_f0: FloatArray
    std_tau0: FloatArray
    r_identified: bool
    condition_coupling: float = 1.0

    def __post_init__(self) -> None:
        for name in ("rms_force", "rms_torque", "std_f0", "std_tau0"):
            object.__setattr__(self, name, frozen(as_array(getattr(self, name), (3,), name)))
        std_r = np.array(self.std_r, dtype=np.float64)
        if std_r.shape != (3,) or np.any(np.isnan(std_r)) or np.any(std_r < 0.0):
            raise ShapeError(f"std_r: expected 3 values >= 0 (inf allowed), got {self.std_r!r}")
        std_r.setflags(write=False)
        object.__setattr__(self, "std_r", std_r)
        if not math.isnan(self.std_G) and self.std_G < 0.0:
            raise ParameterError(f"std_G must be >= 0, got {self.std_G!r}")
        if self.n_poses < 1:
            raise ParameterError(f"n_poses must be >= 1, got {self.n_poses!r}")


class Identification(NamedTuple):
    """Result of :func:`identify`: unpack as ``params, residuals = identify(...)``."""

    params: ToolParams
    residuals: Residuals

    @property
    def r_identified(self) -> bool:
        """Whether the centre of mass was determined (G significantly above 0)."""
        return self.residuals.r_identified


def _fmt(v: FloatArray) -> str:
    return "[" + ", ".join(f"{x:+.3f}" for x in v) + "]"


def _force_not_identifiable(up: FloatArray, cond: float, max_condition: float) -> str:
    u_mean = up.mean(axis=0)
    u_mean /= np.linalg.norm(u_mean)
    spread = float(np.degrees(np.max(np.arccos(np.clip(up @ u_mean, -1.0, 1.0)))))
    return (
        f"cannot separate the weight G from the force offset f0 along the gravity direction "
        f"u ≈ {_fmt(u_mean)} (sensor frame), nor tau0 from the centre of mass r: the gravity "
        f"directions of all {len(up)} poses lie within {spread:.3g}° of each other in the sensor "
        f"frame (force regressor condition number {cond:.3g} > {max_condition:g}), so only "
        f"f0 − G·u is observed. Rotating about the vertical world axis does not change the "
        f"gravity direction in the sensor frame: add poses that tilt the sensor by tens of "
        f"degrees about at least two different horizontal axes."
    )


def _torque_not_identifiable(A_t: FloatArray, n: int, cond: float, max_condition: float) -> str:
    weakest = np.linalg.svd(A_t, full_matrices=False)[2][-1]
    d = weakest[3:] / np.linalg.norm(weakest[3:])
    return (
        f"cannot determine the component of the centre of mass r along d ≈ {_fmt(d)} (sensor "
        f"frame): the gravity directions of the {n} poses in the sensor frame lie (nearly) on one "
        f"line along d, as with only two distinct orientations or a flip by 180° about a "
        f"horizontal axis (torque regressor condition number {cond:.3g} > {max_condition:g}). "
        f"Shifting the centre of mass along d changes every pose's torque by the same amount, "
        f"which the offset tau0 absorbs. Add a pose whose gravity direction is off that line: "
        f"tilt the sensor about a different horizontal axis."
    )


def _check_options(min_poses: int, max_condition: float, min_weight_snr: float) -> None:
    if isinstance(min_poses, bool) or not isinstance(min_poses, int) or min_poses < MIN_POSES:
        raise ParameterError(
            f"min_poses must be an integer >= {MIN_POSES} (three distinct gravity directions "
            f"are the fewest that determine G, r, f0 and tau0), got {min_poses!r}"
        )
    if not (math.isfinite(max_condition) and max_condition > 1.0):
        raise ParameterError(f"max_condition must be a finite number > 1, got {max_condition!r}")
    if not (math.isfinite(min_weight_snr) and min_weight_snr >= 0.0):
        raise ParameterError(f"min_weight_snr must be a finite number >= 0, got {min_weight_snr!r}")


#: Gauss–Newton steps of :func:`mount_rotation`, and the step below which it has converged [rad]
#: (a mounting error of a few degrees converges in 3; each step is a 7-unknown least squares).
def identify(
    rotations: npt.ArrayLike,
    wrenches: npt.ArrayLike,
    *,
    min_poses: int = MIN_POSES,
    max_condition: float = DEFAULT_MAX_CONDITION,
    min_weight_snr: float = DEFAULT_MIN_WEIGHT_SNR,
    spring_compliance: float = 0.0,
    estimate_mount: bool = False,
    estimate_coupling: bool = False,
) -> Identification:
    """Identify G, r, f0 and tau0 by linear least squares from readings without contact, Eq. (27).

    With ``estimate_mount`` the sensor's mounting rotation is identified first
    (:func:`mount_rotation`, Wahba's problem on the force readings) and the fit is made in the
    sensor's own axes; the result carries it as ``mount_rotation``.

    With a known ``spring_compliance`` (1/k_s of the load's spring, see :class:`ToolParams`) the
    torque of the spring's sag, computed from the force fit's Ĝ, is removed before the torque
    fit, and the result carries it.

    A weight not significantly above zero (Ĝ <= min_weight_snr · std(Ĝ), or at round-off level)
    leaves r = m / G undetermined: r is then reported as 0 with ``r_identified = False``, tau0 is
    the mean torque (the fit with m = 0), and a slightly negative Ĝ is replaced by the constrained
    optimum G = 0 with f0 the mean force. Use :func:`identify_offsets` when the load is known to
    be negligible.

    Args:
        rotations: R_world_sensor of each pose (world Z up), shape (N, 3, 3).
        wrenches: Raw readings [f; tau] in the sensor frame, [N] and [N·m], shape (N, 6), with
            nothing touching the tool.
        min_poses: Fewest poses accepted, >= 3.
        max_condition: Largest condition number of either regressor, > 1; see
            :data:`DEFAULT_MAX_CONDITION`.
        min_weight_snr: Standard errors by which Ĝ must exceed 0 for r to be reported, >= 0.
        spring_compliance: c = 1/k_s [m/N] of the load's spring; 0: a rigid load.
        estimate_mount: Identify the sensor's mounting rotation first.
        estimate_coupling: Identify the sensor's coupling on its load last.

    Returns:
        The parameters and the fit's residuals, RMS and standard errors.

    Raises:
        ShapeError: On bad shapes, non-finite values, or a matrix that is not a rotation.
        ParameterError: On invalid options.
        NotIdentifiableError: If the poses are too few, too alike in tilt, or have gravity
            directions (nearly) on one line; or if Ĝ is negative beyond its noise (the message
            says what cannot be determined and which poses to add).
    """
    _check_options(min_poses, max_condition, min_weight_snr)
    R = as_array(rotations, (-1, 3, 3), "rotations")
    W = as_array(wrenches, (-1, 6), "wrenches")
    n = R.shape[0]
    if W.shape[0] != n:
        raise ShapeError(
            f"rotations and wrenches must hold one entry per pose, got {n} and {len(W)}"
        )
    if n < min_poses:
        raise NotIdentifiableError(
            f"need at least {min_poses} poses with distinct gravity directions in the sensor "
            f"frame to determine G, r, f0 and tau0 (two leave r along their difference "
            f"undetermined), got {n}; add poses that tilt the sensor about horizontal axes"
        )
    _check_rotations(R, "rotations")
    if estimate_coupling:
        physical = identify(
            R,
            W,
            min_poses=min_poses,
            max_condition=max_condition,
            min_weight_snr=min_weight_snr,
            spring_compliance=spring_compliance,
            estimate_mount=estimate_mount,
        )
        return Identification(*with_coupling(*physical, R, W, max_condition))
    if estimate_mount:

        def fit(rotated: FloatArray) -> Identification:
            return identify(
                rotated,
                W,
                min_poses=min_poses,
                max_condition=max_condition,
                min_weight_snr=min_weight_snr,
                spring_compliance=spring_compliance,
            )

        fit(R)  # its refusals say what the poses lack, before the mounting is tried
        R_mount = mount_rotation(R, W[:, :3], max_condition=max_condition)
        turned = fit(R @ R_mount)
        params = replace(turned.params, mount_rotation=pin.log3(R_mount))
        return Identification(params, turned.residuals)
    up = R[:, 2, :]  # u_i = R_world_sensorᵀ e_z, world up in the sensor frame, (N, 3)
    force, torque = W[:, :3], W[:, 3:]
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))

    A_f = np.concatenate([eye, -up[:, :, None]], axis=2).reshape(3 * n, 4)
    x_f, cov_f, cond_f = solve(A_f, force.ravel())
    if cond_f > max_condition:
        raise NotIdentifiableError(_force_not_identifiable(up, cond_f, max_condition))
    resid_f = force - (x_f[:3] - x_f[3] * up)
    sigma_f = math.sqrt(float(np.sum(resid_f**2)) / (3 * n - 4))
    std_x_f = sigma_f * np.sqrt(np.diag(cov_f))
    G_hat, std_G = float(x_f[3]), float(std_x_f[3])
    margin = max(min_weight_snr * std_G, _ROUND_OFF * float(np.max(np.abs(force))))
    if G_hat < -margin:
        raise NotIdentifiableError(
            f"the readings give a negative weight G = {G_hat:.4g} ± {std_G:.2g} N: they do not fit "
            f"f_g = R_world_sensorᵀ [0, 0, −G]. Check that the rotations are R_world_sensor (not "
            f"R_sensor_world), that world Z points up, and the sign convention of the sensor."
        )
    r_identified = G_hat > margin
    cond_t = 1.0
    sag = ToolParams(
        G=max(G_hat, 0.0),
        r=np.zeros(3),
        f0=np.zeros(3),
        tau0=np.zeros(3),
        spring_compliance=spring_compliance,
    )
    torque = torque - sag.spring_torque(up)
    if r_identified:
        f0, std_f0 = x_f[:3], std_x_f[:3]
        A_t = np.concatenate([eye, _skews(up)], axis=2).reshape(3 * n, 6)
        x_t, cov_t, cond_t = solve(A_t, torque.ravel())
        if cond_t > max_condition:
            raise NotIdentifiableError(_torque_not_identifiable(A_t, n, cond_t, max_condition))
        tau0, m = x_t[:3], x_t[3:]
        resid_t = torque - (tau0 + np.cross(up, m))
        sigma_t = math.sqrt(float(np.sum(resid_t**2)) / (3 * n - 6))
        std_x_t = sigma_t * np.sqrt(np.diag(cov_t))
        std_tau0, std_m = std_x_t[:3], std_x_t[3:]
        r = m / G_hat
        # Delta method for r = m / G; m and G come from independent (force, torque) noise.
        std_r = np.sqrt((std_m / G_hat) ** 2 + (m * std_G / G_hat**2) ** 2)
    else:
        if G_hat <= 0.0:
            G_hat = 0.0
            f0 = force.mean(axis=0)
            resid_f = force - f0
            sigma_f = math.sqrt(float(np.sum(resid_f**2)) / (3 * n - 3))
            std_f0 = np.full(3, sigma_f / math.sqrt(n))
        else:
            f0, std_f0 = x_f[:3], std_x_f[:3]
        tau0, r, std_r = torque.mean(axis=0), np.zeros(3), np.full(3, np.inf)
        resid_t = torque - tau0
        sigma_t = math.sqrt(float(np.sum(resid_t**2)) / (3 * n - 3))
        std_tau0 = np.full(3, sigma_t / math.sqrt(n))
    params = ToolParams(
        G=G_hat,
        r=r,
        f0=f0,
        tau0=tau0,
        spring_compliance=spring_compliance,
    )
    residuals = Residuals(
        rms_force=np.sqrt(np.mean(resid_f**2, axis=0)),
        rms_torque=np.sqrt(np.mean(resid_t**2, axis=0)),
        max_abs_force=float(np.max(np.abs(resid_f))),
        max_abs_torque=float(np.max(np.abs(resid_t))),
        n_poses=n,
        condition_force=cond_f,
        condition_torque=cond_t,
        sigma_force=sigma_f,
        sigma_torque=sigma_t,
        std_G=std_G,
        std_r=std_r,
        std_f0=std_f0,
        std_tau0=std_tau0,
        r_identified=r_identified,
    )
    return Identification(params, residuals)


def identify_offsets(wrenches: npt.ArrayLike) -> Identification:
    """Offsets only, f0 and tau0 = the mean reading: "the handle sensor needs its offsets only".

    The load is taken as part of the offsets (G = 0, r = 0), so the result holds in the pose the
    readings were taken in, or for any pose if the load is negligible against the sensor's noise.
    Use :func:`identify` when it is not.

    Args:
        wrenches: Raw readings [f; tau] in [N], [N·m], shape (N, 6), N >= 2, nothing touching.

    Returns:
        ToolParams.offsets_only(mean force, mean torque) and the spread of the readings about it
        (std_G and std_r are inf: not estimated).

    Raises:
        ShapeError: On a bad shape or non-finite values.
        NotIdentifiableError: With fewer than 2 readings (the noise cannot be estimated).
    """
    W = as_array(wrenches, (-1, 6), "wrenches")
    n = W.shape[0]
    if n < 2:
        raise NotIdentifiableError(
            f"need at least 2 readings to estimate the offsets and their noise, got {n}"
        )
    offset = W.mean(axis=0)
    resid = W - offset
    sigma_f = math.sqrt(float(np.sum(resid[:, :3] ** 2)) / (3 * n - 3))
    sigma_t = math.sqrt(float(np.sum(resid[:, 3:] ** 2)) / (3 * n - 3))
    rms = np.sqrt(np.mean(resid**2, axis=0))
    residuals = Residuals(
        rms_force=rms[:3],
        rms_torque=rms[3:],
        max_abs_force=float(np.max(np.abs(resid[:, :3]))),
        max_abs_torque=float(np.max(np.abs(resid[:, 3:]))),
        n_poses=n,
        condition_force=1.0,
        condition_torque=1.0,
        sigma_force=sigma_f,
        sigma_torque=sigma_t,
        std_G=math.inf,
        std_r=np.full(3, np.inf),
        std_f0=np.full(3, sigma_f / math.sqrt(n)),
        std_tau0=np.full(3, sigma_t / math.sqrt(n)),
        r_identified=False,
    )
    return Identification(ToolParams.offsets_only(offset[:3], offset[3:]), residuals)

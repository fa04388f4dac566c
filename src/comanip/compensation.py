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

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from comanip._typing import FloatArray, as_array, frozen
from comanip.errors import NotIdentifiableError, ParameterError, ShapeError

#: Largest |R^T R − I| entry accepted for a rotation matrix (float64 kinematics are ~1e-15 off).
ROTATION_TOLERANCE = 1e-6

#: Default largest condition number of either regressor. For gravity directions within a cone of
#: half-angle α the force regressor has cond = cot(α/2), so 100 means all gravity directions within
#: about 1.1° of their mean, and standard errors ~70× those of a calibration spread over the
#: sphere: add poses rather than trust such a fit.
DEFAULT_MAX_CONDITION = 100.0

#: Default number of standard errors by which the weight G must exceed 0 for r = m / G to be
#: reported (below it r is undetermined, see :func:`identify`).
DEFAULT_MIN_WEIGHT_SNR = 3.0

#: The fewest poses that can determine (G, r, f0, tau0): three distinct gravity directions.
MIN_POSES = 3

#: Relative round-off floor: a weight below this times the largest force reading is zero.
_ROUND_OFF = 1e3 * float(np.finfo(np.float64).eps)


def _skews(v: FloatArray) -> FloatArray:
    """Pinocchio's [v]× (``pin.skew``) of each row of ``v``, (N, 3) -> (N, 3, 3)."""
    return np.array([pin.skew(row) for row in v], dtype=np.float64).reshape(-1, 3, 3)


def _check_rotation(R: FloatArray, name: str) -> None:
    """Fast path of :func:`_check_rotations` for one (3, 3) matrix (called at the sensor rate)."""
    flat = R.ravel().tolist()
    if not all(map(math.isfinite, flat)):
        raise ShapeError(f"{name}: contains NaN or infinite values")
    a, b, c, d, e, f, g, h, i = flat
    # R Rᵀ = I is equivalent to Rᵀ R = I for a square matrix.
    error = max(
        abs(a * a + b * b + c * c - 1.0),
        abs(d * d + e * e + f * f - 1.0),
        abs(g * g + h * h + i * i - 1.0),
        abs(a * d + b * e + c * f),
        abs(a * g + b * h + c * i),
        abs(d * g + e * h + f * i),
    )
    if error > ROTATION_TOLERANCE:
        raise ShapeError(
            f"{name}: not a rotation matrix, max |R Rᵀ − I| = {error:.2e} > {ROTATION_TOLERANCE:g}"
        )
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if det <= 0.0:
        raise ShapeError(f"{name}: det = {det:.6g}, a reflection; a rotation has det = +1")


def _check_rotations(R: FloatArray, name: str) -> None:
    """Raise ShapeError unless every R (shape (..., 3, 3), finite) is orthonormal, det = +1."""
    if R.ndim == 2:
        _check_rotation(R, name)
        return
    if R.size == 0:
        return
    error = float(np.max(np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3))))
    if error > ROTATION_TOLERANCE:
        raise ShapeError(
            f"{name}: not a rotation matrix, max |RᵀR − I| = {error:.2e} > {ROTATION_TOLERANCE:g}"
        )
    det = float(np.min(np.linalg.det(R)))
    if det <= 0.0:
        raise ShapeError(f"{name}: det = {det:.6g}, a reflection; a rotation has det = +1")


def _wrench_and_rotation(
    wrench: npt.ArrayLike, rotation: npt.ArrayLike, name: str
) -> tuple[FloatArray, FloatArray]:
    try:
        w = np.asarray(wrench, dtype=np.float64)
        R = np.asarray(rotation, dtype=np.float64)
    except (TypeError, ValueError):
        w, R = np.empty(0), np.empty(0)  # as_array below raises with a message
    if w.shape == (6,) and R.shape == (3, 3) and np.isfinite(w).all():
        _check_rotation(R, "rotation")  # the 1 kHz path: one reading, one pose
        return w, R
    if w.ndim == 2:
        w = as_array(w, (-1, 6), name)
        R = as_array(rotation, (w.shape[0], 3, 3), "rotation")
    else:
        w = as_array(wrench, (6,), name)
        R = as_array(rotation, (3, 3), "rotation")
    _check_rotations(R, "rotation")
    return w, R


@dataclass(frozen=True, eq=False)
class ToolParams:
    """What hangs on a sensor and its zero drift, Eq. (23)–(26), all in the sensor frame.

    Attributes:
        G: Weight of the tool in [N], >= 0 (mass times g).
        r: Centre of mass of the tool in the sensor frame in [m], shape (3,).
        f0: Force offset (zero drift) in [N], shape (3,).
        tau0: Torque offset (zero drift) in [N·m], shape (3,).
        spring_compliance: c = 1/k_s [m/N] of a load riding on a spring along the sensor's z
            (the tool of Fig. 1); 0 for a rigid load, Eq. (25) exactly. With c > 0 the centre of
            mass sags toward the sensor by δx = c G (1 + u_z) (0 hanging straight down, u the
            world's up in the sensor frame), which adds −c G² (1 + u_z) (u × ẑ) to the torque.
        mount_rotation: θ u [rad] of R_mount, the sensor's own axes in the frame the kinematics
            give it (its mounting error, identified by :func:`identify` with
            ``estimate_mount``), shape (3,): the weight is felt along R_mountᵀ R_world_sensorᵀ
            (−e_z). Zero: mounted as described. The contact wrench stays in the sensor's own
            axes (what it reads).
    """

    G: float
    r: FloatArray
    f0: FloatArray
    tau0: FloatArray
    spring_compliance: float = 0.0
    mount_rotation: FloatArray = field(default_factory=lambda: np.zeros(3))
    # The gravity wrench is linear in u = R_world_sensorᵀ e_z: f_g = −G [I; [r]×] u. Kept so that
    # compensate() is one (6, 3) product at the sensor rate.
    _gravity_map: FloatArray = field(init=False, repr=False)
    _offset: FloatArray = field(init=False, repr=False)
    _R_mount: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        G = float(as_array(self.G, (), "G"))
        if G < 0.0:
            raise ParameterError(f"G: the weight must be >= 0 N, got {G!r}")
        object.__setattr__(self, "G", G)
        c = float(as_array(self.spring_compliance, (), "spring_compliance"))
        if c < 0.0:
            raise ParameterError(f"spring_compliance: must be >= 0 m/N, got {c!r}")
        object.__setattr__(self, "spring_compliance", c)
        for name in ("r", "f0", "tau0", "mount_rotation"):
            object.__setattr__(self, name, frozen(as_array(getattr(self, name), (3,), name)))
        R_mount = pin.exp3(np.asarray(self.mount_rotation, dtype=np.float64))
        R_mount.setflags(write=False)
        object.__setattr__(self, "_R_mount", R_mount)
        gravity_map = -G * np.vstack([np.eye(3), pin.skew(self.r)])
        gravity_map.setflags(write=False)
        offset = np.concatenate([self.f0, self.tau0])
        offset.setflags(write=False)
        object.__setattr__(self, "_gravity_map", gravity_map)
        object.__setattr__(self, "_offset", offset)

    @classmethod
    def offsets_only(cls, f0: npt.ArrayLike, tau0: npt.ArrayLike) -> ToolParams:
        """Parameters of a sensor whose load is ignored (G = 0, r = 0), e.g. the handle sensor."""
        return cls(
            G=0.0,
            r=np.zeros(3),
            f0=frozen(as_array(f0, (3,), "f0")),
            tau0=frozen(as_array(tau0, (3,), "tau0")),
        )

    @property
    def R_mount(self) -> FloatArray:
        """The identified mounting rotation, shape (3, 3), read-only (identity if none)."""
        return self._R_mount

    def sensor_up(self, up: FloatArray) -> FloatArray:
        """The world's up in the sensor's own axes, R_mountᵀ u, for u = R_world_sensorᵀ e_z of
        shape (3,) or (N, 3) (u itself when the mounting is as described)."""
        if not np.any(self.mount_rotation):
            return up
        turned: FloatArray = up @ self._R_mount
        return turned

    @property
    def offset_wrench(self) -> FloatArray:
        """The zero drift [f0; tau0] of Eq. (26), shape (6,), read-only."""
        return self._offset

    def to_dict(self) -> dict[str, float | list[float]]:
        """Plain floats and lists (JSON, YAML, msgpack), keys ``G, r, f0, tau0``, SI units."""
        return {
            "G": self.G,
            "r": self.r.tolist(),
            "f0": self.f0.tolist(),
            "tau0": self.tau0.tolist(),
            "spring_compliance": self.spring_compliance,
            "mount_rotation": self.mount_rotation.tolist(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ToolParams:
        """Inverse of :meth:`to_dict`.

        Raises:
            ParameterError: If a key is missing or unknown (a typo in a parameter file).
            ShapeError: If a value has the wrong shape or is not finite.
        """
        expected = {"G", "r", "f0", "tau0"}
        optional = {"spring_compliance", "mount_rotation"}
        if not expected <= set(data) <= expected | optional:
            missing = sorted(expected - set(data))
            unknown = sorted(set(data) - expected - optional)
            raise ParameterError(
                f"tool parameters need exactly the keys {sorted(expected)}; "
                f"missing {missing}, unknown {unknown}"
            )
        return cls(
            G=float(as_array(data["G"], (), "G")),
            r=as_array(data["r"], (3,), "r"),
            f0=as_array(data["f0"], (3,), "f0"),
            tau0=as_array(data["tau0"], (3,), "tau0"),
            spring_compliance=float(as_array(data.get("spring_compliance", 0.0), (), "c")),
            mount_rotation=as_array(data.get("mount_rotation", (0.0, 0.0, 0.0)), (3,), "mount"),
        )

    def spring_torque(self, up: FloatArray, push: FloatArray | float = 0.0) -> FloatArray:
        """Torque of the spring's compression on the load's weight, −c G (G (1 + u_z) + p)
        (u × ẑ), for u of shape (3,) or (N, 3): the sag under the weight, plus an axial push
        p ≥ 0 [N] toward the sensor (a contact at the tip) that compresses it by c p more."""
        scale = -self.spring_compliance * self.G * (self.G * (1.0 + up[..., 2]) + push)
        return np.stack([scale * up[..., 1], -scale * up[..., 0], np.zeros_like(scale)], axis=-1)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ToolParams):
            return NotImplemented
        return (
            self.G == other.G
            and self.spring_compliance == other.spring_compliance
            and all(
                np.array_equal(getattr(self, n), getattr(other, n))
                for n in ("r", "f0", "tau0", "mount_rotation")
            )
        )

    def __hash__(self) -> int:
        return hash((self.G, *self.r.tolist(), *self.f0.tolist(), *self.tau0.tolist()))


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


def _solve(A: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """Least squares by SVD: solution, (AᵀA)⁻¹, condition number of A (inf if rank-deficient)."""
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    if s[-1] <= s[0] * np.finfo(np.float64).eps * max(A.shape):
        return np.zeros(A.shape[1]), np.full((A.shape[1],) * 2, np.inf), math.inf
    x = Vt.T @ ((U.T @ b) / s)
    return x, (Vt.T / s**2) @ Vt, float(s[0] / s[-1])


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
        x, _cov, cond = _solve(A, f.ravel())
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


def identify(
    rotations: npt.ArrayLike,
    wrenches: npt.ArrayLike,
    *,
    min_poses: int = MIN_POSES,
    max_condition: float = DEFAULT_MAX_CONDITION,
    min_weight_snr: float = DEFAULT_MIN_WEIGHT_SNR,
    spring_compliance: float = 0.0,
    estimate_mount: bool = False,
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
    x_f, cov_f, cond_f = _solve(A_f, force.ravel())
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
        x_t, cov_t, cond_t = _solve(A_t, torque.ravel())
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

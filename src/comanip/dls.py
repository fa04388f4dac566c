"""Damped least squares inverse kinematics with variable damping (Eq. 19–21).

The solver of §3.4: q̇ = (JᵀJ + λ²I)⁻¹ Jᵀ ẏ, where the damping λ grows from 0 as the manipulability
δ = √det(J Jᵀ) falls below a threshold m (Chiaverini et al. 1994):

    λ² = 0                         if δ > m
    λ² = (1 − (δ/m)²) λ_max²       otherwise.

Far from singularities (δ > m) the solution is the exact inverse (Eq. 19); at a singularity the
joint speed stays bounded, ‖q̇‖ ≤ ‖ẏ‖ / (2λ_max).

Cost: the controller solves this every tick. For a square J, :func:`solve_square` (compiled
with numba; the controller's compiled tick calls it, and :func:`damped_least_squares` is its
checked wrapper, so the law is this code alone) factorizes J once, LU with partial pivoting:
δ = |det J| and, when δ > m, Eq. (19) itself; otherwise q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ ẏ, which equals
Eq. (20) (push-through identity) without forming JᵀJ's squared condition number on the
other side. A redundant J (more columns than rows) goes through the SVD.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray, as_array
from comanip.errors import ParameterError

_LU_SIGNATURE = "Tuple((float64[::1], float64))(float64[:, ::1], float64[::1])"
_SQUARE_SIGNATURE = (
    "Tuple((float64[::1], float64))(float64[:, ::1], float64[::1], float64, float64)"
)


# Explicit signatures: compiled when this module is imported (cached on disk by numba), never
# in the middle of a tick.
@nb.njit(_LU_SIGNATURE, cache=True)
def lu_solve(A: FloatArray, b: FloatArray) -> tuple[FloatArray, float]:  # pragma: no cover
    """x with A x = b and det A, by Gaussian elimination with partial pivoting (A, b kept);
    det A = 0 returns the partial x and 0."""
    n = b.shape[0]
    M = A.copy()
    x = b.copy()
    det = 1.0
    for k in range(n):
        piv = k
        big = abs(M[k, k])
        for i in range(k + 1, n):
            if abs(M[i, k]) > big:
                big = abs(M[i, k])
                piv = i
        if piv != k:
            det = -det
            for j in range(n):
                M[k, j], M[piv, j] = M[piv, j], M[k, j]
            x[k], x[piv] = x[piv], x[k]
        d = M[k, k]
        det *= d
        if d == 0.0:
            return x, 0.0
        for i in range(k + 1, n):
            f = M[i, k] / d
            if f != 0.0:
                for j in range(k + 1, n):
                    M[i, j] -= f * M[k, j]
                x[i] -= f * x[k]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= M[i, j] * x[j]
        x[i] = s / M[i, i]
    return x, det


@nb.njit(_SQUARE_SIGNATURE, cache=True)
def solve_square(
    J: FloatArray, ydot: FloatArray, m: float, lambda_max: float
) -> tuple[FloatArray, float]:  # pragma: no cover (compiled; tested through its wrapper)
    """q̇ of Eq. (19)–(21) for a square J, and λ²; nothing checked (the caller's job).

    δ = |det J| from one LU factorization; δ > m: q̇ = J⁻¹ ẏ (Eq. 19) and λ² = 0; otherwise
    λ² = (1 − (δ/m)²) λ_max² and q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ ẏ, Eq. (20).
    """
    qd, det = lu_solve(J, ydot)
    delta = abs(det)
    if delta > m:
        return qd, 0.0
    n = J.shape[0]
    lam2 = (1.0 - (delta / m) ** 2) * lambda_max**2
    JJt = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += J[i, k] * J[j, k]
            JJt[i, j] = acc
        JJt[i, i] += lam2
    y, _ = lu_solve(JJt, ydot)
    for j in range(n):
        acc = 0.0
        for i in range(n):
            acc += J[i, j] * y[i]
        qd[j] = acc
    return qd, lam2


def _check_params(m: float, lambda_max: float) -> None:
    if not (np.isfinite(m) and m > 0.0):
        raise ParameterError(f"m must be a finite number > 0, got {m!r}")
    if not (np.isfinite(lambda_max) and lambda_max > 0.0):
        raise ParameterError(f"lambda_max must be a finite number > 0, got {lambda_max!r}")


def _check_jacobian(J: npt.ArrayLike) -> FloatArray:
    J_arr = as_array(J, (6, -1), "J")
    if J_arr.shape[1] < 6:
        raise ParameterError(
            f"J: need at least 6 joints for a 6-D task, got {J_arr.shape[1]} columns"
        )
    return J_arr


def manipulability(J: npt.ArrayLike) -> float:
    """The distance to a singularity δ = √det(J Jᵀ) used in Eq. (21).

    Computed as the product of J's singular values, which equals √det(J Jᵀ) without squaring
    J's condition number.

    Args:
        J: Jacobian, shape (6, nv) with nv >= 6.

    Returns:
        δ >= 0.
    """
    J_arr = _check_jacobian(J)
    return float(np.prod(np.linalg.svd(J_arr, compute_uv=False)))


def _damping_squared(delta: float, m: float, lambda_max: float) -> float:
    if delta > m:
        return 0.0
    return (1.0 - (delta / m) ** 2) * lambda_max**2


def damping_squared(J: npt.ArrayLike, m: float, lambda_max: float) -> float:
    """Variable damping λ² of Eq. (21).

    Args:
        J: Jacobian, shape (6, nv) with nv >= 6.
        m: Manipulability threshold below which damping starts, > 0 (units of δ).
        lambda_max: Damping at the singularity (δ = 0), > 0.

    Returns:
        λ² in [0, λ_max²]: 0 when δ > m, (1 − (δ/m)²) λ_max² otherwise.

    Raises:
        ShapeError: If J is not (6, nv) or holds non-finite values.
        ParameterError: If m or lambda_max is not a finite positive number.
    """
    _check_params(m, lambda_max)
    return _damping_squared(manipulability(J), m, lambda_max)


class DampedSolution(NamedTuple):
    """q̇ of Eq. (20) and the damping λ² of Eq. (21) it was computed with."""

    qd: FloatArray  # (nv,) [rad/s]
    damping_squared: float


def damped_least_squares(
    J: npt.ArrayLike,
    ydot: npt.ArrayLike,
    m: float,
    lambda_max: float,
    *,
    check: bool = True,
) -> DampedSolution:
    """q̇ = (JᵀJ + λ²I)⁻¹ Jᵀ ẏ (Eq. 20) with λ² of Eq. (21), and that λ².

    A square J goes through :func:`solve_square` (the controller's own path). A redundant J
    through the singular value decomposition J = U Σ Vᵀ: δ = Π σᵢ and
    q̇ = V diag(σᵢ / (σᵢ² + λ²)) Uᵀ ẏ, algebraically equal to Eq. (20) without forming JᵀJ.

    Args:
        J: Jacobian of the controlled point, shape (6, nv), nv >= 6, rows [v; ω].
        ydot: Output-space velocity [v; ω] in [m/s, rad/s], shape (6,).
        m: Manipulability threshold of Eq. (21), > 0.
        lambda_max: Damping at the singularity, > 0.
        check: Validate the arguments (shapes, finite values, m and λ_max > 0). False is for
            callers whose values are valid by construction: J a float64 (6, 6) array from the
            model, ẏ a finite float64 (6,) array, m and λ_max checked once at configuration.

    Returns:
        q̇ in [rad/s], shape (nv,), and λ².
    """
    if check:
        _check_params(m, lambda_max)
        J_arr = _check_jacobian(J)
        ydot_arr = as_array(ydot, (6,), "ydot")
    else:
        J_arr = np.asarray(J)
        ydot_arr = np.asarray(ydot)
    if J_arr.shape[1] == 6:
        qd, lam2_square = solve_square(
            np.ascontiguousarray(J_arr, dtype=np.float64),
            np.ascontiguousarray(ydot_arr, dtype=np.float64),
            float(m),
            float(lambda_max),
        )
        return DampedSolution(qd, lam2_square)
    U, s, Vt = np.linalg.svd(J_arr, full_matrices=False)
    lam2 = _damping_squared(float(np.prod(s)), m, lambda_max)
    # With λ = 0, δ > m > 0 guarantees every σᵢ > 0; the guard only protects against underflow.
    denom = s**2 + lam2
    gain = np.divide(s, denom, out=np.zeros_like(s), where=denom > 0.0)
    return DampedSolution(np.asarray(Vt.T @ (gain * (U.T @ ydot_arr)), dtype=np.float64), lam2)


def joint_velocity(
    J: npt.ArrayLike, ydot: npt.ArrayLike, m: float, lambda_max: float
) -> FloatArray:
    """Joint velocity from an output-space velocity by damped least squares, Eq. (20).

    See :func:`damped_least_squares` for how it is evaluated.

    Args:
        J: Jacobian of the controlled point, shape (6, nv), rows [v; ω].
        ydot: Output-space velocity [v; ω] in [m/s, rad/s], shape (6,).
        m: Manipulability threshold of Eq. (21), > 0.
        lambda_max: Damping at the singularity, > 0.

    Returns:
        q̇ in [rad/s], shape (nv,). It equals J⁻¹ ẏ (Eq. 19) when δ > m.
    """
    return damped_least_squares(J, ydot, m, lambda_max).qd

"""Linear least squares for the calibration's fits, with the conditioning they are trusted at."""

from __future__ import annotations

import math

import numpy as np

from comanip._typing import FloatArray

#: Default largest condition number of either regressor. For gravity directions within a cone of
#: half-angle α the force regressor has cond = cot(α/2), so 100 means all gravity directions within
#: about 1.1° of their mean, and standard errors ~70× those of a calibration spread over the
#: sphere: add poses rather than trust such a fit.
DEFAULT_MAX_CONDITION = 100.0


def solve(A: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """Least squares by SVD: solution, (AᵀA)⁻¹, condition number of A (inf if rank-deficient)."""
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    if s[-1] <= s[0] * np.finfo(np.float64).eps * max(A.shape):
        return np.zeros(A.shape[1]), np.full((A.shape[1],) * 2, np.inf), math.inf
    x = Vt.T @ ((U.T @ b) / s)
    return x, (Vt.T / s**2) @ Vt, float(s[0] / s[-1])

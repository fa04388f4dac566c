"""3-vector algebra on Python floats, for the per-tick paths.

numpy's call overhead on a 3-vector is about 1 µs an operation on the project's machine, and
``np.cross`` alone costs 10–25 µs (it builds its operands through ``moveaxis``): several times
the arithmetic. These helpers take any sequence of three floats (a tuple, a list, a 1-D array's
``tolist()``) and return tuples.

Each one gives the same bits as the numpy call it replaces, because it does the same floating
point operations in the same order (``tests/test_vec3.py`` checks equality, not closeness):

* :func:`cross` is ``np.cross``: three products and a difference per component, unfused;
* :func:`dot` is ``a @ b`` of two 1-D float64 arrays: OpenBLAS's ``ddot`` sums the products in
  order, ``(a₀b₀ + a₁b₁) + a₂b₂``, for vectors this short (contiguous or strided);
* :func:`norm` is ``np.linalg.norm`` of a 1-D array: ``sqrt(x · x)``.

A matrix times a vector (``R @ v`` with R 2-D) is *not* among them: numpy hands it to BLAS's
``dgemv``, whose kernels fuse multiply-adds, so a float rewrite differs in the last bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Vec3 = tuple[float, float, float]


def cross(a: Sequence[float], b: Sequence[float]) -> Vec3:
    """a × b, bit for bit ``np.cross(a, b)``."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


def dot(a: Sequence[float], b: Sequence[float]) -> float:
    """a · b of two 3-vectors, bit for bit ``np.asarray(a) @ np.asarray(b)``."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm(a: Sequence[float]) -> float:
    """|a|, bit for bit ``np.linalg.norm(a)``."""
    a0, a1, a2 = a
    return math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)


def dot6(a: Sequence[float], b: Sequence[float]) -> float:
    """a · b of two 6-vectors, summed in order (bit for bit numpy's, as :func:`dot`)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]

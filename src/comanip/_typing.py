"""Array aliases, shape checks and the small array helpers shared by the library."""

from __future__ import annotations

import math
from typing import Final, TypeAlias

import numpy as np
import numpy.typing as npt

from comanip.errors import ParameterError, ShapeError

FloatArray: TypeAlias = npt.NDArray[np.float64]


def as_array(value: npt.ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    """Return ``value`` as a float64 array of ``shape``, or raise :class:`ShapeError`.

    Args:
        value: Anything numpy can turn into an array.
        shape: The required shape; ``-1`` in a position accepts any length there.
        name: The argument's name, used in the error message.

    Raises:
        ShapeError: If the shape differs or any element is NaN or infinite.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name}: cannot be read as a float array ({exc})") from exc
    if arr.ndim != len(shape) or any(
        want != -1 and got != want for got, want in zip(arr.shape, shape, strict=True)
    ):
        want_str = "×".join("N" if s == -1 else str(s) for s in shape) or "scalar"
        raise ShapeError(f"{name}: expected shape {want_str}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ShapeError(f"{name}: contains NaN or infinite values")
    return arr


def as_vector(value: npt.ArrayLike, length: int, name: str) -> FloatArray:
    """``as_array(value, (length,), name)`` with a quick path for the usual case, ``length``
    finite floats: ``np.all(np.isfinite(...))`` costs some µs on a tiny array, a Python check
    of the floats a fraction of that. Anything else goes through :func:`as_array` for its
    error."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return as_array(value, (length,), name)
    if arr.shape == (length,) and all(map(math.isfinite, arr.tolist())):
        return arr
    return as_array(value, (length,), name)


UNIT_TOLERANCE: Final = 1e-6
"""Accepted | |v| − 1 | of a vector given as a unit direction [-]."""


def frozen(value: npt.ArrayLike) -> FloatArray:
    """A read-only float64 copy of ``value`` (for the fields of immutable results)."""
    arr = np.array(value, dtype=np.float64)
    arr.setflags(write=False)
    return arr


def unit_vector(value: npt.ArrayLike, name: str) -> FloatArray:
    """``value``, a 3-vector, scaled to unit length (a new array).

    Raises:
        ShapeError: If it is not 3 finite floats.
        ParameterError: If it is zero (it has no direction).
    """
    v = as_array(value, (3,), name)
    norm = math.sqrt(float(v @ v))
    if norm == 0.0:
        raise ParameterError(f"{name}: a zero vector has no direction, got {v.tolist()}")
    unit: FloatArray = v / norm
    return unit


def checked_unit_vector(value: npt.ArrayLike, name: str) -> FloatArray:
    """``value``, a 3-vector given as a unit direction, renormalised (a new array).

    Raises:
        ShapeError: If it is not 3 finite floats, or its length is off 1 by more than
            :data:`UNIT_TOLERANCE`.
    """
    v = as_array(value, (3,), name)
    norm = math.sqrt(float(v @ v))
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        raise ShapeError(f"{name}: must be a unit vector, |{name}| = {norm:.9g}")
    unit: FloatArray = v / norm
    return unit

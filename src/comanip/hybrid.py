"""Task decomposition along the contact normal, Eq. (28)–(32).

With a frictionless point contact the contact force is along the surface normal (§5.1), so the
normal is estimated from the force itself, n = f_t / |f_t| (Eq. 28), and the task is split into
force control along n and position (hand) control across it:

    P_f = [n nᵀ 0; 0 I],   P_p = [I − n nᵀ 0; 0 I]          (Eq. 29–30)

Sign of n: f_t is the force the surface exerts on the tool, as the tool sensor measures it, so n
points out of the surface, toward the tool.

With no contact there is no normal. :class:`ContactNormalEstimator` decides contact with
hysteresis on |f_t| so the decision does not flicker at the threshold, and reports no normal
(``None``) when out of contact; the control law then uses :func:`free_space_projections`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np
import numpy.typing as npt

from comanip import vec3
from comanip._typing import FloatArray, as_array, checked_unit_vector
from comanip.errors import ParameterError, ShapeError


def projections(n: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Force and position projection operators, Eq. (29) and (30).

    Args:
        n: Unit contact normal in world axes, shape (3,).

    Returns:
        ``(P_f, P_p)``, each (6, 6). On the linear block P_f = n nᵀ and P_p = I − n nᵀ are
        complementary orthogonal projectors; the angular block of both is I, as in the paper.

    Raises:
        ShapeError: If n is not a finite unit 3-vector.
    """
    u = checked_unit_vector(n, "n")
    nnT = np.outer(u, u)
    P_f = np.eye(6)
    P_p = np.eye(6)
    P_f[:3, :3] = nnT
    P_p[:3, :3] = np.eye(3) - nnT
    return P_f, P_p


def free_space_projections() -> tuple[FloatArray, FloatArray]:
    """Projections out of contact: no force-controlled direction, the person has every axis.

    Returns:
        ``(P_f, P_p)`` with P_f's linear block 0 and P_p = I.
    """
    P_f = np.eye(6)
    P_f[:3, :3] = 0.0
    return P_f, np.eye(6)


def contact_normal(f_t: npt.ArrayLike) -> FloatArray:
    """The surface normal from the contact force, Eq. (28): n = f_t / |f_t|.

    Args:
        f_t: Contact force on the tool, world axes, [N], shape (3,), nonzero.

    Raises:
        ShapeError: If f_t is zero (there is no normal without a force).
    """
    f = as_array(f_t, (3,), "f_t")
    norm = float(np.linalg.norm(f))
    if norm == 0.0:
        raise ShapeError("f_t: a zero force defines no normal")
    return np.asarray(f / norm, dtype=np.float64)


class NormalEstimate(NamedTuple):
    """Output of :class:`ContactNormalEstimator`."""

    in_contact: bool
    normal: FloatArray | None  # (3,) unit, world axes, out of the surface; None out of contact
    force: float  # |f_t| in [N]


class ContactNormalEstimator:
    """Contact detection with hysteresis and the normal of Eq. (28).

    Contact begins when |f_t| rises above ``on_threshold`` and ends when it falls below
    ``off_threshold`` (< on_threshold), so a force hovering near one threshold cannot toggle the
    decision at the sample rate.

    Args:
        on_threshold: |f_t| in [N] above which contact begins.
        off_threshold: |f_t| in [N] below which contact ends, 0 < off_threshold < on_threshold.
    """

    def __init__(self, on_threshold: float, off_threshold: float) -> None:
        if not (math.isfinite(off_threshold) and off_threshold > 0.0):
            raise ParameterError(f"off_threshold must be finite and > 0, got {off_threshold!r}")
        if not (math.isfinite(on_threshold) and on_threshold > off_threshold):
            raise ParameterError(
                f"on_threshold must be finite and > off_threshold ({off_threshold}), "
                f"got {on_threshold!r}"
            )
        self.on_threshold = on_threshold
        self.off_threshold = off_threshold
        self._in_contact = False

    @property
    def in_contact(self) -> bool:
        return self._in_contact

    def reset(self) -> None:
        self._in_contact = False

    def update(self, f_t: npt.ArrayLike) -> NormalEstimate:
        """Update the contact decision with a new contact force and return the estimate.

        Args:
            f_t: Contact force on the tool (compensated, filtered), world axes, [N], shape (3,).
        """
        return self.step(as_array(f_t, (3,), "f_t"))

    def step(self, f: FloatArray) -> NormalEstimate:
        """:meth:`update` for a force that is already a finite float64 array of shape (3,)
        (sensor_io's filtered force): no check."""
        magnitude = vec3.norm(f.tolist())  # np.linalg.norm's bits
        if self._in_contact:
            self._in_contact = magnitude >= self.off_threshold
        else:
            self._in_contact = magnitude > self.on_threshold
        normal = np.asarray(f / magnitude, dtype=np.float64) if self._in_contact else None
        return NormalEstimate(self._in_contact, normal, magnitude)


@nb.njit(nb.void(nb.float64[::1], nb.float64[::1]), cache=True)
def project_across(v: FloatArray, n: FloatArray) -> None:  # pragma: no cover (compiled)
    """P_p of Eq. (30) on the (6,) ``v`` in place, for the unit ``n``: v[:3] −= n (n · v[:3]);
    nothing checked (the controller's tick calls it)."""
    across = n[0] * v[0] + n[1] * v[1] + n[2] * v[2]
    for i in range(3):
        v[i] = v[i] - n[i] * across


def guided_velocity(ydot_h: npt.ArrayLike, normal: npt.ArrayLike) -> FloatArray:
    """Hand-guiding velocity across the normal, ẏ_fh = P_p K_h f_h, Eq. (31)
    (:func:`project_across`).

    Args:
        ydot_h: K_h f_h from :func:`comanip.guiding.guiding_velocity`, (6,).
        normal: The unit contact normal n, (3,).
    """
    v = np.array(as_array(ydot_h, (6,), "ydot_h"))
    project_across(v, checked_unit_vector(normal, "normal"))
    return v

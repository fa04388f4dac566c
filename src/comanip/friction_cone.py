"""The contact normal kept inside the friction cone of the measured force (Coulomb).

A contact force f of a surface with friction coefficient μ lies in the cone of half-angle
atan μ about the surface's normal; so the normal lies in the same cone about f. Any estimate
of n built from more than f's direction — the kinetic friction taken out along the tip's
travel, a normal held from where the tip last slid, a prediction ahead — is only as good as
what it assumes, and when that fails (a travel that is not tangent: the spring compressing
under a stalled tip, a chord across a curve) it can leave the cone by tens of degrees; the force
loop of Eq. (32), which presses along the estimate, then measures too little force along it and
presses harder. :func:`within_cone` turns such an estimate back to the cone's surface, toward
f, in the plane of the two: the estimate is kept where it is physically possible and changed
the least otherwise.
"""

from __future__ import annotations

import math

import numpy as np

from comanip import vec3
from comanip._typing import FloatArray
from comanip.errors import ParameterError


def within_cone(estimate: FloatArray, force: FloatArray, half_angle: float) -> FloatArray:
    """``estimate`` (unit) if within ``half_angle`` [rad] of ``force``'s direction, else the
    unit vector at ``half_angle`` from it toward ``estimate``, in their plane.

    A zero ``force`` (no direction) leaves the estimate as it is; an estimate opposite to the
    force, with no plane, becomes the force's direction.
    """
    if not (math.isfinite(half_angle) and 0.0 <= half_angle < math.pi / 2):
        raise ParameterError(f"half_angle must be in [0, π/2) rad, got {half_angle!r}")
    # On floats (comanip.vec3), element by element as the numpy expressions were: same bits.
    f = force.tolist()
    size = vec3.norm(f)
    if size == 0.0:
        return estimate
    f_hat = (f[0] / size, f[1] / size, f[2] / size)
    e = estimate.tolist()
    cos = vec3.dot(e, f_hat)
    if cos >= math.cos(half_angle):
        return estimate
    across = (e[0] - cos * f_hat[0], e[1] - cos * f_hat[1], e[2] - cos * f_hat[2])
    across_size = vec3.norm(across)
    if across_size < 1e-12:
        return np.array(f_hat)
    c, s = math.cos(half_angle), math.sin(half_angle)
    return np.array([c * f_hat[i] + s * across[i] / across_size for i in range(3)])

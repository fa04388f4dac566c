"""The safety layer's edge weight compiled: :func:`comanip.edges.edge_weight_at` in one call.

:func:`comanip.edges.edge_weight_at` evaluated the fifteen margins of :mod:`comanip.edges` on
Python floats after a second Pinocchio pass, the largest part of the safety layer's tick for a
few dozen multiplications. Here the same margins and the same weight are computed on the chain of
:class:`comanip.chain.Chain` (the controller's compiled walk, :func:`comanip.chain.walk`):

* ρ = (p_w − p₁) · n with n = unit(a₂ × z₁), p_w joint 6's origin (the wrist point), and
  ∇ρ = nᵀ J_w + ((p_w − p₁) · (z₁ × n)) e₁, J_w's linear rows v_i = ω_i × (p_w − p_i);
* δ = |det J_w| by Gaussian elimination with partial pivoting (J_w, rows [v; ω]: any point on
  the flange gives the same determinant);
* the elbow's, the wrist's and the joint limits' margins, and the weight's loop, as
  :func:`comanip.edges.edge_margins` and :func:`comanip.edges.edge_weight` define them.

The sums are taken in another order than the reference's, so the two agree to rounding
(``tests/test_edge_kernel.py`` holds them to 1e-12 on random configurations and at the
singularities), not to the bit; a closing rate of at most 1e-12 counts as none in both.
Nothing is checked here: the wrapper in :mod:`comanip.edges` passes a checked q and the
model's chain.
"""

from __future__ import annotations

import math
from typing import Final

import numba as nb
import numpy as np

from ._typing import FloatArray
from .chain import point_jacobian, walk

#: Layout of the parameter vector ``e`` of :func:`edge_weight_kernel`.
E_ELBOW_MIN: Final = 0  # [rad]
E_WRIST_MIN: Final = 1  # [rad]
E_SHOULDER_MIN: Final = 2  # [m]
E_JOINT_MARGIN: Final = 3  # [rad]
E_MANIPULABILITY_MIN: Final = 4  # [m³]
E_RATE: Final = 5  # [1/s]
E_SIZE: Final = 6

#: The limits in the order the kernel considers them; its index names the one that binds.
LIMIT_NAMES: Final = (
    "elbow",
    "wrist",
    "shoulder",
    *(f"joint_{i // 2 + 1}_{'min' if i % 2 == 0 else 'max'}" for i in range(12)),
    "manipulability",
)

#: |sin| or |ρ| below which the arm counts as at a singularity (the manipulability's gradient
#: is then zero): one value for the kernel and :mod:`comanip.edges`.
SINGULAR_TOLERANCE: Final = 1e-12
#: Closing rates at or below this count as zero: a gradient entry that is 0 by the chain's
#: structure (the wrist point on joint 5's axis) comes out ±1e-17 from the walk, and on an
#: already crossed margin (h < 0) that rounding would stop the push dead (w = 0).
CLOSING_FLOOR: Final = 1e-12
ELBOW, WRIST = 2, 4  # indices of q₃ and q₅


@nb.njit(cache=True)
def _det6(A: FloatArray) -> float:  # pragma: no cover (compiled; tested against numpy)
    """det of a (6, 6) matrix by elimination with partial pivoting (A is not changed)."""
    M = A.copy()
    det = 1.0
    for c in range(6):
        pivot = c
        for r in range(c + 1, 6):
            if abs(M[r, c]) > abs(M[pivot, c]):
                pivot = r
        if M[pivot, c] == 0.0:
            return 0.0
        if pivot != c:
            for k in range(6):
                M[c, k], M[pivot, k] = M[pivot, k], M[c, k]
            det = -det
        det *= M[c, c]
        for r in range(c + 1, 6):
            factor = M[r, c] / M[c, c]
            for k in range(c, 6):
                M[r, k] -= factor * M[c, k]
    return det


@nb.njit(cache=True)
def shoulder_kernel(
    q: FloatArray, chain_R: FloatArray, chain_p: FloatArray, chain_axis: FloatArray
) -> tuple[float, FloatArray, float]:  # pragma: no cover (compiled; tested)
    """(ρ, ∇ρ (6,), |det J_w|) at q: :func:`comanip.edges.shoulder_distance` compiled."""
    _, _, joint_p, joint_w, z1 = walk(q, chain_R, chain_p, chain_axis)
    a2 = joint_w[1]
    n = np.empty(3)
    n[0] = a2[1] * z1[2] - a2[2] * z1[1]
    n[1] = a2[2] * z1[0] - a2[0] * z1[2]
    n[2] = a2[0] * z1[1] - a2[1] * z1[0]
    size = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    for j in range(3):
        n[j] /= size
    p_w = joint_p[5]
    r = np.empty(3)
    for j in range(3):
        r[j] = p_w[j] - joint_p[0, j]
    J = point_jacobian(joint_p, joint_w, p_w)  # J_w
    gradient = np.empty(6)
    for i in range(6):
        gradient[i] = n[0] * J[0, i] + n[1] * J[1, i] + n[2] * J[2, i]
    zn0 = z1[1] * n[2] - z1[2] * n[1]
    zn1 = z1[2] * n[0] - z1[0] * n[2]
    zn2 = z1[0] * n[1] - z1[1] * n[0]
    gradient[0] += r[0] * zn0 + r[1] * zn1 + r[2] * zn2
    rho = r[0] * n[0] + r[1] * n[1] + r[2] * n[2]
    return rho, gradient, abs(_det6(J))


_WEIGHT_SIGNATURE = (
    "Tuple((float64, int64, float64))(float64[::1], float64[::1], float64[:, :, ::1],"
    " float64[:, ::1], float64[:, ::1], float64[::1], float64[::1], float64[::1])"
)


@nb.njit(_WEIGHT_SIGNATURE, cache=True)
def edge_weight_kernel(
    q: FloatArray,
    qd: FloatArray,
    chain_R: FloatArray,
    chain_p: FloatArray,
    chain_axis: FloatArray,
    q_min: FloatArray,
    q_max: FloatArray,
    e: FloatArray,
) -> tuple[float, int, float]:  # pragma: no cover (compiled; tested against the reference)
    """(w_edge, index of the binding limit in :data:`LIMIT_NAMES` or −1, its margin or NaN)
    for the push q̇_p = ``qd`` at ``q`` (:func:`comanip.edges.edge_weight_at`)."""
    h = np.empty(16)
    closing = np.empty(16)
    s3, s5 = math.sin(q[ELBOW]), math.sin(q[WRIST])
    c3, c5 = math.cos(q[ELBOW]), math.cos(q[WRIST])
    g3 = (1.0 if s3 >= 0.0 else -1.0) * c3
    g5 = (1.0 if s5 >= 0.0 else -1.0) * c5
    h[0], closing[0] = abs(s3) - math.sin(e[E_ELBOW_MIN]), -(g3 * qd[ELBOW])
    h[1], closing[1] = abs(s5) - math.sin(e[E_WRIST_MIN]), -(g5 * qd[WRIST])
    rho, g_rho, delta = shoulder_kernel(q, chain_R, chain_p, chain_axis)
    sign = 1.0 if rho >= 0.0 else -1.0
    dot = 0.0
    for i in range(6):
        dot += sign * g_rho[i] * qd[i]
    h[2], closing[2] = abs(rho) - e[E_SHOULDER_MIN], -dot
    margin = e[E_JOINT_MARGIN]
    for i in range(6):
        h[3 + 2 * i], closing[3 + 2 * i] = q[i] - (q_min[i] + margin), -qd[i]
        h[4 + 2 * i], closing[4 + 2 * i] = (q_max[i] - margin) - q[i], qd[i]
    dot = 0.0
    if min(abs(s3), abs(s5), abs(rho)) > SINGULAR_TOLERANCE:
        for i in range(6):
            log_gradient = g_rho[i] / rho
            if i == ELBOW:
                log_gradient += c3 / s3
            elif i == WRIST:
                log_gradient += c5 / s5
            dot += delta * log_gradient * qd[i]
    h[15], closing[15] = delta - e[E_MANIPULABILITY_MIN], -dot
    weight, index, at = 1.0, -1, math.nan
    for k in range(16):
        if closing[k] <= CLOSING_FLOOR:
            continue
        w = min(1.0, e[E_RATE] * max(h[k], 0.0) / closing[k])
        if w < weight:
            weight, index, at = w, k, h[k]
    return weight, index, at

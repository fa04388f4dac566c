"""What a sensor carries and how its zero drifts: :class:`ToolParams` (G, r, f0, tau0, the
spring's compliance and the sensor's mounting), and the checks of the rotations they are used
with. Identified by :mod:`comanip.identification`, used by :mod:`comanip.compensation` (Eq. 27).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from comanip._typing import FloatArray, as_array, frozen
from comanip.errors import ParameterError, ShapeError

#: Largest |R^T R − I| entry accepted for a rotation matrix (float64 kinematics are ~1e-15 off).
ROTATION_TOLERANCE = 1e-6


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
        coupling: How the readings' response to the world's up departs from −G [I; [r]×]
            [N, N·m], shape (6, 3), in the sensor's own axes (identified by :func:`identify`
            with ``estimate_coupling``): the sensor's gain errors and cross-talk acting on its
            own load's weight, which no (G, r, mounting) gives (a gain error of 1 % on τ_y
            alone makes the torque map non-skew). Zero: a sensor reading its load as the
            physics says. Only the load's weight is corrected; a contact still reads through
            the sensor's own sensitivity.
    """

    G: float
    r: FloatArray
    f0: FloatArray
    tau0: FloatArray
    spring_compliance: float = 0.0
    mount_rotation: FloatArray = field(default_factory=lambda: np.zeros(3))
    coupling: FloatArray = field(default_factory=lambda: np.zeros((6, 3)))
    # The gravity wrench is linear in u = R_world_sensorᵀ e_z: f_g = (−G [I; [r]×] + coupling) u.
    # Kept so that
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
        object.__setattr__(self, "coupling", frozen(as_array(self.coupling, (6, 3), "coupling")))
        R_mount = pin.exp3(np.asarray(self.mount_rotation, dtype=np.float64))
        R_mount.setflags(write=False)
        object.__setattr__(self, "_R_mount", R_mount)
        gravity_map = -G * np.vstack([np.eye(3), pin.skew(self.r)]) + self.coupling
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

    def to_dict(self) -> dict[str, float | list[float] | list[list[float]]]:
        """Plain floats and lists (JSON, YAML, msgpack), keys ``G, r, f0, tau0``, SI units;
        ``coupling`` (6 rows of 3) only when it is not zero, so a file without it reads back."""
        data: dict[str, float | list[float] | list[list[float]]] = {
            "G": self.G,
            "r": self.r.tolist(),
            "f0": self.f0.tolist(),
            "tau0": self.tau0.tolist(),
            "spring_compliance": self.spring_compliance,
            "mount_rotation": self.mount_rotation.tolist(),
        }
        if np.any(self.coupling):
            data["coupling"] = self.coupling.tolist()
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ToolParams:
        """Inverse of :meth:`to_dict`.

        Raises:
            ParameterError: If a key is missing or unknown (a typo in a parameter file).
            ShapeError: If a value has the wrong shape or is not finite.
        """
        expected = {"G", "r", "f0", "tau0"}
        optional = {"spring_compliance", "mount_rotation", "coupling"}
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
            coupling=as_array(data.get("coupling", np.zeros((6, 3))), (6, 3), "coupling"),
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
                for n in ("r", "f0", "tau0", "mount_rotation", "coupling")
            )
        )

    def __hash__(self) -> int:
        return hash((self.G, *self.r.tolist(), *self.f0.tolist(), *self.tau0.tolist()))

"""What :class:`comanip.model.RobotModel` computes for a configuration: the frames of the end
structure (:class:`Kinematics`) and the contact's kinematics (:class:`ContactKinematics`), and
the check of a joint vector.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from comanip._typing import FloatArray, as_vector
from comanip.errors import ShapeError
from comanip.ur5 import (
    NUM_JOINTS,
)


def _read_only(array: npt.ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    # Shape check only: called at the control rate on Pinocchio's output, finite for finite q.
    # An array that is already read-only and owns its memory (what forward() hands over) is
    # kept as it is: nobody can write through it, so the copy would buy nothing.
    if (
        isinstance(array, np.ndarray)
        and array.dtype == np.float64
        and array.base is None
        and not array.flags.writeable
    ):
        arr = array
    else:
        arr = np.array(array, dtype=np.float64)
        arr.setflags(write=False)
    if arr.shape != shape:
        raise ShapeError(f"{name}: expected shape {shape}, got {arr.shape}")
    return arr


def joint_vector(q: npt.ArrayLike, name: str) -> FloatArray:
    """``as_array(q, (6,), name)`` with :func:`~comanip._typing.as_vector`'s quick path for
    the usual case, six finite floats."""
    return as_vector(q, NUM_JOINTS, name)


@dataclass(frozen=True)
class Kinematics:
    """Placements of the end-structure frames in the world at one configuration (Eq. 1–4).

    Attributes:
        T_world_tool0: UR flange, shape (4, 4).
        T_world_S1: Sensor I (handle sensor), shape (4, 4).
        T_world_S2: Sensor II (tool sensor), shape (4, 4).
        T_world_C1: Handle, shape (4, 4).
        T_world_C2: Contact point at the tool tip, T_world_S2 T_S2_C2(δx) (Eq. 4), shape (4, 4).
        delta_x: Spring compression δx used for C2, [m] (Eq. 2, clipped to the travel).
    """

    T_world_tool0: FloatArray
    T_world_S1: FloatArray
    T_world_S2: FloatArray
    T_world_C1: FloatArray
    T_world_C2: FloatArray
    delta_x: float

    def __post_init__(self) -> None:
        for name in ("T_world_tool0", "T_world_S1", "T_world_S2", "T_world_C1", "T_world_C2"):
            object.__setattr__(self, name, _read_only(getattr(self, name), (4, 4), name))

    @property
    def y(self) -> FloatArray:
        """Position of the contact point in the world, y of Eq. (1), [m], shape (3,)."""
        return self.T_world_C2[:3, 3]


class ContactKinematics(NamedTuple):
    """What the controller needs of one configuration, from one kinematics pass.

    Equal to what :meth:`RobotModel.forward` and :meth:`RobotModel.contact_jacobian` give
    (the same Pinocchio calls, once instead of twice).

    Attributes:
        J: Contact-point Jacobian J_q of Eq. (5) at ``delta_x``, rows [v; ω], world axes, (6, 6).
        R_world_S2: Orientation of sensor II, (3, 3).
        z_tool: Its Z column, the tool axis, as three floats.
        delta_x: Spring compression δx, [m] (Eq. 2, clipped to the travel).
    """

    J: FloatArray
    R_world_S2: FloatArray
    z_tool: tuple[float, float, float]
    delta_x: float

"""The arm's kinematic chain as arrays, read once from the Pinocchio model, for the compiled
tick (:mod:`comanip.tick_kernel`), which walks it by hand: each joint's placement in its parent
and its axis, and sensor II's placement on the last joint.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from ._typing import FloatArray
from .errors import ParameterError
from .model import RobotModel
from .ur5 import FRAME_S2, NUM_JOINTS

_AXES: Final = {
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
}


@dataclass(frozen=True)
class Chain:
    """The arm's kinematic chain as arrays, read once from the Pinocchio model.

    Attributes:
        R: Each joint's placement rotation in its parent joint's frame, (6, 3, 3).
        p: Each joint's placement translation in its parent's frame [m], (6, 3).
        axis: Each joint's rotation axis in its own frame (unit), (6, 3).
        R_s2: Sensor II's placement rotation in joint 6's frame, (3, 3).
        p_s2: Its translation [m], (3,).
    """

    R: FloatArray
    p: FloatArray
    axis: FloatArray
    R_s2: FloatArray
    p_s2: FloatArray

    @classmethod
    def from_model(cls, robot: RobotModel) -> Chain:
        """The chain of ``robot``: six revolute joints in series, sensor II on the last.

        Raises:
            ParameterError: If the model is not such a chain.
        """
        model = robot.model
        if model.njoints != NUM_JOINTS + 1:
            raise ParameterError(f"tick kernel: {model.njoints - 1} joints, expected 6")
        R = np.zeros((NUM_JOINTS, 3, 3))
        p = np.zeros((NUM_JOINTS, 3))
        axis = np.zeros((NUM_JOINTS, 3))
        for i in range(1, NUM_JOINTS + 1):
            if model.parents[i] != i - 1:
                raise ParameterError("tick kernel: the joints must form one serial chain")
            joint = model.joints[i]
            name = joint.shortname()
            if name == "JointModelRevoluteUnaligned":
                a = np.asarray(joint.extract().axis, dtype=np.float64)
            elif name in _AXES:
                a = np.array(_AXES[name])
            else:
                raise ParameterError(f"tick kernel: joint {i} is a {name}, not revolute")
            placement = model.jointPlacements[i]
            R[i - 1] = placement.rotation
            p[i - 1] = placement.translation
            axis[i - 1] = a / np.linalg.norm(a)
        frame = model.frames[model.getFrameId(FRAME_S2)]
        if frame.parentJoint != NUM_JOINTS:
            raise ParameterError("tick kernel: sensor II must sit on the last joint")
        placement = frame.placement
        return cls(
            np.ascontiguousarray(R),
            np.ascontiguousarray(p),
            np.ascontiguousarray(axis),
            np.ascontiguousarray(placement.rotation, dtype=np.float64),
            np.ascontiguousarray(placement.translation, dtype=np.float64),
        )

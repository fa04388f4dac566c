"""The UR5 as comanip knows it: where its URDF is installed, the names of its frames, its DH
parameters, its joint count and the named configurations (home, and one at each singularity)
the tests and scenarios use. :class:`comanip.model.RobotModel` builds the kinematics from it.
"""

from __future__ import annotations

import math
import pathlib
import sys
import sysconfig

import numpy as np

from comanip._typing import FloatArray
from comanip.errors import ModelError

#: Where example-robot-data installs the UR5 URDF, relative to a site-packages directory.
UR5_URDF_RELATIVE_PATH = pathlib.Path(
    "cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
)
#: The joint that carries the flange and everything mounted on it.
WRIST_3_JOINT = "wrist_3_joint"
#: The UR flange frame the end structure is mounted on.
FLANGE_FRAME = "tool0"
FRAME_S1 = "S1"
FRAME_S2 = "S2"
FRAME_C1 = "C1"
FRAME_C2_UNLOADED = "C2_unloaded"
#: Joints of the UR5, in the order of q.
NUM_JOINTS = 6

#: UR5 Denavit–Hartenberg parameters (Universal Robots' published values), [m] and [rad]. The
#: URDF reproduces them exactly in its base frame ``base`` (see the module docstring).
UR5_DH_D = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)
UR5_DH_A = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
UR5_DH_ALPHA = (math.pi / 2.0, 0.0, 0.0, math.pi / 2.0, -math.pi / 2.0, 0.0)

# Reference configurations, [rad]. With the DH parameters above the Jacobian determinant of the
# UR5 is det J = s3 s5 a2 a3 (a2 c2 + a3 c23 + d5 s234) (s3 = sin q3, c23 = cos(q2 + q3), ...), for
# any reference point on the flange, so each singular pose below zeroes exactly one factor.


def _configuration(*angles: float) -> FloatArray:
    q = np.array(angles, dtype=np.float64)
    q.setflags(write=False)
    return q


_HALF_PI = math.pi / 2.0
#: Home: elbow up, forearm horizontal, tool0's Z axis pointing straight down, far from all three
#: singularities (smallest singular value of the contact Jacobian ≈ 0.2).
Q_HOME = _configuration(0.0, -_HALF_PI, _HALF_PI, -_HALF_PI, -_HALF_PI, 0.0)
#: Wrist singularity, sin q5 = 0: the axes of joints 4 and 6 are parallel.
Q_WRIST_SINGULAR = _configuration(0.0, -_HALF_PI, _HALF_PI, -_HALF_PI, 0.0, 0.0)
#: Elbow singularity, sin q3 = 0: upper arm and forearm aligned, the arm stretched.
Q_ELBOW_SINGULAR = _configuration(0.0, -math.pi / 3.0, 0.0, -_HALF_PI, -_HALF_PI, 0.0)
#: Shoulder singularity, a2 c2 + a3 c23 + d5 s234 = 0: the wrist point (where the axes of joints 5
#: and 6 meet) lies in the plane through the axis of joint 1 parallel to the axis of joint 2, i.e.
#: on the axis of joint 1 up to the UR's constant lateral offset. Built with the upper arm vertical
#: (c2 = 0) and s234 = 1, so that c23 = −d5 / a3.
Q_SHOULDER_SINGULAR = _configuration(
    0.0,
    -_HALF_PI,
    _HALF_PI - math.acos(-UR5_DH_D[4] / UR5_DH_A[2]),
    _HALF_PI + math.acos(-UR5_DH_D[4] / UR5_DH_A[2]),
    -_HALF_PI,
    0.0,
)


def ur5_urdf_path() -> pathlib.Path:
    """Locate the UR5 URDF installed by the ``example-robot-data`` package.

    The package has no importable module; its files live under ``cmeel.prefix`` in a
    site-packages directory, which is searched for on ``sys.path`` and in sysconfig's paths.

    Returns:
        The absolute path of ``ur5_robot.urdf``.

    Raises:
        ModelError: If no site-packages directory holds it.
    """
    config_paths = sysconfig.get_paths()
    roots = [*sys.path, config_paths["purelib"], config_paths["platlib"]]
    for root in roots:
        candidate = pathlib.Path(root or ".") / UR5_URDF_RELATIVE_PATH
        if candidate.is_file():
            return candidate.resolve()
    raise ModelError(
        f"UR5 URDF not found: no directory on sys.path or in sysconfig holds "
        f"{UR5_URDF_RELATIVE_PATH}; install the 'example-robot-data' package or pass urdf_path"
    )

"""The controller's tick compiled: the contact kinematics (Eq. 1–5), then the hybrid law.

:func:`tick` is two calls: :func:`comanip.chain.contact_pass` (sensor II's placement, δx of
Eq. 2 with the tool's weight, the contact point and its Jacobian, walked along the chain read
once from the Pinocchio model) and :func:`comanip.control_law.law` (Eq. 18, 28–34, 19–21 and
the limits), on float64 vectors named in :mod:`comanip.tick_layout`. A tick costs microseconds
instead of the ~100 µs of Python calling into C for 3- and 6-vectors.

Nothing is checked here: the caller passes valid, finite inputs (decoded messages, a model
built from a checked tool description, parameters checked once). ``tests/test_tick_kernel.py``
holds the tick to Pinocchio's kinematics and :func:`~comanip.control_law.joint_command` to
1e-9 on random inputs, in and out of contact, on both DLS branches and at the UR5's
singularities.

Every kernel is compiled when its module is imported (explicit signatures, cached on disk by
numba), never in the middle of a tick.
"""

from __future__ import annotations

import numba as nb

from ._typing import FloatArray
from .chain import Chain, contact_pass, tool_vector
from .control_law import ControlLawParams, law, pack_params
from .model import RobotModel
from .tick_layout import X_FS, X_LEVER_OFFSET, X_Q

_F8 = nb.float64
_SIGNATURE = _F8[::1](
    _F8[::1], _F8[::1], _F8[::1], _F8[:, :, ::1], _F8[:, ::1], _F8[:, ::1], _F8[:, ::1], _F8[::1]
)


@nb.njit(_SIGNATURE, cache=True)
def tick(
    x: FloatArray,
    p: FloatArray,
    k: FloatArray,
    chain_R: FloatArray,
    chain_p: FloatArray,
    chain_axis: FloatArray,
    R_s2: FloatArray,
    p_s2: FloatArray,
) -> FloatArray:  # pragma: no cover (compiled; tested against the reference)
    """One controller tick: q̇ [rad/s], shape (6,), from the inputs ``x`` (layout ``X_*``),
    the law's parameters ``p``, the tool ``k`` (:func:`comanip.chain.tool_vector`) and the
    chain."""
    J, z, _ = contact_pass(
        x[X_Q : X_Q + 6], x[X_FS], x[X_LEVER_OFFSET], chain_R, chain_p, chain_axis, R_s2, p_s2, k
    )
    return law(x, p, J, z)[0]


class TickKernel:
    """:func:`tick` bound to one robot and one set of gains.

    Args:
        robot: The model (its chain and tool).
        params: The law's parameters.
        with_sag: δx includes the tool's weight (as the controller's kinematics do).
    """

    def __init__(self, robot: RobotModel, params: ControlLawParams, with_sag: bool = True) -> None:
        chain = Chain.from_model(robot)
        self._args = (
            pack_params(params, robot.tool.spring_stiffness),
            tool_vector(robot, with_sag),
            chain.R,
            chain.p,
            chain.axis,
            chain.R_s2,
            chain.p_s2,
        )

    def __call__(self, x: FloatArray) -> FloatArray:
        """q̇ for the inputs ``x`` (float64, shape (44,), layout ``X_*``)."""
        qd: FloatArray = tick(x, *self._args)
        return qd


__all__ = ["TickKernel", "tick"]

"""The unchecked per-sample paths of sensor_io give the checked ones' numbers to the bit.

Equality, not closeness: each fast path does the same floating point operations in the same
order as the checked function it stands for (the numpy products on the same arrays), so any
difference would be a changed formula and the lockstep experiments' figures would move.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from comanip.compensation import ToolParams, compensate
from comanip.compensation_sample import compensate_reading
from comanip.filters import LowPassFilter
from comanip.hybrid import ContactNormalEstimator
from comanip.model import RobotModel
from comanip.tool import ToolDescription


def _params(rng: np.random.Generator, spring: bool, mount: bool) -> ToolParams:
    return ToolParams(
        G=float(rng.uniform(0.5, 20.0)),
        r=rng.normal(0.0, 0.05, 3),
        f0=rng.normal(0.0, 2.0, 3),
        tau0=rng.normal(0.0, 0.2, 3),
        spring_compliance=5e-4 if spring else 0.0,
        mount_rotation=rng.normal(0.0, 0.02, 3) if mount else np.zeros(3),
    )


def test_compensate_reading_equals_compensate() -> None:
    rng = np.random.default_rng(3)
    for k in range(2000):
        params = _params(rng, spring=k % 2 == 0, mount=k % 3 == 0)
        T = np.eye(4)
        T[:3, :3] = pin.exp3(rng.normal(0.0, 2.0, 3))
        R = T[:3, :3]  # a view into a placement, as sensor_io's
        wrench = np.asarray(tuple(rng.normal(0.0, 10.0, 6).tolist()))
        got = compensate_reading(wrench, R, params)
        assert got.tolist() == compensate(wrench, R, params).tolist()


def test_filter_step_equals_update() -> None:
    rng = np.random.default_rng(4)
    checked, fast = LowPassFilter(5.0, 500.0, dim=6), LowPassFilter(5.0, 500.0, dim=6)
    x, u_prev = None, None  # the state as the filter computed it with np.outer
    for _ in range(500):
        u = rng.normal(0.0, 3.0, 6)
        a, b = checked.update(u), fast.step(u.copy())
        assert a.value.tolist() == b.value.tolist()
        assert a.derivative.tolist() == b.derivative.tolist()
        if x is None or u_prev is None:
            x = np.vstack([u, np.zeros(6)])
        else:
            x = checked._Ad @ x + np.outer(checked._Bd, u_prev + u)
        u_prev = u
        assert b.value.tolist() == x[0].tolist() and b.derivative.tolist() == x[1].tolist()


def test_normal_step_equals_update() -> None:
    rng = np.random.default_rng(5)
    checked, fast = ContactNormalEstimator(1.0, 0.5), ContactNormalEstimator(1.0, 0.5)
    for _ in range(500):
        f = rng.normal(0.0, 1.0, 3)
        a, b = checked.update(f), fast.step(f)
        assert (a.in_contact, a.force) == (b.in_contact, b.force)
        assert (a.normal is None) == (b.normal is None)
        if a.normal is not None and b.normal is not None:
            assert a.normal.tolist() == b.normal.tolist()


def test_sensor_placements_equal_forward() -> None:
    robot = RobotModel.from_urdf(ToolDescription.default())
    rng = np.random.default_rng(6)
    for _ in range(200):
        q = rng.uniform(-3.0, 3.0, 6)
        kin = robot.forward(q)
        T1, T2 = robot.sensor_placements(q)
        assert T1.tolist() == kin.T_world_S1.tolist()
        assert T2.tolist() == kin.T_world_S2.tolist()
        assert T2.flags.c_contiguous == kin.T_world_S2.flags.c_contiguous

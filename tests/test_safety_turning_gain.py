"""The safety service turns the tool at k_angle_held toward a normal sensor_io holds and at
k_angle toward one that moves with the tip, blended (services/safety/core.py,
docs/choices.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from comanip.services.safety.core import SafetyConfig, SafetyLogic

from comanip.keys import Sensor
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import CompensatedWrench, RobotState
from comanip.model import RobotModel
from comanip.scenario import Region as RegionSpec
from comanip.tool import ToolDescription
from comanip.ur5 import Q_HOME

PERIOD = 0.008
TILT = math.radians(5.0)


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


def _turning_speeds(robot: RobotModel, held: list[bool]) -> list[float]:
    """|ω_r| per tick with the arm at home and the surface's normal 5° off the tool's axis,
    sensor_io's ``normal_held`` flag per tick as given."""
    safety = SafetyLogic(SafetyConfig(region=RegionSpec(type="none")), robot)
    q = np.array(Q_HOME, dtype=float)
    z = robot.forward(q).T_world_S2[:3, 2]
    across = np.cross(z, [1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    normal = -(math.cos(TILT) * z + math.sin(TILT) * across)
    speeds = []
    for k, is_held in enumerate(held):
        t = k * PERIOD
        state = RobotState(
            stamp=t,
            seq=k,
            q=tuple(q),
            qd=(0.0,) * 6,
            robot_mode=RobotMode.RUNNING,
            safety_mode=SafetyMode.NORMAL,
            period=PERIOD,
        )
        tool = CompensatedWrench(
            stamp=t,
            seq=k,
            sensor=Sensor.TOOL.value,
            wrench_sensor=(0.0, 0.0, -6.0, 0.0, 0.0, 0.0),
            wrench_world=(*(6.0 * normal).tolist(), 0.0, 0.0, 0.0),
            wrench_world_rate=(0.0,) * 6,
            in_contact=True,
            normal=tuple(normal.tolist()),
            normal_held=is_held,
            state_stamp=t,
        )
        safety.update(state, t)
        command = safety.update(tool, t)
        assert command is not None
        speeds.append(float(np.linalg.norm(command.ydot_r[3:])))
    return speeds


def test_a_held_normal_is_turned_to_at_the_held_gain_blended(robot: RobotModel) -> None:
    """A moving normal from the touch: 2/s · 5° throughout. Held from 1 s to 3 s: the gain
    blends to 4/s with the 0.2 s time constant (63 % of the gap after 0.2 s, within 1 % after
    1.5 s), never by a step over a tenth of the gap; released, back to 2/s the same way."""
    ticks = int(4.5 / PERIOD)
    held = [1.0 <= k * PERIOD < 3.0 for k in range(ticks)]
    speeds = np.array(_turning_speeds(robot, held))
    slow, fast = 2.0 * TILT, 4.0 * TILT
    on, off = int(1.0 / PERIOD), int(3.0 / PERIOD)
    np.testing.assert_allclose(speeds[:on], slow, rtol=1e-6)
    # A first-order blend sampled at 8 ms: the gap shrinks by (1 − 8/200) a tick.
    k = int(0.2 / PERIOD)
    gap = (fast - speeds[on + k - 1]) / (fast - slow)
    assert gap == pytest.approx((1.0 - PERIOD / 0.2) ** k, rel=1e-6)
    assert gap == pytest.approx(math.exp(-1.0), abs=0.01)
    assert speeds[off - 1] == pytest.approx(fast, rel=0.01)
    assert np.abs(np.diff(speeds)).max() < 0.1 * (fast - slow)
    assert np.all(np.diff(speeds[on:off]) >= 0.0)
    assert np.all(np.diff(speeds[off:]) <= 0.0)
    assert speeds[-1] == pytest.approx(slow, rel=0.01)


def test_a_normal_held_without_a_normal_is_refused() -> None:
    """The message's own rule: the flag names a normal, so none without one."""
    with pytest.raises(ValueError, match="normal_held"):
        CompensatedWrench(
            stamp=0.0,
            seq=0,
            sensor=Sensor.TOOL.value,
            wrench_sensor=(0.0,) * 6,
            wrench_world=(0.0,) * 6,
            wrench_world_rate=(0.0,) * 6,
            in_contact=False,
            normal_held=True,
            state_stamp=0.0,
        )

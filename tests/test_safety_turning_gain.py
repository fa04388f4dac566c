"""The safety service turns the tool at k_angle_still while the tip is still and at k_angle
while it slides, blended (services/safety/core.py, docs/choices.md)."""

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


def _turning_speeds(
    robot: RobotModel, pan_rate: float, seconds: float, stop_at: float = math.inf
) -> list[float]:
    """|ω_r| per tick with the surface's normal 5° off the tool's axis, the arm at home or
    panning at ``pan_rate`` [rad/s] until ``stop_at`` [s] (the tip sliding at about 4 mm/s
    per 0.01 rad/s)."""
    config = SafetyConfig(region=RegionSpec(type="none"))
    safety = SafetyLogic(config, robot)
    q = np.array(Q_HOME, dtype=float)
    z = robot.forward(q).T_world_S2[:3, 2]
    across = np.cross(z, [1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    normal = -(math.cos(TILT) * z + math.sin(TILT) * across)
    speeds = []
    for k in range(int(seconds / PERIOD)):
        t = k * PERIOD
        qd = np.array([pan_rate if t < stop_at else 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        state = RobotState(
            stamp=t,
            seq=k,
            q=tuple(q),
            qd=tuple(qd),
            robot_mode=RobotMode.RUNNING,
            safety_mode=SafetyMode.NORMAL,
            period=PERIOD,
        )
        f = tuple((6.0 * normal).tolist())
        tool = CompensatedWrench(
            stamp=t,
            seq=k,
            sensor=Sensor.TOOL.value,
            wrench_sensor=(0.0, 0.0, -6.0, 0.0, 0.0, 0.0),
            wrench_world=(*f, 0.0, 0.0, 0.0),
            wrench_world_rate=(0.0,) * 6,
            in_contact=True,
            normal=tuple(normal.tolist()),
            saturated=False,
            state_stamp=t,
        )
        safety.update(state, t)
        command = safety.update(tool, t)
        assert command is not None
        speeds.append(float(np.linalg.norm(command.ydot_r[3:])))
        q = q + qd * PERIOD
    return speeds


def test_a_still_tip_turns_at_the_still_gain_a_sliding_one_at_k_angle(robot: RobotModel) -> None:
    """Still from the touch: 4/s · 5° = 0.35 rad/s throughout. Sliding at about 8 mm/s: past
    still_distance_m (1 mm, after some 0.13 s) the gain falls to 2/s, blended with a 0.2 s
    time constant, never by a step: no tick's speed changes by more than a tenth of the gap;
    within 1 % of 2/s · 5° after 1.5 s. Stopped again, back to 4/s once the last
    still_window_s holds under 1 mm of travel, blended the same way."""
    still = _turning_speeds(robot, 0.0, 0.5)
    assert min(still) == pytest.approx(4.0 * TILT, rel=1e-6)
    assert max(still) == pytest.approx(4.0 * TILT, rel=1e-6)
    sliding = _turning_speeds(robot, 0.02, 3.5, stop_at=1.5)
    assert sliding[0] == pytest.approx(4.0 * TILT, rel=1e-6)
    at_stop = int(1.5 / PERIOD) - 1
    assert sliding[at_stop] == pytest.approx(2.0 * TILT, rel=0.01)
    steps = np.abs(np.diff(sliding))
    assert steps.max() < 0.1 * 2.0 * TILT
    assert np.diff(sliding[:at_stop]).max() <= 1e-12  # falling while it slides
    assert sliding[-1] == pytest.approx(4.0 * TILT, rel=0.01)

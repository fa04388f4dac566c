"""The workspace's edges stop the tool's turning to the cone as they stop the push (issue 11).

Measured on the 0.1 m sphere (docs/choices.md): at the reach the edge weight stopped the
person's push, but the cone's turning ω_r went on and drove the elbow through q₃ = 0, the
contact point into the surface. Here the safety and controller services' logic in a closed
loop with a kinematic arm (q += q̇ dt), in contact with a normal 15° past the tool axis (the
part turning under the tool), no hand: from q₃ = 19° the turn closes the elbow's margin
(|sin q₃| − sin 15°). The margin must stay ≥ 0 — the barrier's promise — and without the edges
the same turn crosses it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from comanip.services.controller.core import ControllerConfig, ControllerLogic
from comanip.services.safety.core import SafetyConfig, SafetyLogic

from comanip.keys import Sensor
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import CompensatedWrench, RobotState
from comanip.model import RobotModel
from comanip.tool import ToolDescription

PERIOD = 1.0 / 125.0
ZERO6 = (0.0,) * 6
#: The sphere run's joints at 9.9 s, 0.1 s before the reach stopped it [deg].
Q0_DEG = (0.1, -34.7, 19.1, -21.4, -90.3, 0.3)
ELBOW_FLOOR = math.radians(15.0)


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


def _turn(robot: RobotModel, edge_limits: bool) -> np.ndarray:
    """q₃ over 1.5 s of the tool turning toward a normal 15° past its axis."""
    safety = SafetyLogic(SafetyConfig(edge_limits=edge_limits, follow_curvature=False), robot)
    # The force is held at f_d by construction (the arm is kinematic, the force does not
    # answer it): pressed at f_d from the touch, ẏ_fc is zero and the turn alone acts.
    config = ControllerConfig(clock="lockstep", lift_off_N=0.0, touch_fraction=1.0)
    controller = ControllerLogic(config, robot)
    q, qd = np.radians(Q0_DEG), np.zeros(6)
    z = robot.forward(q).T_world_S2[:3, 2]
    tilt = math.atan2(-z[0], -z[2]) + math.radians(15.0)  # the normal, in the x–z plane
    n = (math.sin(tilt), 0.0, math.cos(tilt))
    force = tuple(6.0 * c for c in n)
    q3 = []
    for k in range(int(1.5 / PERIOD)):
        t = k * PERIOD
        state = RobotState(
            stamp=t,
            seq=k,
            q=tuple(q),
            qd=tuple(qd),
            robot_mode=RobotMode.RUNNING,
            safety_mode=SafetyMode.NORMAL,
            period=PERIOD,
        )
        R = robot.forward(q).T_world_S2[:3, :3]
        tool = CompensatedWrench(
            stamp=t,
            seq=k,
            sensor=Sensor.TOOL.value,
            wrench_sensor=(*(R.T @ np.asarray(force)), 0.0, 0.0, 0.0),
            wrench_world=(*force, 0.0, 0.0, 0.0),
            wrench_world_rate=ZERO6,
            in_contact=True,
            normal=n,
            state_stamp=t,
        )
        handle = tool.model_copy(
            update={
                "sensor": Sensor.HANDLE.value,
                "wrench_sensor": ZERO6,
                "wrench_world": ZERO6,
                "in_contact": False,
                "normal": None,
            }
        )
        command = None
        for msg in (state, handle, tool):
            command = controller.update(msg, t) or command
            out = safety.update(msg, t)
            if out is not None:
                command = controller.update(out, t) or command
        assert command is not None
        qd = np.asarray(command.qd)
        q = q + qd * PERIOD
        q3.append(q[2])
    return np.array(q3)


def test_the_turn_stops_at_the_elbow_and_crosses_it_without_the_edges(
    robot: RobotModel,
) -> None:
    margin = np.abs(np.sin(_turn(robot, edge_limits=True))) - math.sin(ELBOW_FLOOR)
    assert margin.min() >= -1e-3  # discrete steps of a continuous barrier: a hair
    free = np.abs(np.sin(_turn(robot, edge_limits=False))) - math.sin(ELBOW_FLOOR)
    assert free.min() < -0.02, "the turn must close the elbow's margin for this test to mean it"

"""A kinematic stand-in for the robot and a frictionless rigid plane, for closed-loop tests of
the services' logic without MuJoCo or Zenoh.

The arm integrates the joint command exactly (q += q̇ dt). The tool tip rides on the spring along
the tool axis; when the unloaded tip would pass below the plane z = z_plane, the spring compresses
by δx so the tip stays on the plane, and the frictionless plane pushes along its normal +z with
N = k_s δx / cos θ (equilibrium of the tip along the slide, θ the tool's tilt from −z). The tool
sensor reads that contact wrench plus the tool's weight (Eq. 22), the handle sensor its weight.
"""

from __future__ import annotations

import numpy as np

from comanip.compensation import gravity_wrench
from comanip.keys import Sensor
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import RawWrench, RobotState
from comanip.model import RobotModel
from comanip.tool_params import ToolParams

N_PLANE = np.array([0.0, 0.0, 1.0])


class KinematicPlant:
    def __init__(
        self,
        robot: RobotModel,
        q0: np.ndarray,
        z_plane: float,
        tool_params: ToolParams,
        handle_params: ToolParams,
        period: float,
    ) -> None:
        self.robot = robot
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros(6)
        self.z_plane = z_plane
        self.tool_params = tool_params
        self.handle_params = handle_params
        self.period = period
        self.t = 0.0
        self.seq = 0
        self.contact_force = np.zeros(3)
        self.delta_x = 0.0
        self.z_tool = np.zeros(3)

    def step(self, qd: np.ndarray) -> None:
        self.qd = np.array(qd, dtype=float)
        self.q = self.q + self.qd * self.period
        self.t += self.period
        self.seq += 1

    def measure(self) -> tuple[RobotState, list[RawWrench]]:
        kin = self.robot.forward(self.q)
        T_S2 = kin.T_world_S2
        p_S2, z = T_S2[:3, 3], T_S2[:3, 2]
        self.z_tool = z
        tool = self.robot.tool
        wrench_contact_world = np.zeros(6)
        self.delta_x, self.contact_force = 0.0, np.zeros(3)
        if z[2] < -1e-6:
            reach = (self.z_plane - p_S2[2]) / z[2]  # distance along z to the plane
            delta_x = min(tool.L - reach, tool.spring_travel)
            if delta_x > 0.0:
                self.delta_x = delta_x
                force = tool.k_s * delta_x / float(-z[2]) * N_PLANE
                tip = p_S2 + (tool.L - delta_x) * z
                self.contact_force = force
                wrench_contact_world = np.concatenate([force, np.cross(tip - p_S2, force)])
        R_S2 = T_S2[:3, :3]
        contact_sensor = np.concatenate(
            [R_S2.T @ wrench_contact_world[:3], R_S2.T @ wrench_contact_world[3:]]
        )
        tool_raw = gravity_wrench(R_S2, self.tool_params) + self.tool_params.offset_wrench
        tool_raw = tool_raw + contact_sensor
        handle_raw = gravity_wrench(kin.T_world_S1[:3, :3], self.handle_params)
        handle_raw = handle_raw + self.handle_params.offset_wrench
        state = RobotState(
            stamp=self.t,
            seq=self.seq,
            q=tuple(self.q),
            qd=tuple(self.qd),
            robot_mode=RobotMode.RUNNING,
            safety_mode=SafetyMode.NORMAL,
            period=self.period,
        )
        raws = [
            RawWrench(
                stamp=self.t, seq=self.seq, sensor=Sensor.HANDLE.value, wrench=tuple(handle_raw)
            ),
            RawWrench(stamp=self.t, seq=self.seq, sensor=Sensor.TOOL.value, wrench=tuple(tool_raw)),
        ]
        return state, raws

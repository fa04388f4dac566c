"""The edge scenarios (comanip.services.lab.edge_scenarios) in a closed loop of the safety and
controller services' logic with a kinematic arm (q += q̇ dt) and a person pulling the handle
toward a target on the line, horizontally (400 N/m, 20 N·s/m, at most 60 N, at the grip, as the
sim's hand): no MuJoCo, no Zenoh. The issue's judgement, at 0.02 and 0.05 m/s into each edge."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pytest
from comanip.services.controller.core import ControllerConfig, ControllerLogic
from comanip.services.lab.edge_scenarios import EDGE_SPEEDS_M_S, EDGES, edge_scenario
from comanip.services.safety.core import SafetyConfig, SafetyLogic

from comanip.edges import shoulder_distance
from comanip.keys import Sensor
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import CompensatedWrench, RobotState
from comanip.model import RobotModel
from comanip.scenario import Scenario
from comanip.tool import ToolDescription
from comanip.ur5 import FRAME_C1, FRAME_S1

PERIOD = 1.0 / 125.0
HAND_K, HAND_D, HAND_MAX_N = 400.0, 20.0, 60.0
ZERO6 = (0.0,) * 6


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


class Run(NamedTuple):
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tip: np.ndarray
    force: np.ndarray  # |f| of the hand [N]
    weight: np.ndarray  # w_edge
    limits: list[str | None]


def _target(scenario: Scenario, start: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """The line's point and velocity at t (no ramp: the hand starts at full speed)."""
    op = scenario.operator
    s = min(max(t - op.start_s, 0.0) * op.speed, op.length)
    moving = op.start_s < t < op.start_s + op.length / op.speed
    u = np.asarray(op.direction)
    return start + s * u, (op.speed * u if moving else np.zeros(3))


def run(robot: RobotModel, scenario: Scenario, edge_limits: bool = True) -> Run:
    safety = SafetyLogic(SafetyConfig(edge_limits=edge_limits), robot)
    controller = ControllerLogic(ControllerConfig(clock="lockstep"), robot)
    q, qd = np.array(scenario.q0), np.zeros(6)
    release = scenario.operator.release_s
    assert release is not None
    grip_offset = np.asarray(scenario.operator.grip_offset)
    tip_before = start = robot.forward(q).T_world_C2[:3, 3]
    rows = []
    for k in range(int((release + 0.6) / PERIOD)):  # to 0.6 s after the hand lets go
        t = k * PERIOD
        kin = robot.forward(q)
        tip = kin.T_world_C2[:3, 3]
        tip_velocity = (tip - tip_before) / PERIOD
        tip_before = tip
        point, velocity = _target(scenario, start, t)
        f = HAND_K * (point - tip) + HAND_D * (velocity - tip_velocity)
        f[2] = 0.0  # the hand pulls horizontally
        if np.linalg.norm(f) > HAND_MAX_N:
            f *= HAND_MAX_N / np.linalg.norm(f)
        if t >= release:
            f = np.zeros(3)
        T_C1 = robot.frame_placement(q, FRAME_C1)
        grip = T_C1[:3, 3] + T_C1[:3, :3] @ grip_offset
        p_S1 = robot.frame_placement(q, FRAME_S1)[:3, 3]
        handle = (*f, *np.cross(grip - p_S1, f))
        state = RobotState(
            stamp=t,
            seq=k,
            q=tuple(q),
            qd=tuple(qd),
            robot_mode=RobotMode.RUNNING,
            safety_mode=SafetyMode.NORMAL,
            period=PERIOD,
        )
        wrenches = [
            CompensatedWrench(
                stamp=t,
                seq=k,
                sensor=sensor.value,
                wrench_sensor=ZERO6,
                wrench_world=wrench,
                wrench_world_rate=ZERO6,
                in_contact=False,
                state_stamp=t,
            )
            for sensor, wrench in ((Sensor.HANDLE, handle), (Sensor.TOOL, ZERO6))
        ]
        command = None
        for msg in [state, *wrenches]:
            command = controller.update(msg, t) or command
            out = safety.update(msg, t)
            if out is not None:
                command = controller.update(out, t) or command
                weight, limit = out.edge_weight, out.edge_limit
        assert command is not None
        qd = np.asarray(command.qd)
        rows.append((t, q.copy(), qd.copy(), tip.copy(), float(np.linalg.norm(f)), weight, limit))
        q = q + qd * PERIOD
    t_, q_, qd_, tip_, f_, w_, lim_ = zip(*rows, strict=True)
    return Run(*(np.array(x) for x in (t_, q_, qd_, tip_, f_, w_)), list(lim_))


def signs(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    rho = [shoulder_distance(robot, row).rho for row in q]
    return np.sign(np.column_stack([np.sin(q[:, 2]), np.sin(q[:, 4]), rho]))


def line_distance(scenario: Scenario, tip: np.ndarray) -> np.ndarray:
    op = scenario.operator
    u = np.asarray(op.direction)
    v = tip - tip[0]
    along = np.clip(v @ u, 0.0, op.length)
    return np.linalg.norm(v - np.outer(along, u), axis=1)


#: The limit each judged pull must be stopped by (the joint run: joint 1's lower limit).
EXPECTED_LIMIT = {
    "elbow": "elbow",
    "shoulder": "shoulder",
    "wrist": "wrist",
    "joint": "joint_1_min",
}


@pytest.mark.parametrize("speed", EDGE_SPEEDS_M_S)
@pytest.mark.parametrize("edge", list(EDGES))
def test_a_pull_into_an_edge_is_stopped_on_the_line(
    robot: RobotModel, edge: str, speed: float
) -> None:
    scenario = edge_scenario(edge, EDGES[edge], speed)
    r = run(robot, scenario)
    felt = np.flatnonzero(r.weight < 0.5)
    assert felt.size, "the edge must be felt"
    i_edge = int(felt[0])
    assert r.limits[i_edge] == EXPECTED_LIMIT[edge]
    # Stopped on the person's line: no motion across the push.
    assert np.max(line_distance(scenario, r.tip)) <= 0.005
    assert np.max(np.abs(r.tip[:, 2] - r.tip[0, 2])) <= 0.005
    assert np.all(signs(robot, r.q) == signs(robot, r.q[:1])), "a configuration flipped"
    assert np.max(np.abs(r.qd)) <= 1.0 + 1e-9
    # The person leans on a wall: the force rises well past where the edge was felt.
    assert np.max(r.force[i_edge:]) >= r.force[i_edge] + 5.0
    # The tool did stop short: the line goes on 5 cm or more past where it stands.
    op = scenario.operator
    stop = float((r.tip[-1] - r.tip[0]) @ np.asarray(op.direction))
    assert stop <= op.length - 0.05
    # At rest within 0.5 s of the hand letting go, and it stays there.
    assert op.release_s is not None
    after = r.t >= op.release_s + 0.5
    assert np.max(np.abs(r.qd[after])) <= 0.01


def test_without_the_limits_the_outward_pull_stretches_the_elbow_through(
    robot: RobotModel,
) -> None:
    """The contrast (the issue's run): Eq. 21's DLS alone lets q₃ pass through 0."""
    scenario = edge_scenario("elbow", EDGES["elbow"], 0.05)
    r = run(robot, scenario, edge_limits=False)
    assert np.all(r.weight == 1.0)
    flipped = np.any(signs(robot, r.q) != signs(robot, r.q[:1]))
    dived = np.max(np.abs(r.tip[:, 2] - r.tip[0, 2])) > 0.005
    assert flipped or dived
    assert math.isfinite(float(np.max(r.tip)))

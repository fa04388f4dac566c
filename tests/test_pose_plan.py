"""Calibration plans and the pose driver, without processes: the moves keep the speed and
acceleration limits, the checks refuse each unsafe pose for its reason, the cone of poses
determines the parameters, and the driver (on an exact integrator standing in for the arm)
keeps readings at rest apart from those while moving (each with the rotation of its own instant)
and never commands a refused plan."""

from __future__ import annotations

import math

import numpy as np
import pytest
from comanip.services.experiments.pose_driver import PoseDriver
from comanip.services.experiments.poses import EXPERIMENT_MOTION, fixed_plan

from comanip.compensation import gravity_wrench
from comanip.identification import identify
from comanip.keys import Sensor
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import RawWrench, RobotState
from comanip.model import RobotModel
from comanip.pose_plan import (
    MotionLimits,
    PoseTrajectory,
    WorkspaceLimits,
    calibration_poses,
    check_plan,
    move_duration,
)
from comanip.tool import ToolDescription
from comanip.tool_params import ToolParams
from comanip.ur5 import Q_HOME

PERIOD = 0.008


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


def sampled(trajectory: PoseTrajectory, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, trajectory.duration, dt)
    q = np.array([trajectory.reference(x).q for x in t])
    qd = np.array([trajectory.reference(x).qd for x in t])
    return q, qd


@pytest.mark.parametrize("limits", [MotionLimits(), EXPERIMENT_MOTION])
def test_moves_keep_the_speed_and_acceleration_limits(limits: MotionLimits) -> None:
    rng = np.random.default_rng(3)
    waypoints = Q_HOME + rng.uniform(-1.2, 1.2, size=(6, 6))
    trajectory = PoseTrajectory(Q_HOME, waypoints, limits)
    q, qd = sampled(trajectory)
    assert np.max(np.abs(qd)) <= limits.max_joint_speed * (1 + 1e-9)
    qdd = np.diff(qd, axis=0) / 1e-3
    assert np.max(np.abs(qdd)) <= limits.max_joint_accel * 1.001  # finite-difference error
    # qd is the derivative of q (central differences, 1 ms steps), and q is continuous.
    np.testing.assert_allclose((q[2:] - q[:-2]) / 2e-3, qd[1:-1], atol=1e-3)
    assert np.max(np.abs(np.diff(q, axis=0))) < limits.max_joint_speed * 1e-3 * 1.01


def test_move_duration_is_set_by_whichever_limit_binds() -> None:
    limits = MotionLimits(max_joint_speed=0.3, max_joint_accel=1.0, min_move_s=2.0)
    assert move_duration(np.full(6, 0.1), limits) == 2.0
    assert move_duration([1.0, 0, 0, 0, 0, 0], limits) == pytest.approx(math.pi / 0.6)
    fast = MotionLimits(max_joint_speed=1.0, max_joint_accel=0.1, min_move_s=0.1)
    assert move_duration([0.2, 0, 0, 0, 0, 0], fast) == pytest.approx(math.pi)


def test_dwell_index_only_in_the_settled_part_of_each_dwell() -> None:
    limits = MotionLimits()
    waypoints = calibration_poses(Q_HOME, 4, 30.0)
    trajectory = PoseTrajectory(Q_HOME, waypoints, limits)
    for k, (start, move) in enumerate(zip(trajectory.starts, trajectory.moves, strict=True)):
        assert trajectory.reference(start + 0.5 * move).dwell is None
        assert trajectory.reference(start + move + 0.5 * limits.settle_s).dwell is None
        settled = trajectory.reference(start + move + limits.settle_s + 0.01)
        assert settled.dwell == k
        np.testing.assert_array_equal(settled.q, waypoints[k])
        assert not np.any(settled.qd)
    end = trajectory.reference(trajectory.duration + 5.0)
    np.testing.assert_array_equal(end.q, waypoints[-1])


def test_the_cone_determines_every_parameter(robot: RobotModel) -> None:
    count, tilt = 5, 45.0
    poses = calibration_poses(Q_HOME, count, tilt)
    steps = np.abs(np.diff(poses, axis=0)).max(axis=1)
    assert np.all(steps <= 2 * math.radians(tilt) * math.sin(math.pi / count) + 1e-12)
    true = ToolParams(G=3.9, r=[0.002, -0.001, 0.07], f0=[0.8, -0.5, 1.2], tau0=[0.02, 0, 0.01])
    for frame in ("T_world_S1", "T_world_S2"):
        R = np.array([getattr(robot.forward(q), frame)[:3, :3] for q in [*poses, Q_HOME]])
        params, residuals = identify(R, gravity_wrench(R, true) + true.offset_wrench)
        assert abs(params.G - true.G) < 1e-9 * true.G
        np.testing.assert_allclose(params.r, true.r, atol=1e-9)
        assert residuals.condition_force < 4.0  # cot(22.5°) = 2.4 for an exact 45° cone


def test_the_default_plan_passes_the_checks(robot: RobotModel) -> None:
    poses = np.vstack([calibration_poses(Q_HOME, 8, 45.0), Q_HOME])
    assert check_plan(robot, Q_HOME, poses, WorkspaceLimits()) == []


def test_each_unsafe_pose_is_refused_for_its_reason(robot: RobotModel) -> None:
    limits = WorkspaceLimits()
    beyond = Q_HOME.copy()
    beyond[2] = 3.2
    reasons = [str(p) for p in check_plan(robot, Q_HOME, [beyond], limits)]
    assert "pose 1: joint 3 at +3.200 rad is outside its limits" in reasons[0]
    low = Q_HOME + np.array([0, 0.7, 0, 0, 0, 0])
    reasons = [str(p) for p in check_plan(robot, Q_HOME, [low], limits, ["down"])]
    assert any(r.startswith("down: below the floor z = 0.05 m") for r in reasons)
    assert any(r.startswith("move to down (") for r in reasons)  # found on the way, too
    home = [Q_HOME]
    tight = limits.model_copy(update={"box_max": (1.0, 1.0, 0.3)})
    assert "outside the allowed box" in str(check_plan(robot, Q_HOME, home, tight)[0])
    column = limits.model_copy(update={"base_column_radius": 0.6})
    assert "inside the column of radius 0.6 m" in str(check_plan(robot, Q_HOME, home, column)[0])
    links = limits.model_copy(update={"link_clearance": 0.4})
    assert "from the forearm, closer than" in " ".join(
        str(p) for p in check_plan(robot, Q_HOME, home, links)
    )
    far = Q_HOME + np.array([0, 0, 0, 0, 0, 1.3])
    (step,) = check_plan(robot, Q_HOME, [far], limits)
    assert step.where == "move to pose 1"
    assert "joint 6 would turn by 1.300 rad" in step.reason


def state(q: np.ndarray, qd: np.ndarray, t: float, seq: int, movable: bool = True) -> RobotState:
    return RobotState(
        stamp=t,
        seq=seq,
        q=tuple(q),
        qd=tuple(qd),
        robot_mode=RobotMode.RUNNING if movable else RobotMode.IDLE,
        safety_mode=SafetyMode.NORMAL,
        period=PERIOD,
    )


def raw(t: float, seq: int) -> RawWrench:
    return RawWrench(stamp=t, seq=seq, sensor=Sensor.TOOL, wrench=(1.0,) * 6, saturated=False)


#: A raw reading arrives this long after the state of its tick [s].
RAW_AFTER_S = 0.001


def drive(
    driver: PoseDriver, ticks: int, lag: int = 0, truth: dict[float, np.ndarray] | None = None
) -> list[np.ndarray]:
    """Run the driver on an exact integrator (q += q̇ dt); ``lag`` ticks of command delay.
    ``truth`` gets the arm's q at each raw reading's stamp."""
    q, commands = Q_HOME.copy(), [np.zeros(6)] * (lag + 1)
    for k in range(ticks):
        qd = commands[-1 - lag]
        if truth is not None and k:
            truth[(k - 1) * PERIOD + RAW_AFTER_S] = q + qd * RAW_AFTER_S
        q = q + qd * PERIOD
        command = driver.on_state(state(q, qd, k * PERIOD, k))
        if command is None:
            break
        commands.append(np.asarray(command.qd))
        driver.on_raw(raw(k * PERIOD + RAW_AFTER_S, k))
    return commands[lag + 1 :]


def test_the_driver_follows_the_plan_within_the_limits_and_keeps_readings_at_rest(
    robot: RobotModel,
) -> None:
    motion = MotionLimits()
    waypoints = np.vstack([calibration_poses(Q_HOME, 3, 20.0), Q_HOME])
    driver = PoseDriver(robot, fixed_plan(waypoints), motion, WorkspaceLimits())
    trajectory = PoseTrajectory(Q_HOME, waypoints, motion)
    commands = np.array(drive(driver, round(trajectory.duration / PERIOD) + 10, lag=1))
    assert driver.finished.is_set() and driver.aborted is None and not driver.problems
    assert np.max(np.abs(commands)) <= motion.max_joint_speed + 1e-12
    assert np.max(np.abs(np.diff(commands, axis=0))) <= motion.max_joint_accel * PERIOD + 1e-12
    np.testing.assert_array_equal(commands[-1], np.zeros(6))
    kept = driver.readings.sensors[Sensor.TOOL]
    assert sorted(set(kept.pose_index)) == [0, 1, 2, 3]
    window = (motion.dwell_s - motion.settle_s) / PERIOD  # one reading a tick
    assert all(abs(kept.pose_index.count(k) - window) <= 2 for k in range(4))
    assert driver.readings.sensors[Sensor.HANDLE].raw == []


def test_readings_while_moving_get_the_rotation_of_their_own_instant(robot: RobotModel) -> None:
    motion = MotionLimits()
    waypoints = calibration_poses(Q_HOME, 3, 20.0)
    driver = PoseDriver(robot, fixed_plan(waypoints), motion, WorkspaceLimits())
    trajectory = PoseTrajectory(Q_HOME, waypoints, motion)
    truth: dict[float, np.ndarray] = {}
    drive(driver, round(trajectory.duration / PERIOD) + 10, lag=1, truth=truth)
    kept = driver.readings.moving[Sensor.TOOL]
    assert kept.raw and not kept.rotations  # located only afterwards
    located = driver.readings.locate_moving(robot)
    assert driver.readings.moving[Sensor.TOOL] is located
    assert sorted(set(located.pose_index)) == [0, 1, 2]
    assert len(located.rotations) == len(located.raw) == len(located.stamps)
    # A move of ≥ 2 s is mostly moving: roughly a reading a tick of it.
    assert len(located.raw) > 0.8 * sum(trajectory.moves) / PERIOD
    assert not set(located.stamps) & set(driver.readings.tool.stamps)  # never both
    newest_differs = 0
    for stamp, R in zip(located.stamps, located.rotations, strict=True):
        exact = robot.forward(truth[stamp]).T_world_S2[:3, :3]
        np.testing.assert_allclose(R, exact, atol=1e-12)
        k = round((stamp - RAW_AFTER_S) / PERIOD)  # the newest state when it arrived
        newest = robot.forward(np.asarray(driver.readings.state_q[k])).T_world_S2[:3, :3]
        newest_differs += bool(np.max(np.abs(newest - exact)) > 1e-6)
    assert newest_differs > 0.5 * len(located.stamps)  # the newest state's would be wrong


def test_a_refused_plan_is_never_commanded(robot: RobotModel) -> None:
    low = Q_HOME + np.array([0, 0.7, 0, 0, 0, 0])
    driver = PoseDriver(robot, fixed_plan(np.array([low])), MotionLimits(), WorkspaceLimits())
    assert driver.on_state(state(Q_HOME, np.zeros(6), 0.0, 0)) is None
    assert driver.on_state(state(Q_HOME, np.zeros(6), PERIOD, 1)) is None
    assert driver.finished.is_set()
    assert driver.commands_sent == 0
    assert driver.problems[0].where == "pose 1"
    moving = PoseDriver(robot, fixed_plan(Q_HOME[None, :]), MotionLimits(), WorkspaceLimits())
    assert moving.on_state(state(Q_HOME, np.full(6, 0.05), 0.0, 0)) is None
    assert str(moving.problems[0]).startswith("start: the arm is moving (0.050 rad/s)")


def test_the_driver_stops_when_the_robot_stops_or_falls_behind(robot: RobotModel) -> None:
    plan = fixed_plan(calibration_poses(Q_HOME, 3, 20.0))
    stopped = PoseDriver(robot, plan, MotionLimits())
    stopped.on_state(state(Q_HOME, np.zeros(6), 0.0, 0))
    command = stopped.on_state(state(Q_HOME, np.zeros(6), PERIOD, 1, movable=False))
    assert command is not None and not any(command.qd)
    assert (
        stopped.aborted is not None and "does not accept motion (robot mode IDLE" in stopped.aborted
    )
    stuck = PoseDriver(robot, plan, MotionLimits())
    for k in range(400):  # the arm never moves: the reference runs away from it
        if stuck.on_state(state(Q_HOME, np.zeros(6), k * PERIOD, k)) is None:
            break
    assert stuck.aborted is not None and "off the plan" in stuck.aborted


def _drive_out_of_order(driver: PoseDriver, ticks: int, early: set[int]) -> None:
    """As :func:`drive` (lag 1), but the raw reading of tick k arrives before the state of tick
    k + 1 only for k not in ``early``; for k in ``early`` it arrives after it (the other
    Zenoh callback ran first)."""
    q, commands = Q_HOME.copy(), [np.zeros(6)] * 2
    held: list[RawWrench] = []
    for k in range(ticks):
        qd = commands[-2]
        q = q + qd * PERIOD
        command = driver.on_state(state(q, qd, k * PERIOD, k))
        for reading in held:
            driver.on_raw(reading)
        held = []
        if command is None:
            break
        commands.append(np.asarray(command.qd))
        reading = raw(k * PERIOD + RAW_AFTER_S, k)
        if k in early:
            held.append(reading)
        else:
            driver.on_raw(reading)


def test_by_stamp_the_readings_do_not_depend_on_which_callback_ran_first(
    robot: RobotModel,
) -> None:
    motion = MotionLimits()
    waypoints = np.vstack([calibration_poses(Q_HOME, 3, 20.0), Q_HOME])
    ticks = round(PoseTrajectory(Q_HOME, waypoints, motion).duration / PERIOD) + 10
    rng = np.random.default_rng(7)
    late = {int(k) for k in rng.choice(ticks, ticks // 3, replace=False)}
    results = []
    for early in (set(), late):
        driver = PoseDriver(robot, fixed_plan(waypoints), motion, WorkspaceLimits(), by_stamp=True)
        _drive_out_of_order(driver, ticks, early)
        results.append(driver.settle())
    in_order, shuffled = results
    for kind in ("sensors", "moving"):
        a, b = getattr(in_order, kind)[Sensor.TOOL], getattr(shuffled, kind)[Sensor.TOOL]
        assert a.stamps and a.stamps == b.stamps and a.pose_index == b.pose_index
        np.testing.assert_array_equal(np.array(a.raw), np.array(b.raw))
        np.testing.assert_array_equal(np.array(a.rotations), np.array(b.rotations))
    # By arrival, the late readings of a move's first ticks are taken as the next state's.
    by_arrival = PoseDriver(robot, fixed_plan(waypoints), motion, WorkspaceLimits())
    _drive_out_of_order(by_arrival, ticks, late)
    assert by_arrival.readings.tool.pose_index != in_order.tool.pose_index

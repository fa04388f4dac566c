"""Pose sequences through the stack: the arm visits orientations while both sensors are read.

Experiment 1 and ``comanip calibrate --sim`` drive the lockstep sim with a joint trajectory instead
of the controller: this process answers each robot state with the joint velocity that follows a
smooth move between waypoints, then dwells, so the readings of the dwell are static (no inertial
forces). The driver is :class:`~.pose_driver.PoseDriver` (also used, in realtime, by
``comanip calibrate --connect``); the readings come over Zenoh from the sim's raw keys, and the
rotation of each reading from the newest robot state. Sensor II's readings during the moves are
kept too (experiment 1's residuals while the posture changes), each with the rotation of its
own instant.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from comanip.codec import encode
from comanip.keys import Keys, Sensor
from comanip.messages import CompensatedWrench
from comanip.model import RobotModel
from comanip.pose_plan import MotionLimits, PoseTrajectory, WorkspaceLimits
from comanip.scenario import Scenario
from comanip.scenario_toml import save_scenario

from ..lab.json_files import write_json
from ..progress import ProgressCallback
from ..runtime import Launcher, client_config
from ..runtime.decoding import decoding
from ..sim.control import SimRun, SimStatus
from .pose_driver import PlanFactory, PlanRefusedError, PoseDriver, PoseReadings
from .pose_link import DriverLink
from .stacks import ExperimentError, free_endpoint, lockstep_stack

#: Experiment 1's motion: moves of at least 2 s at up to 1 rad/s and 2 rad/s² (design.md's
#: limits; a cosine step of Δq <= 1.2 rad fits in 2 s), dwells of 0.6 s whose second half is kept.
EXPERIMENT_MOTION = MotionLimits(
    max_joint_speed=1.0, max_joint_accel=2.0, min_move_s=2.0, dwell_s=0.6, settle_s=0.3
)


def orientation_poses(
    q_home: np.ndarray, count: int, phase: float, max_tilt_deg: float
) -> np.ndarray:
    """Joint waypoints (count, 6) on a closed Lissajous path of the wrist.

    Wrist 1 and wrist 2 tilt the tool up to ``max_tilt_deg`` from ``q_home`` at one and two
    cycles per sequence, wrist 3 turns it ±60° about its axis at three, so the gravity
    direction seen by sensor II sweeps a wide patch of its sphere (what identification needs),
    while consecutive waypoints stay within about one radian of each other (what one move of
    2 s can do at the acceleration limit). The arm joints stay at home: the flange
    does not travel. ``phase`` [rad] shifts the path (validation poses differ from calibration
    poses).
    """
    tilt, spin = math.radians(max_tilt_deg), math.radians(60.0)
    poses = np.repeat(np.asarray(q_home, dtype=float)[None, :], count, axis=0)
    for k in range(count):
        phi = 2.0 * math.pi * k / count + phase
        poses[k, 3] += tilt * math.sin(phi)
        poses[k, 4] += tilt * math.sin(2.0 * phi + 0.5)
        poses[k, 5] += spin * math.sin(3.0 * phi + 1.0)
    return poses


def fixed_plan(waypoints: np.ndarray) -> PlanFactory:
    """The plan of these waypoints whatever the start configuration."""
    fixed = np.asarray(waypoints, dtype=float)

    def plan(q_start: np.ndarray) -> np.ndarray:
        del q_start
        return fixed

    return plan


def run_poses(
    scenario: Scenario,
    waypoints: np.ndarray | PlanFactory,
    workdir: Path,
    params: Mapping[str, Any] | None,
    timeout_s: float = 300.0,
    *,
    motion: MotionLimits = EXPERIMENT_MOTION,
    workspace: WorkspaceLimits | None = None,
    with_sensor_io: bool = True,
    labels: list[str] | None = None,
    progress: ProgressCallback | None = None,
    stage: str = "poses",
) -> PoseReadings:
    """Drive the lockstep sim through ``waypoints``; keep both sensors' dwell readings, and
    sensor II's readings while moving (``readings.moving[Sensor.TOOL]``, located).

    Args:
        scenario: The sim's world (no surface, no hand, for calibration).
        waypoints: Joint waypoints [rad], (N, 6), or a function of the start configuration
            returning them.
        workdir: Settings, logs and the scenario file.
        params: The parameter file sensor_io loads (None: no compensation).
        timeout_s: Longest wall time [s].
        motion: Speeds and dwells of the plan.
        workspace: Checked before the first command (None: not checked).
        with_sensor_io: Run sensor_io too and keep its filtered output of the dwells
            (experiment 1); calibration needs only the raw readings.
        labels: A name per waypoint for the refusal messages.
        progress: Told how far along the plan the arm is (as ``stage``), a few times a second.

    Raises:
        PlanRefusedError: If ``workspace`` refuses the plan (nothing moved) or the run was aborted.
        ExperimentError: If the sim's run failed or timed out.
    """
    start = np.asarray(scenario.q0, dtype=float)
    plan = waypoints if callable(waypoints) else fixed_plan(waypoints)
    duration = PoseTrajectory(start, plan(start), motion).duration
    robot = RobotModel.from_urdf(scenario.tool)
    workdir.mkdir(parents=True, exist_ok=True)
    run = scenario.model_copy(update={"duration_s": duration, "misalignment_deg": 0.0})
    scenario_path = save_scenario(run, workdir / "scenario.toml")
    keys, endpoint = Keys(), free_endpoint()
    # Lockstep, the sim's sensor stamps on its states' clock: readings paired by stamp.
    driver = PoseDriver(robot, plan, motion, workspace, labels, by_stamp=True)
    finished = threading.Event()
    status: list[SimStatus] = []
    settings: dict[str, dict[str, Any]] = {
        "sim": {"autostart": False, "wait_for": [], "duration_s": duration},
    }
    if with_sensor_io:
        params_file = workdir / "sensor_params.json"
        write_json(params_file, params or {})
        settings["sim"]["wait_for"] = ["sensor_io"]
        settings["sensor_io"] = {
            "sensors": {
                "tool": scenario.tool.model_dump(mode="json"),
                "sensor_rate_hz": scenario.tool_sensor.rate_hz,
            },
            "params_file": str(params_file),
        }

    def on_wrench(wrench: CompensatedWrench) -> None:
        # Judged by the stamp of the state it was computed for, not by arrival order.
        if driver.dwell_at(wrench.state_stamp) is not None:
            driver.readings.filtered.append(np.asarray(wrench.wrench_sensor))

    def on_status(msg: SimStatus) -> None:
        status.append(msg)
        if msg.state in ("done", "failed"):
            finished.set()

    extra = [(keys.sim_status, decoding(SimStatus, on_status))]
    if with_sensor_io:
        extra.append((keys.ft_wrench(Sensor.TOOL), decoding(CompensatedWrench, on_wrench)))
    with lockstep_stack(
        settings.keys(), workdir, scenario, scenario_path, settings, endpoint
    ) as stack:
        conf = client_config(endpoint)
        with zenoh.open(conf) as session, DriverLink(session, keys, driver, extra):
            session.put(keys.sim_run, encode(SimRun(stamp=0.0, seq=0, duration_s=duration)))
            _wait(finished, driver, stack, timeout_s, lambda: report_plan(driver, progress, stage))
    if driver.problems or driver.aborted:
        raise PlanRefusedError(driver.problems, driver.aborted)
    if not status or status[-1].state != "done":
        raise ExperimentError(f"the sim's run failed: {status[-1].detail if status else '?'}")
    driver.settle()
    driver.readings.locate_moving(robot, Sensor.TOOL)
    return driver.readings


def _wait(
    finished: threading.Event,
    driver: PoseDriver,
    stack: Launcher,
    timeout_s: float,
    report: Callable[[], None],
) -> None:
    """Until the sim's run ends or the driver refuses or aborts (the sim would wait for it);
    ``report`` is called each time round, and once more when the run has ended (so the last
    progress line is the plan's end, not the last 0.2 s poll before it)."""
    deadline = time.monotonic() + timeout_s
    while not finished.wait(0.2):  # an event wait; 0.2 s to notice a refusal or a dead service
        report()
        if driver.problems or driver.aborted:
            return
        if stack.done.is_set():
            raise ExperimentError(f"a service stopped during the run: {stack.failure}")
        if time.monotonic() > deadline:
            raise ExperimentError(f"the run did not finish within {timeout_s} s")
    report()


def report_plan(driver: PoseDriver, progress: ProgressCallback | None, stage: str) -> None:
    """Tell ``progress`` how far the driver is along its plan."""
    done = driver.progress()
    if progress is not None and done is not None:
        progress(stage, done[0], done[1], "s of the pose plan")

"""``comanip calibrate``: move the arm through poses, read both sensors at rest, fit, write.

Two ways to reach a robot:

* ``sim`` (default): this process starts the router and the sim in lockstep (no other service)
  and drives it with :func:`~.poses.run_poses`, the driver of experiment 1;
* ``connect``: it joins a running stack whose robot state comes from ur_bridge or a realtime
  sim, and drives it with the same :class:`~.pose_driver.PoseDriver` in realtime, one answer to
  the newest state a period. Two publishers of joint velocity would fight: it refuses while the
  controller is armed (its status on ``fault/controller`` says so, or a live controller says
  nothing within ``liveliness_timeout_s``), and stops if the controller reports armed during
  the run. A controller that is not armed publishes nothing, and does not arm while these
  commands flow (``controller/arming.py``).

Either way the plan is checked (:func:`comanip.pose_plan.check_plan`) before the first command,
the fits are judged by :mod:`comanip.calibration`, and the parameter file is written only if both
sensors' fits are accepted (atomically; an existing file only with ``force``).
"""

from __future__ import annotations

import json
import os
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from comanip.calibration import (
    SensorFit,
    SensorNoise,
    check_fit,
    fit_full,
    fit_offsets,
)
from comanip.errors import NotIdentifiableError
from comanip.keys import Keys, Sensor
from comanip.model import RobotModel
from comanip.pose_plan import PoseTrajectory, calibration_poses
from comanip.scenario import Scenario
from comanip.scenario_operator import Operator
from comanip.scenario_surface import Surface
from comanip.tool import ToolDescription
from comanip.tool_params import ToolParams

from ..progress import ProgressCallback
from .calibration_config import CalibrationConfig, declared_noise
from .calibration_connect import collect_connected
from .pose_driver import PlanFactory, PoseDriver, PoseReadings
from .poses import run_poses

#: Fewest distinct poses with readings per sensor: three gravity directions (compensation.py).
MIN_POSES_WITH_READINGS = 3


@dataclass
class Calibration:
    """A finished, accepted calibration."""

    fits: dict[str, SensorFit]
    readings: PoseReadings
    wall_s: float
    mean_stamp: dict[str, float] = field(default_factory=dict)  # the readings' mean stamp [s]


def collect_sim(
    scenario: Scenario,
    plan: PlanFactory,
    config: CalibrationConfig,
    workdir: Path,
    timeout_s: float,
    labels: list[str] | None = None,
    progress: ProgressCallback | None = None,
) -> PoseReadings:
    """Readings of both sensors from the lockstep sim (router + sim started here)."""
    return run_poses(
        scenario,
        plan,
        workdir,
        None,
        timeout_s,
        motion=config.motion,
        workspace=config.workspace,
        with_sensor_io=False,
        labels=labels,
        progress=progress,
        stage="calibration",
    )


def fit_sensors(
    readings: PoseReadings,
    tool: ToolDescription,
    config: CalibrationConfig,
    noise: dict[Sensor, SensorNoise],
) -> dict[str, SensorFit]:
    """Both sensors' fits, each accepted by :func:`comanip.calibration.check_fit`.

    Raises:
        NotIdentifiableError: Too few poses with readings, or poses that do not determine the
            parameters.
        CalibrationRejectedError: Residuals far above the declared noise.
    """
    for sensor, kept in readings.sensors.items():
        poses = len(set(kept.pose_index))
        if poses < MIN_POSES_WITH_READINGS:
            raise NotIdentifiableError(
                f"{sensor.value} sensor: readings at rest from {poses} pose(s) only (need "
                f"{MIN_POSES_WITH_READINGS}); are its raw readings published on its raw key?"
            )
    tool_readings, handle_readings = readings.tool, readings.handle
    fits = {
        Sensor.TOOL.value: fit_full(
            Sensor.TOOL.value,
            np.array(tool_readings.rotations),
            np.array(tool_readings.raw),
            noise[Sensor.TOOL],
            config.fit,
            spring_compliance=1.0 / tool.k_s,
        )
    }
    rotations, raw = np.array(handle_readings.rotations), np.array(handle_readings.raw)
    if config.handle_method == "full":
        handle = fit_full(Sensor.HANDLE.value, rotations, raw, noise[Sensor.HANDLE], config.fit)
    else:
        load = ToolParams(
            G=tool.handle_weight_N, r=np.array(tool.handle_com), f0=np.zeros(3), tau0=np.zeros(3)
        )
        handle = fit_offsets(Sensor.HANDLE.value, rotations, raw, load, noise[Sensor.HANDLE])
    fits[Sensor.HANDLE.value] = handle
    for fit in fits.values():
        check_fit(fit, config.fit)
    return fits


def write_atomically(path: Path, document: dict[str, Any], force: bool) -> None:
    """Write JSON to ``path`` through a temporary file in its folder and a rename.

    Raises:
        FileExistsError: If ``path`` exists and not ``force`` (checked atomically: link).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    tmp = Path(tmp_name)
    umask = os.umask(0)
    os.umask(umask)
    os.fchmod(fd, 0o666 & ~umask)  # as open() would make it (mkstemp's 0600 hides it from
    # a sensor_io that runs as another user, e.g. in a container)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            json.dump(document, handle, indent=2)
            handle.write("\n")
            handle.flush()
            os.fsync(handle.fileno())
        if force:
            os.replace(tmp, path)
        else:
            os.link(tmp, path)  # fails if path exists: no overwrite, even in a race
    finally:
        tmp.unlink(missing_ok=True)


def report_document(calibration: Calibration, config: CalibrationConfig) -> dict[str, Any]:
    """What the run found, beside the parameter file (sensor_io does not read it)."""
    sensors: dict[str, Any] = {}
    for name, fit in calibration.fits.items():
        r = fit.residuals
        sensors[name] = {
            "method": fit.method,
            "params": fit.params.to_dict(),
            "readings": r.n_poses,
            "poses": len(set(calibration.readings.sensors[Sensor(name)].pose_index)),
            "mean_stamp_s": calibration.mean_stamp[name],
            "rms_force_N": r.rms_force.tolist(),
            "rms_torque_Nm": r.rms_torque.tolist(),
            "residual_over_sigma": fit.residual_ratios.tolist(),
            "declared_noise": fit.noise.model_dump(),
            "condition_force": r.condition_force,
            "condition_torque": r.condition_torque,
            "std_G_N": r.std_G,
            "std_r_m": r.std_r.tolist(),
            "std_f0_N": r.std_f0.tolist(),
            "std_tau0_Nm": r.std_tau0.tolist(),
        }
    return {
        "sensors": sensors,
        "thresholds": config.fit.model_dump(),
        "wall_time_s": calibration.wall_s,
    }


def calibrate(
    scenario: Scenario,
    plan: PlanFactory,
    config: CalibrationConfig,
    *,
    connect: str | None,
    keys: Keys,
    workdir: Path,
    timeout_s: float,
    labels: list[str] | None = None,
    stop: threading.Event | None = None,
    progress: ProgressCallback | None = None,
) -> Calibration:
    """Collect readings (sim or connected), fit both sensors and accept the fits.

    ``stop`` (connected only) aborts the run when set.

    Raises:
        PlanRefusedError, ControllerRunningError, ExperimentError, NotIdentifiableError,
        CalibrationRejectedError: Nothing is to be written; the message says why.
    """
    noise = declared_noise(scenario, config)
    started = time.monotonic()
    if connect is None:
        readings = collect_sim(scenario, plan, config, workdir, timeout_s, labels, progress)
    else:
        robot = RobotModel.from_urdf(scenario.tool)
        driver = PoseDriver(robot, plan, config.motion, config.workspace, labels)
        readings = collect_connected(connect, keys, driver, config, timeout_s, stop, progress)
    fits = fit_sensors(readings, scenario.tool, config, noise)
    mean_stamp = {s.value: float(np.mean(readings.sensors[s].stamps)) for s in Sensor}
    return Calibration(fits, readings, time.monotonic() - started, mean_stamp)


#: The pose plan of ``comanip calibrate`` and of every run's calibration: poses on a cone of
#: this tilt about the start, then back to the start.
DEFAULT_POSES = 8
DEFAULT_MAX_TILT_DEG = 45.0


def cone_plan(
    poses: int = DEFAULT_POSES,
    max_tilt_deg: float = DEFAULT_MAX_TILT_DEG,
    fixed: np.ndarray | None = None,
) -> tuple[PlanFactory, list[str]]:
    """The plan ``comanip calibrate`` moves through, and a label per waypoint: ``fixed`` or
    ``poses`` poses on a cone of ``max_tilt_deg`` about the start
    (:func:`comanip.pose_plan.calibration_poses`), then back to the start."""

    def plan(q_start: np.ndarray) -> np.ndarray:
        if fixed is not None:
            return np.vstack([fixed, q_start])
        return np.vstack([calibration_poses(q_start, poses, max_tilt_deg), q_start])

    count = len(fixed) if fixed is not None else poses
    return plan, [f"pose {k + 1}" for k in range(count)] + ["return to start"]


@dataclass(frozen=True)
class WorldCalibration:
    """The calibration a simulated run starts with, in its own world.

    Attributes:
        calibration: The accepted fits and readings.
        document: The parameter file's content (what sensor_io loads).
        clock_end_s: The world's clock when the calibration's motion ended [s]; the run that
            follows starts its sensors' drift there.
    """

    calibration: Calibration
    document: dict[str, Any]
    clock_end_s: float


def calibrate_in_world(
    scenario: Scenario,
    workdir: Path,
    config: CalibrationConfig | None = None,
    timeout_s: float = 300.0,
    progress: ProgressCallback | None = None,
) -> WorldCalibration:
    """Calibrate as a lab does before a run: the cone plan, in the scenario's world, away from
    the workpiece (no surface) and with the hand off the handle.

    Raises:
        NotIdentifiableError, CalibrationRejectedError: The fit was refused (nothing to run with).
        PlanRefusedError, ExperimentError: The motion was refused or the sim failed.
    """
    config = config or CalibrationConfig()
    free = scenario.model_copy(
        update={"surface": Surface(type="none"), "operator": Operator(path="none")}
    )
    plan, labels = cone_plan()
    calibration = calibrate(
        free,
        plan,
        config,
        connect=None,
        keys=Keys(),
        workdir=workdir,
        timeout_s=timeout_s,
        labels=labels,
        progress=progress,
    )
    start = np.asarray(scenario.q0, dtype=float)
    clock_end = PoseTrajectory(start, plan(start), config.motion).duration
    document = {name: fit.params.to_dict() for name, fit in calibration.fits.items()}
    return WorldCalibration(calibration, document, clock_end)

"""Runs a scenario through the whole distributed stack in lockstep and records every tick.

The same OS processes as ``comanip up`` (router, sim, sensor_io, safety, controller) are started
by the :class:`~comanip.services.runtime.Launcher`; this module derives each service's settings
from the scenario (the controller side gets only :class:`comanip.scenario.Task` and the tool
description; the surface stays the sim's secret), subscribes to every key with its own session,
starts the sim's run, waits for it to finish, and :mod:`.run_recorder` joins the messages of
each tick by stamp into a :class:`~comanip.services.lab.recording.Recording`.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypeVar

import numpy as np
import zenoh

from comanip.codec import encode
from comanip.keys import Keys, Sensor
from comanip.messages import Message
from comanip.scenario import Scenario
from comanip.scenario_toml import save_scenario
from comanip.tool import ToolDescription
from comanip.tool_params import ToolParams

from ..lab.json_files import write_json
from ..lab.recording import Recording
from ..progress import ProgressCallback
from ..recorder.mcap_writer import McapRecorder
from ..runtime import client_config
from ..runtime.faults import fault_file_for
from ..runtime.launch_types import Deployment
from ..runtime.mappings import deep_merge
from ..sim.control import SimRun
from .run_recorder import RunRecorder, subscribe
from .stacks import ExperimentError, free_endpoint, lockstep_stack, wait_for_run

#: Approach speed along the tool axis when the task asks for it [m/s] (experiment 2: the paper's
#: tool touches the surface 2.3 s after the start).
APPROACH_SPEED = 0.01

#: The run's recording of every key, beside signals.csv (docs/interfaces.md, "Recordings").
RUN_MCAP = "run.mcap"

#: Longest wall time a run may take before it is abandoned [s] (the issue's bar is 60 s).
RUN_TIMEOUT_S = 300.0

SERVICES = ("sim", "sensor_io", "safety", "controller")

if TYPE_CHECKING:
    from .calibration import WorldCalibration


M = TypeVar("M", bound=Message)


ParamsSource = Literal["identified", "file"]


@dataclass(frozen=True)
class RunResult:
    """One finished run.

    Attributes:
        params_source: ``identified``: calibrated in this world before the run; ``file``: the
            parameter file given to the run.
        calibration: The calibration's summary (fits' residuals, clock) when identified.
    """

    scenario: Scenario
    recording: Recording
    workdir: Path
    wall_s: float
    ticks: int
    params_source: ParamsSource = "identified"
    calibration: dict[str, Any] | None = None


def nominal_params(tool: ToolDescription) -> dict[str, Any]:
    """A parameter file from the nominal description alone: its loads, zero offsets.

    For the benches, which measure what a tick costs, not how well it controls: a run that is
    judged calibrates first (:func:`run_scenario`).
    """
    zero = np.zeros(3)
    loads = {
        Sensor.TOOL: ToolParams(tool.weight_N, np.array(tool.tool_com), zero, zero, 1.0 / tool.k_s),
        Sensor.HANDLE: ToolParams(tool.handle_weight_N, np.array(tool.handle_com), zero, zero),
    }
    return {sensor.value: params.to_dict() for sensor, params in loads.items()}


def service_settings(
    scenario: Scenario, params_file: Path, clock_start_s: float = 0.0
) -> dict[str, dict[str, Any]]:
    """Each service's own settings for this scenario (the common ones come from the launcher).

    The control services get the scenario's nominal tool description and its task only; the
    world (rig, arm, sensors' errors, surface, person) is the sim's alone.
    """
    tool = scenario.tool.model_dump(mode="json")
    task = scenario.task
    return {
        "sim": {
            "autostart": False,
            "duration_s": scenario.duration_s,
            "clock_start_s": clock_start_s,
        },
        "sensor_io": {
            "sensors": {"tool": tool, "sensor_rate_hz": scenario.tool_sensor.rate_hz},
            "params_file": str(params_file),
        },
        "safety": {
            "safety": {
                "tool": tool,
                "region": task.region.model_dump(mode="json"),
                "theta_r_deg": task.theta_r_deg,
                "edge_limits": task.edge_limits,
            }
        },
        "controller": {
            "control": {
                "tool": tool,
                "setpoint_N": task.force_setpoint,
                "approach_speed": APPROACH_SPEED if task.approach else 0.0,
            }
        },
    }


def run_scenario(
    scenario: Scenario,
    workdir: Path,
    *,
    settings_override: Mapping[str, Mapping[str, Any]] | None = None,
    timeout_s: float = RUN_TIMEOUT_S,
    params_file: Path | None = None,
    record_mcap: bool = True,
    progress: ProgressCallback | None = None,
    deployment: Deployment = "processes",
) -> RunResult:
    """Calibrate in the scenario's world (unless given a file), then run the scenario through
    the five processes in lockstep and record it.

    Args:
        scenario: The run (its ``duration_s`` sets the simulated time).
        workdir: Where settings, logs and the scenario file go.
        settings_override: Per-service settings merged over those derived from the scenario.
        timeout_s: Longest wall time [s] of the run (the calibration has its own).
        params_file: A lab's own calibration file for sensor_io; None: calibrate first, as
            ``comanip calibrate --sim`` does, and the world's clock runs on into the run.
        record_mcap: Record every key of the run to ``workdir/run.mcap`` (``RUN_MCAP``), from
            the runner's own session, off the Zenoh callback thread.
        deployment: The run's stack as processes or composed (the calibration's, of the sim
            alone, as processes).
        progress: Told how far the calibration (``"calibration"``, seconds of its plan) and
            the run (``"run"``, ticks) are, a few times a second, from this thread.

    Raises:
        ExperimentError: If the run fails or times out; the message says which service or why.
        NotIdentifiableError, CalibrationRejectedError: The calibration's fit was refused.
    """
    from .calibration import calibrate_in_world

    workdir.mkdir(parents=True, exist_ok=True)
    # A run is a new stack: faults latched by an earlier run in this folder are not its own.
    for name in SERVICES:
        fault_file_for(workdir.resolve(), name).unlink(missing_ok=True)
    scenario_path = save_scenario(scenario, workdir / "scenario.toml")
    clock_start = 0.0
    summary: dict[str, Any] | None = None
    source: ParamsSource = "file"
    if params_file is None:
        world_cal = calibrate_in_world(scenario, workdir / "calibration", progress=progress)
        params_file = workdir / "sensor_params.json"
        write_json(params_file, world_cal.document)
        clock_start, source = world_cal.clock_end_s, "identified"
        summary = calibration_summary(world_cal)
    settings = service_settings(scenario, params_file, clock_start)
    for name, override in (settings_override or {}).items():
        settings[name] = deep_merge(settings.get(name, {}), override)
    endpoint = free_endpoint()
    keys = Keys()
    rec = RunRecorder()
    started = time.monotonic()
    with lockstep_stack(
        SERVICES, workdir, scenario, scenario_path, settings, endpoint, deployment
    ) as stack:
        conf = client_config(endpoint)
        with zenoh.open(conf) as session, _mcap(workdir, keys, scenario, record_mcap) as mcap:
            if mcap is not None:
                mcap.subscribe(session, [f"{keys.prefix}/**"])
            subscribers = subscribe(session, keys, rec)
            run = SimRun(stamp=0.0, seq=0, duration_s=scenario.duration_s)
            session.put(keys.sim_run, encode(run))
            ticks = round(scenario.duration_s * scenario.robot_rate_hz)

            def report() -> None:
                if progress is not None:
                    progress("run", len(rec.states), ticks, "ticks")

            wait_for_run(rec.finished, stack, timeout_s, report)
            rec.await_answers()
            if mcap is not None:  # the sim's last state reaches the file on its own subscriber
                mcap.settle()
            for subscriber in subscribers:
                subscriber.undeclare()
    wall = time.monotonic() - started
    status = rec.status
    if status is None or status.state != "done":
        detail = status.detail if status else "no status"
        raise ExperimentError(f"the sim's run failed: {detail} (logs in {workdir})")
    return RunResult(scenario, rec.recording(), workdir, wall, status.ticks, source, summary)


def _mcap(
    workdir: Path, keys: Keys, scenario: Scenario, enabled: bool
) -> contextlib.AbstractContextManager[McapRecorder | None]:
    """The run's MCAP recorder (``workdir/run.mcap``), or nothing when not ``enabled``."""
    if not enabled:
        return contextlib.nullcontext()
    metadata = {"robot": keys.robot, "scenario": scenario.name, "mode": "lockstep"}
    return McapRecorder(workdir / RUN_MCAP, metadata)


def calibration_summary(world_cal: WorldCalibration) -> dict[str, Any]:
    """What metrics.json records of a run's calibration: per sensor the identified load and
    the fit's residual RMS, and the world's clock when it ended."""
    sensors = {}
    for name, fit in world_cal.calibration.fits.items():
        sensors[name] = {
            "method": fit.method,
            "G_N": fit.params.G,
            "r_m": fit.params.r.tolist(),
            "rms_force_N": fit.residuals.rms_force.tolist(),
            "rms_torque_Nm": fit.residuals.rms_torque.tolist(),
        }
    return {"sensors": sensors, "clock_end_s": world_cal.clock_end_s}


def recorded_stamps_are_complete(result: RunResult) -> bool:
    """True if every tick has its command (the lockstep answered every state)."""
    qd_cmd = result.recording.column("qd_cmd")
    return bool(np.all(np.isfinite(qd_cmd[:-1])))

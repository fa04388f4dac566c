"""The paper's four experiments (§6) run through the distributed stack, with their reports.

Each ``run_<name>(scenarios, out)`` runs its scenario(s) in lockstep through the same OS
processes as ``comanip up``, writes ``out/metrics.json``, the recorded signals
(``signals.csv``, one folder per run) and the figures in the manner of Fig. 6–10, and returns
the metrics.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from comanip.compensation import compensate
from comanip.errors import ParameterError
from comanip.identification import Identification, identify
from comanip.keys import Sensor
from comanip.regions import Annulus
from comanip.scenario import Scenario, true_tool, world_deviation
from comanip.scenario_operator import Operator
from comanip.tool_params import ToolParams

from ..lab import plots
from ..lab.edge_metrics import edge_metrics
from ..lab.json_files import write_json, write_metrics
from ..lab.metrics import (
    CirclePath,
    LinePath,
    PlanarPath,
    compensation_metrics,
    contact_metrics,
    guiding_metrics,
    guiding_window,
    multi_metrics,
)
from ..lab.recording import Recording
from ..progress import ProgressCallback
from ..runtime.launch_types import Deployment
from ..safety.core import build_region
from ..sensor_io.core import load_params
from ..sim.sensors import true_tool_params
from .poses import orientation_poses, run_poses
from .runner import RunResult, run_scenario
from .stacks import ExperimentError

#: Calibration and validation poses of experiment 1, and their largest wrist tilt [deg].
CALIBRATION_POSES = 20
VALIDATION_POSES = 10
MAX_TILT_DEG = 45.0


@dataclass(frozen=True)
class RunOptions:
    """How an experiment runs its stacks.

    Attributes:
        params_file: A lab's calibration file; None: calibrate in the world first
            (compensation: identify).
        progress: Told how far each stage is.
        deployment: The run's stack as processes or composed.
    """

    params_file: Path | None = None
    progress: ProgressCallback | None = None
    deployment: Deployment = "processes"


def _timed(results: dict[str, Any], wall_start: float) -> dict[str, Any]:
    results["wall_time_s"] = time.monotonic() - wall_start
    return results


def run_compensation(
    scenarios: Sequence[Scenario], out: Path, options: RunOptions
) -> dict[str, Any]:
    """Experiment 1: identify sensor II's tool and offsets, then compensate new poses.

    The identification poses and the validation poses differ; the residuals are those of the
    validation readings, each raw sample compensated with the identified parameters (Eq. 27),
    the computation sensor_io performs before its low-pass filter: at rest on the poses, and
    apart while the arm moves between them (the paper's Fig. 6 is taken as the posture
    changes; the tool's inertial forces are in those readings, as on the real arm). With
    ``params_file`` (what ``comanip calibrate`` wrote) there is no identification run: the
    file's tool parameters are validated instead.
    """
    start = time.monotonic()
    scenario = scenarios[0]
    params_file, progress = options.params_file, options.progress
    q0 = np.asarray(scenario.q0, dtype=float)
    identified: Identification | None = None
    if params_file is None:
        calibration = run_poses(
            scenario,
            orientation_poses(q0, CALIBRATION_POSES, 0.0, MAX_TILT_DEG),
            out / "calibration",
            params=None,
            progress=progress,
            stage="identification",
        )
        # The tool rides on its spring (k_s from the tool description): its sag is modelled.
        identified = identify(
            np.array(calibration.rotations),
            np.array(calibration.raw),
            spring_compliance=1.0 / scenario.tool.k_s,
            estimate_mount=True,  # as comanip calibrate does (FitThresholds.estimate_mount)
            # The sensor's gains and cross-talk on its own load (docs/choices.md): a torque
            # gain error of 1 % leaves 2.6 mN·m no (G, r) explains.
            estimate_coupling=True,
        )
        tool_params = identified.params
    else:
        tool_params = load_params(json.loads(params_file.read_text(encoding="utf-8")))[Sensor.TOOL]
    params: dict[str, Any] = {"tool": tool_params.to_dict()}
    validation = run_poses(
        scenario,
        orientation_poses(q0, VALIDATION_POSES, math.pi / VALIDATION_POSES, MAX_TILT_DEG),
        out / "validation",
        params=params,
        progress=progress,
        stage="validation",
    )
    R = np.array(validation.rotations)
    raw = np.array(validation.raw)
    comp = compensate(raw, R, tool_params)
    moving = validation.moving[Sensor.TOOL]
    R_moving = np.array(moving.rotations).reshape(-1, 3, 3)
    raw_moving = np.array(moving.raw).reshape(-1, 6)
    comp_moving = compensate(raw_moving, R_moving, tool_params) if moving.raw else raw_moving
    true: ToolParams = true_tool_params(
        true_tool(scenario.tool, scenario.rig), scenario.tool_sensor, 0.0
    )
    metrics: dict[str, Any] = dict(
        compensation_metrics(
            comp,
            np.zeros_like(comp),
            scenario.tool_sensor.noise_force,
            scenario.tool_sensor.noise_torque,
            tool_params,
            true,
            moving_comp=comp_moving,
        )
    )
    metrics["params_file"] = None if params_file is None else str(params_file)
    metrics["params_source"] = "identified" if params_file is None else "file"
    metrics["world_vs_nominal"] = world_deviation(scenario)
    metrics["validation_samples"] = len(validation.raw)
    if identified is not None:
        metrics["calibration_samples"] = len(calibration.raw)
        metrics["fit_rms_force_N"] = identified.residuals.rms_force.tolist()
        metrics["fit_rms_torque_Nm"] = identified.residuals.rms_torque.tolist()
    if validation.filtered:
        filtered = np.array(validation.filtered)
        metrics["sensor_io_filtered_rms_force_N"] = np.sqrt(
            np.mean(filtered[:, :3] ** 2, 0)
        ).tolist()
    rec = _compensation_recording(validation.stamps, R, raw, comp)
    rec.save(out / "validation")
    rec_moving = _compensation_recording(moving.stamps, R_moving, raw_moving, comp_moving)
    rec_moving.save(out / "validation_moving")
    write_json(out / "tool_params.json", {"identified": params["tool"], "true": true.to_dict()})
    plots.plot_compensation(rec, out / "fig6_compensation.png")
    if len(rec_moving):
        plots.plot_compensation(rec_moving, out / "fig6_compensation_moving.png")
    return _timed(metrics, start)


def _compensation_recording(
    stamps: Sequence[float], R: np.ndarray, raw: np.ndarray, comp: np.ndarray
) -> Recording:
    rec = Recording()
    for k in range(len(raw)):
        rec.append(
            t=stamps[k],
            R_world_tool_sensor=R[k].reshape(9),
            raw_tool=raw[k],
            comp_tool=comp[k],
            true_contact=np.zeros(6),
        )
    return rec


def run_contact(scenarios: Sequence[Scenario], out: Path, options: RunOptions) -> dict[str, Any]:
    """Experiment 2: the tool finds an unknown surface, presses f_d and turns to its normal."""
    start = time.monotonic()
    scenario = scenarios[0]
    result = _run(scenario, out / "run", options)
    metrics: dict[str, Any] = dict(contact_metrics(result.recording, scenario.task.force_setpoint))
    metrics.update(provenance(result))
    plots.plot_contact(result.recording, scenario.task.force_setpoint, out / "fig7_contact.png")
    metrics["ticks"] = result.ticks
    return _timed(metrics, start)


def operator_path(operator: Operator, tip_start: npt.ArrayLike) -> PlanarPath:
    """The ideal path of the hand's target, for the deviation metric.

    Args:
        operator: The scenario's person.
        tip_start: The true tool tip at sim time 0 (the recording's first ``p_contact``),
            where a path anchored at the start, or without a centre, begins.
    """
    tip = np.asarray(tip_start, dtype=float)
    if operator.centre is None:
        centre = tip
    elif operator.anchor == "start":
        centre = tip + np.asarray(operator.centre)
    else:
        centre = np.asarray(operator.centre)
    if operator.path == "circle":
        if operator.centre is None:
            raise ExperimentError("guiding: a circle needs a centre (its lead-in is not a path)")
        return CirclePath(centre, operator.radius)
    if operator.path == "line":
        return LinePath(centre, np.asarray(operator.direction), operator.length)
    raise ExperimentError(f"guiding: a {operator.path!r} path has no ideal curve to compare")


def run_guiding(scenarios: Sequence[Scenario], out: Path, options: RunOptions) -> dict[str, Any]:
    """Experiment 3: the person drags the tool along a circle and a line in free space.

    Any other line runs too (the workspace-edge scenarios of
    :mod:`comanip.services.lab.edge_scenarios`); every run also gets the edge figures of
    :func:`~comanip.services.lab.edge_metrics.edge_metrics` under ``edge``.
    """
    start = time.monotonic()
    metrics: dict[str, Any] = {}
    recordings: dict[str, tuple[Recording, PlanarPath]] = {}
    for scenario in scenarios:
        operator_path(scenario.operator, np.zeros(3))  # fails before the run if it has no curve
        # One run per path keeps experiment 3's keys; more runs of a path go by their name.
        key = scenario.operator.path if scenario.operator.path not in metrics else scenario.name
        result = _run(scenario, out / key, options, key)
        path = operator_path(scenario.operator, result.recording.column("p_contact")[0])
        edge = edge_metrics(result.recording, path)
        window = None
        if edge["edge_felt"]:  # judged until the edge: then the tool stops, the hand goes on
            window = (guiding_window(result.recording, path)[0], edge["edge_time_s"])
        metrics[key] = dict(guiding_metrics(result.recording, path, window_s=window))
        metrics[key]["edge"] = dict(edge)
        metrics[key]["scenario"] = scenario.name
        metrics[key].update(provenance(result))
        metrics["params_source"] = result.params_source
        metrics["world_vs_nominal"] = world_deviation(scenario)
        recordings[key] = (result.recording, path)
    if {"circle", "line"} <= recordings.keys():
        plots.plot_guiding(*recordings["circle"], *recordings["line"], out / "fig8_guiding.png")
    return _timed(metrics, start)


def run_multi(scenarios: Sequence[Scenario], out: Path, options: RunOptions) -> dict[str, Any]:
    """Experiment 4: person, unknown inclined plane and annular safe region together."""
    start = time.monotonic()
    scenario = scenarios[0]
    region = build_region(scenario.task.region)
    if region is None:
        raise ExperimentError("multi: the scenario needs a safe region")
    result = _run(scenario, out / "run", options)
    metrics: dict[str, Any] = dict(
        multi_metrics(
            result.recording,
            region,
            scenario.task.force_setpoint,
            guided_from_s=scenario.operator.start_s,
        )
    )
    metrics.update(provenance(result))
    if isinstance(region, Annulus):
        plots.plot_multi_trajectory(result.recording, region, out / "fig9_trajectory.png")
        plots.plot_multi_forces(
            result.recording, region, scenario.task.force_setpoint, out / "fig10_forces.png"
        )
    metrics["ticks"] = result.ticks
    return _timed(metrics, start)


def _run(scenario: Scenario, workdir: Path, options: RunOptions, name: str = "") -> RunResult:
    progress = options.progress
    named = progress
    if progress is not None and name:

        def named(stage: str, done: float, total: float, unit: str) -> None:
            progress(f"{name} {stage}", done, total, unit)

    result = run_scenario(
        scenario,
        workdir,
        params_file=options.params_file,
        progress=named,
        deployment=options.deployment,
    )
    result.recording.save(workdir)
    return result


def provenance(result: RunResult) -> dict[str, Any]:
    """Where a run's sensor parameters came from and how far its world is from the nominal
    description (metrics.json's ``params_source``, ``calibration``, ``world_vs_nominal``)."""
    return {
        "params_source": result.params_source,
        "calibration": result.calibration,
        "world_vs_nominal": world_deviation(result.scenario),
    }


EXPERIMENTS: dict[str, Callable[..., dict[str, Any]]] = {
    "compensation": run_compensation,
    "contact": run_contact,
    "guiding": run_guiding,
    "multi": run_multi,
}


def run_experiment(
    name: str,
    scenarios: Sequence[Scenario],
    out: Path,
    params_file: Path | None = None,
    progress: ProgressCallback | None = None,
    deployment: Deployment = "processes",
) -> dict[str, Any]:
    """Run one experiment, write ``out/metrics.json`` and return the metrics.

    ``params_file``: a lab's calibration file. Compensation validates it instead of
    identifying; the others run with it instead of calibrating in the world first.
    ``progress``: told how far each stage is (:data:`~comanip.services.progress.ProgressCallback`).
    ``deployment``: the run's stack as processes or composed (the calibration before it, a
    stack of the sim and maybe sensor_io, always as processes); metrics.json says which.
    """
    if name not in EXPERIMENTS:
        raise ParameterError(f"unknown experiment {name!r}; known: {', '.join(EXPERIMENTS)}")
    if params_file is not None and not params_file.is_file():
        raise ParameterError(f"--params {params_file}: no such file")
    out.mkdir(parents=True, exist_ok=True)
    options = RunOptions(params_file, progress, deployment)
    metrics = EXPERIMENTS[name](scenarios, out, options)
    metrics["deployment"] = deployment
    write_metrics(out, metrics)
    return metrics

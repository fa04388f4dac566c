"""The bench's in-process half: the loop with no transport, and one controller update.

:func:`monolithic_loop` runs the sim (:class:`~comanip.services.sim.core.SimCore`) and the three
services' logic in one process, one tick after another, in the order the distributed stack
runs them, with every message passed through the codec: encoded once by its producer and
decoded once by each service that subscribes to it (the state three times: sensor_io, safety,
controller). It times, per tick, the sim's step and the pipeline (codec + sensor_io + safety +
controller), and keeps the controller's inputs of every tick.

:func:`controller_update_times` then replays those inputs through a fresh
:class:`~comanip.services.controller.core.ControllerLogic`, each tick once and in order, and
times the controller's whole tick: the update() calls for its four inputs, the last of which
computes Eq. 34 + DLS and builds the command.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from comanip.codec import decode, encode
from comanip.messages import (
    CompensatedWrench,
    JointVelocityCommand,
    Message,
    RawWrench,
    RobotState,
    SafetyCommand,
)
from comanip.scenario import Scenario

from ..controller.core import ControllerConfig, ControllerLogic
from ..lab.scenario_io import default_scenario
from ..safety.core import SafetyConfig, SafetyLogic
from ..sensor_io.config import SensorIOConfig
from ..sensor_io.core import SensorIOLogic, load_params
from ..sim.core import SimCore
from .runner import nominal_params, service_settings

M = TypeVar("M", bound=Message)

#: Ticks of the in-process loop left out of the statistics (Python's specialising interpreter
#: and numpy's caches settle within them).
WARMUP_TICKS = 50


def bench_scenario(rate_hz: float, duration_s: float) -> Scenario:
    """The paper's experiment 4 (person + inclined plane + annulus) at ``rate_hz``.

    Both F/T sensors sample at the robot rate, so every tick has one raw sample per sensor:
    a 1 kHz loop is benched with 1 kHz sensing (a Net F/T streams up to 7 kHz).
    """
    base = default_scenario("multi")
    sensors = {"rate_hz": rate_hz}
    return Scenario.model_validate(
        {
            **base.model_dump(),
            "name": f"bench_{rate_hz:g}hz",
            "robot_rate_hz": rate_hz,
            "duration_s": duration_s,
            "handle_sensor": {**base.handle_sensor.model_dump(), **sensors},
            "tool_sensor": {**base.tool_sensor.model_dump(), **sensors},
        }
    )


def _relay(msg: M, model: type[M], receivers: int) -> list[M]:
    """``msg`` encoded once and decoded by each of ``receivers`` subscribers."""
    payload = encode(msg)
    return [decode(payload, model) for _ in range(receivers)]


@dataclass(frozen=True)
class ControllerTick:
    """The controller's inputs of one tick, in the order it received them."""

    messages: tuple[RobotState | CompensatedWrench | SafetyCommand, ...]


@dataclass(frozen=True)
class LoopTimes:
    """Per-tick wall times of :func:`monolithic_loop`, [s]."""

    pipeline: list[float]  # codec + sensor_io + safety + controller
    sim_step: list[float]  # the sim's step_tick
    ticks: list[ControllerTick]  # what the controller received, for the replay


class _Services:
    """sensor_io, safety and controller logic built as the stack builds them, sensor_io
    loading ``params`` (a parameter file's content; the nominal one when None)."""

    def __init__(
        self,
        scenario: Scenario,
        params: Mapping[str, Any] | None = None,
        clock_start_s: float = 0.0,
    ) -> None:
        settings = service_settings(scenario, Path("sensor_params.json"), clock_start_s)
        loaded = load_params(nominal_params(scenario.tool) if params is None else params)
        sensors = SensorIOConfig.model_validate({**settings["sensor_io"]["sensors"]})
        self.sensor_io = SensorIOLogic(sensors.model_copy(update={"clock": "lockstep"}), loaded)
        self.safety = SafetyLogic(SafetyConfig.model_validate(settings["safety"]["safety"]))
        control = ControllerConfig.model_validate(settings["controller"]["control"])
        self.controller_config = control.model_copy(update={"clock": "lockstep"})
        self.controller = ControllerLogic(self.controller_config)


def _pipeline_tick(
    services: _Services, raws: Sequence[RawWrench], state: RobotState, now: float
) -> tuple[JointVelocityCommand, ControllerTick]:
    """One tick of the three services with the codec between them; the command, decoded."""
    sensor_io, safety, controller = services.sensor_io, services.safety, services.controller
    received: list[RobotState | CompensatedWrench | SafetyCommand] = []
    command: JointVelocityCommand | None = None
    for raw in raws:
        for copy in _relay(raw, RawWrench, 1):
            sensor_io.update(copy, now)
    io_state, safety_state, controller_state = _relay(state, RobotState, 3)
    wrenches = sensor_io.update(io_state, now)
    safety.update(safety_state, now)
    received.append(controller_state)
    command = controller.update(controller_state, now) or command
    for wrench in wrenches:
        for_safety, for_controller = _relay(wrench, CompensatedWrench, 2)
        out = safety.update(for_safety, now)
        received.append(for_controller)
        command = controller.update(for_controller, now) or command
        if out is not None:
            (safety_copy,) = _relay(out, SafetyCommand, 1)
            received.append(safety_copy)
            command = controller.update(safety_copy, now) or command
    if command is None:
        raise RuntimeError(f"the controller did not answer tick {state.seq} in lockstep")
    (sent,) = _relay(command, JointVelocityCommand, 1)
    return sent, ControllerTick(tuple(received))


def monolithic_loop(
    scenario: Scenario,
    ticks: int,
    params: Mapping[str, Any] | None = None,
    clock_start_s: float = 0.0,
) -> tuple[LoopTimes, ControllerConfig]:
    """Run ``ticks`` ticks of sim + pipeline in one process and time each part.

    Args:
        scenario: The world and the run.
        ticks: How many.
        params: sensor_io's parameter file's content (the bench's calibration); None: the
            nominal description's, which leaves the compensation off by the world's
            tolerances (the loop then reads contact in free space).
        clock_start_s: The world's clock at sim time 0 (where the calibration ended).

    Returns:
        The times (warm-up ticks included) and the controller's configuration.
    """
    sim = SimCore(scenario, clock_start_s=clock_start_s)
    services = _Services(scenario, params, clock_start_s)
    out = sim.initial_output()
    pipeline: list[float] = []
    sim_step: list[float] = []
    recorded: list[ControllerTick] = []
    clock = time.perf_counter
    for _ in range(ticks):
        t0 = clock()
        command, tick = _pipeline_tick(services, out.raw, out.state, t0)
        t1 = clock()
        out = sim.step_tick(np.asarray(command.qd))
        t2 = clock()
        pipeline.append(t1 - t0)
        sim_step.append(t2 - t1)
        recorded.append(tick)
    return LoopTimes(pipeline, sim_step, recorded), services.controller_config


def controller_update_times(
    ticks: Sequence[ControllerTick], config: ControllerConfig
) -> list[float]:
    """Replay each tick's inputs once, in order, through a fresh controller; wall time per tick.

    Raises:
        RuntimeError: If a tick goes unanswered (the replay must reproduce the loop).
    """
    controller = ControllerLogic(config)
    clock = time.perf_counter
    times: list[float] = []
    for tick in ticks:
        answered = False
        t0 = clock()
        for msg in tick.messages:
            answered = controller.update(msg, t0) is not None or answered
        times.append(clock() - t0)
        if not answered:
            raise RuntimeError("the replayed controller left a tick unanswered")
    return times


def percentiles_us(seconds: Sequence[float], skip: int = WARMUP_TICKS) -> dict[str, float]:
    """{p50, p99} of ``seconds`` after the first ``skip``, in [µs]."""
    values = np.asarray(seconds[skip:] if len(seconds) > skip else seconds) * 1e6
    return {"p50": float(np.percentile(values, 50)), "p99": float(np.percentile(values, 99))}

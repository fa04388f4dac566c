"""The controller's arming gate: it arms once every input has arrived and the command key has
been quiet; until then the controller answers nothing, so another publisher may drive the arm.

The invariant checked over random event sequences (fixed seed): the gate is never armed while
an input has not arrived yet, nor within ``quiet_s`` of another publisher's command; once armed
it stays armed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from comanip.services.controller.__main__ import unarmed_reason
from comanip.services.controller.arming import INPUTS, ArmingEvent, ArmingGate
from comanip.services.controller.core import ControllerConfig, ControllerError, ControllerLogic
from comanip.services.safety.core import SafetyConfig, SafetyLogic
from comanip.services.sensor_io.config import SensorIOConfig
from comanip.services.sensor_io.core import SensorIOLogic
from kinematic_plant import KinematicPlant

from comanip.keys import Sensor
from comanip.messages import FaultStatus, JointVelocityCommand, Message
from comanip.model import RobotModel
from comanip.scenario import Region as RegionSpec
from comanip.tool import ToolDescription
from comanip.tool_params import ToolParams
from comanip.ur5 import Q_HOME

PERIOD = 0.008
QUIET = 0.5


def feed(gate: ArmingGate, events: list[ArmingEvent], now: float) -> bool:
    return [gate.update(event, now) for event in events][-1].armed


def test_arms_when_the_last_missing_input_arrives_and_says_what_it_waits_for() -> None:
    gate = ArmingGate(QUIET, quiet_from_start=False)  # lockstep: no quiet time from the start
    assert gate.decision.reason == (
        "waiting for the first tool wrench, handle wrench, safety command"
    )
    assert not feed(gate, ["state", "tool", "handle"], 0.0)
    assert gate.decision.reason == "waiting for the first safety command"
    decision = gate.update("safety", 0.0)
    assert decision.armed and decision.just_armed and decision.reason == ""
    assert gate.update("state", 0.01) == (True, "", False)  # just_armed only once


def test_in_realtime_it_listens_for_quiet_s_after_its_start_before_arming() -> None:
    gate = ArmingGate(QUIET, quiet_from_start=True)
    t = 0.0
    while t < QUIET - 1e-9:
        assert not feed(gate, ["state", *INPUTS], t)
        t += PERIOD
    assert (
        gate.decision.reason == f"listening for another publisher of joint velocity for {QUIET:g} s"
    )
    assert feed(gate, ["state", *INPUTS], t)


def test_another_publishers_commands_keep_it_unarmed_until_they_stop_for_quiet_s() -> None:
    """comanip calibrate drives the arm while sensor_io, just armed, already publishes: the
    controller waits until the calibration's commands have stopped for quiet_s."""
    gate = ArmingGate(QUIET, quiet_from_start=True)
    commanded = 250  # ticks of 8 ms: 2 s of calibration commands
    for k in range(commanded):
        gate.update("command", k * PERIOD)
        assert not feed(gate, ["state", *INPUTS], k * PERIOD)
    assert gate.decision.reason.startswith("another publisher commands the arm")
    last_command = (commanded - 1) * PERIOD
    k = commanded
    while k * PERIOD - last_command < QUIET - 1e-9:
        assert not feed(gate, ["state", *INPUTS], k * PERIOD)
        k += 1
    assert feed(gate, ["state"], k * PERIOD)
    for j in range(10):  # armed: the commands on the key are its own now
        gate.update("command", (k + j) * PERIOD)
        assert feed(gate, ["state"], (k + j) * PERIOD)


def test_invariant_over_random_event_sequences() -> None:
    rng = np.random.default_rng(7)
    events: list[ArmingEvent] = ["state", "tool", "handle", "safety", "command"]
    for trial in range(200):
        gate = ArmingGate(QUIET, quiet_from_start=bool(trial % 2))
        p = rng.dirichlet(np.ones(len(events)))
        t, t_start, t_command, seen, was_armed = 0.0, 0.0, -math.inf, set(), False
        for _ in range(400):
            t += float(rng.exponential(0.02))
            event = events[int(rng.choice(len(events), p=p))]
            decision = gate.update(event, t)
            if not was_armed:
                if event == "command":
                    t_command = t
                elif event != "state":
                    seen.add(event)
            if decision.armed and not was_armed:
                assert seen == set(INPUTS)
                assert t - t_command >= QUIET
                assert not (trial % 2) or t - t_start >= QUIET
            assert was_armed <= decision.armed  # never disarms
            was_armed = decision.armed


def test_a_non_positive_quiet_time_is_refused() -> None:
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="quiet_s"):
            ArmingGate(bad, quiet_from_start=True)


def test_the_reason_names_sensor_io_when_it_is_what_the_controller_waits_for() -> None:
    status = FaultStatus(
        stamp=1.0,
        seq=3,
        service="sensor_io",
        armed=False,
        unarmed_reason="no parameter file at /tmp/p.json yet",
    )
    waiting = "waiting for the first tool wrench"
    assert unarmed_reason(waiting, status) == f"{waiting}: sensor_io is not armed"
    assert unarmed_reason(waiting, None) == waiting
    other = "another publisher commands the arm"
    assert unarmed_reason(other, status) == other


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


def _one_tick_inputs(robot: RobotModel) -> list[Message]:
    """A state and every input that answers it, through the real sensor_io and safety."""
    tool = ToolParams(
        G=robot.tool.weight_N, r=np.array(robot.tool.tool_com), f0=np.zeros(3), tau0=np.zeros(3)
    )
    zero = ToolParams.offsets_only(np.zeros(3), np.zeros(3))
    plant = KinematicPlant(robot, np.array(Q_HOME), 0.0, tool, zero, PERIOD)
    sensor_io = SensorIOLogic(
        SensorIOConfig(sensor_rate_hz=125.0), {Sensor.TOOL: tool, Sensor.HANDLE: zero}, robot
    )
    safety = SafetyLogic(SafetyConfig(region=RegionSpec(type="none")), robot)
    state, raws = plant.measure()
    for raw in raws:
        sensor_io.update(raw, 0.0)
    inputs: list[Message] = [state]
    for msg in [state, *sensor_io.update(state, 0.0)]:
        if (out := safety.update(msg, 0.0)) is not None:
            inputs.append(out)
        if msg is not state:
            inputs.append(msg)
    return inputs


def test_an_unarmed_controller_observes_and_answers_the_pending_state_once_armed(
    robot: RobotModel,
) -> None:
    """Lockstep: the sim waits for the answer to its state. While not armed the controller only
    observes; the first update after arming answers that very state (it was never answered)."""
    controller = ControllerLogic(ControllerConfig(clock="lockstep"), robot)
    inputs = _one_tick_inputs(robot)
    state = inputs[0]
    assert all(controller.observe(msg, 0.0) for msg in inputs)
    answer = controller.update(state, 0.6)  # the sim sends its state again; now armed
    assert answer is not None and answer.state_seq == state.seq
    assert controller.holds == 0


def _answer(controller: ControllerLogic, inputs: list[Message]) -> JointVelocityCommand | None:
    answer = None
    for msg in inputs:
        answer = controller.update(msg, 0.0) or answer
    return answer


def test_the_command_is_the_validated_message(robot: RobotModel) -> None:
    """The command is built without pydantic's second pass: it equals the validated one."""
    answer = _answer(
        ControllerLogic(ControllerConfig(clock="lockstep"), robot), _one_tick_inputs(robot)
    )
    assert answer is not None
    assert answer == JointVelocityCommand.model_validate(answer.model_dump())
    assert isinstance(answer.qd, tuple) and all(isinstance(v, float) for v in answer.qd)


def test_a_non_finite_law_output_is_never_sent(
    robot: RobotModel, monkeypatch: pytest.MonkeyPatch
) -> None:
    controller = ControllerLogic(ControllerConfig(clock="lockstep"), robot)
    bad = np.array([0.0, 0.0, math.nan, 0.0, 0.0, 0.0])
    monkeypatch.setattr(controller, "_kernel", lambda x: bad)
    with pytest.raises(ControllerError, match="non-finite"):
        _answer(controller, _one_tick_inputs(robot))

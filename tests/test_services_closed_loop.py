"""The three services' logic in a closed loop with a kinematic plant (no MuJoCo, no Zenoh):
the paper's experiment 2 in miniature, checking signs, matching by stamp and convergence."""

from __future__ import annotations

import math

import numpy as np
import pytest
from comanip.services.controller.core import ControllerConfig, ControllerLogic
from comanip.services.safety.core import SafetyConfig, SafetyLogic
from comanip.services.sensor_io.config import SensorIOConfig
from comanip.services.sensor_io.core import SensorIOLogic
from kinematic_plant import KinematicPlant

from comanip.keys import Sensor
from comanip.messages import CompensatedWrench
from comanip.model import RobotModel
from comanip.scenario import Region as RegionSpec
from comanip.tool import ToolDescription
from comanip.tool_params import ToolParams
from comanip.ur5 import Q_HOME

PERIOD = 1.0 / 125.0


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(ToolDescription.default())


def tilted_start(robot: RobotModel, degrees: float) -> np.ndarray:
    q = np.array(Q_HOME, dtype=float)
    q[3] += math.radians(degrees)  # wrist 1: tilts the tool axis about a horizontal axis
    return q


def tool_angle_to_normal(z_tool: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, float(-z_tool[2]))))


def run_loop(
    robot: RobotModel,
    q0: np.ndarray,
    z_plane: float,
    seconds: float,
    setpoint: float,
    input_lag_periods: int = 0,
) -> tuple[KinematicPlant, list[tuple[float, float, float]], ControllerLogic]:
    """Lockstep; or with ``input_lag_periods`` > 0 realtime and pipelined: each state reaches
    the controller first and is answered at once, with the inputs computed for earlier ones."""
    tool = robot.tool
    true_tool = ToolParams(
        G=tool.weight_N,
        r=np.array(tool.tool_com),
        f0=np.array([0.3, -0.2, 0.5]),
        tau0=np.array([0.01, 0.02, -0.01]),
    )
    true_handle = ToolParams.offsets_only(np.array([-0.4, 0.1, 0.2]), np.array([0.0, 0.01, 0.0]))
    plant = KinematicPlant(robot, q0, z_plane, true_tool, true_handle, PERIOD)
    sensor_io = SensorIOLogic(
        SensorIOConfig(sensor_rate_hz=125.0, filter_cutoff_hz=20.0),
        {Sensor.TOOL: true_tool, Sensor.HANDLE: true_handle},
        robot,
    )
    safety = SafetyLogic(SafetyConfig(region=RegionSpec(type="none")), robot)
    pipelined = input_lag_periods > 0
    controller = ControllerLogic(
        ControllerConfig(
            clock="realtime" if pipelined else "lockstep",
            setpoint_N=setpoint,
            approach_speed=0.01,
            input_lag_periods=input_lag_periods,
        ),
        robot,
    )
    history = []
    for _ in range(int(seconds / PERIOD)):
        state, raws = plant.measure()
        now = plant.t  # the receive clock: every message of the tick arrives at its time
        command = controller.update(state, now) if pipelined else None
        if pipelined:
            assert command is not None, "pipelined: each state is answered on arrival"
        for raw in raws:
            sensor_io.update(raw, now)
        for msg in [state, *sensor_io.update(state, now)]:
            if not pipelined:
                command = controller.update(msg, now) or command
            elif isinstance(msg, CompensatedWrench):
                assert controller.update(msg, now) is None  # the state was answered already
            out = safety.update(msg, now)
            if out is not None:
                answer = controller.update(out, now)
                assert not (pipelined and answer is not None)
                command = answer or command
        assert command is not None, "the controller must answer every tick"
        assert command.state_seq == state.seq
        plant.step(np.asarray(command.qd))
        history.append(
            (
                plant.t,
                float(np.linalg.norm(plant.contact_force)),
                tool_angle_to_normal(plant.z_tool),
            )
        )
    return plant, history, controller


def test_contact_from_a_19_degree_start_settles_on_force_and_angle(robot: RobotModel) -> None:
    q0 = tilted_start(robot, 19.0)
    tip_z = robot.forward(q0).T_world_C2[2, 3]
    _, history, controller = run_loop(robot, q0, z_plane=tip_z - 0.02, seconds=10.0, setpoint=6.0)
    t = np.array([h[0] for h in history])
    force = np.array([h[1] for h in history])
    angle = np.array([h[2] for h in history])
    assert angle[0] == pytest.approx(19.0, abs=0.05)
    contact = t[np.argmax(force > 0.0)]
    assert 1.5 < contact < 2.5  # 20 mm at the 0.01 m/s approach
    after = t > contact + 4.0
    assert np.max(np.abs(force[after] - 6.0)) < 0.1
    assert np.max(angle[after]) < 0.3
    # Lockstep: every tick is computed, the first one too (no hold at start-up).
    assert controller.holds == 0


def test_pipelined_controller_answers_on_arrival_and_settles_as_well(robot: RobotModel) -> None:
    """input_lag_periods = 1: the force and safety inputs are a period old, the contact still
    settles to the same bars (at 125 Hz, the slowest robot rate, where a period is longest)."""
    q0 = tilted_start(robot, 19.0)
    tip_z = robot.forward(q0).T_world_C2[2, 3]
    _, history, controller = run_loop(
        robot, q0, z_plane=tip_z - 0.02, seconds=10.0, setpoint=6.0, input_lag_periods=1
    )
    t = np.array([h[0] for h in history])
    force = np.array([h[1] for h in history])
    angle = np.array([h[2] for h in history])
    contact = t[np.argmax(force > 0.0)]
    assert 1.5 < contact < 2.5
    after = t > contact + 4.0
    assert np.max(np.abs(force[after] - 6.0)) < 0.1
    assert np.max(angle[after]) < 0.3
    # Only the first state, before any input exists, is a hold.
    assert controller.holds == 1


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"clock": "lockstep", "input_lag_periods": 1}, "lockstep"),
        ({"input_lag_periods": 3}, "less than or equal to 2"),
        ({"input_lag_periods": 2, "stale_periods": 2.0}, "below stale_periods"),
    ],
)
def test_input_lag_is_checked(values: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ControllerConfig.model_validate(values)


def test_holds_still_without_a_safety_command(robot: RobotModel) -> None:
    controller = ControllerLogic(ControllerConfig(clock="realtime"), robot)
    true_tool = ToolParams(
        G=robot.tool.weight_N, r=np.array(robot.tool.tool_com), f0=np.zeros(3), tau0=np.zeros(3)
    )
    zero = ToolParams.offsets_only(np.zeros(3), np.zeros(3))
    plant = KinematicPlant(robot, np.array(Q_HOME), 0.0, true_tool, zero, PERIOD)
    sensor_io = SensorIOLogic(
        SensorIOConfig(sensor_rate_hz=125.0), {Sensor.TOOL: true_tool, Sensor.HANDLE: zero}, robot
    )
    answers = []
    for _ in range(10):
        state, raws = plant.measure()
        for raw in raws:
            sensor_io.update(raw, 0.0)
        wrenches: list[CompensatedWrench] = sensor_io.update(state, 0.0)
        for msg in [state, *wrenches]:
            command = controller.update(msg, 0.0)
            if command is not None:
                answers.append(command)
        plant.step(np.zeros(6))
    # No safety input ever: after the deadline every state is answered with zero velocity.
    assert answers, "the controller must answer with a hold"
    assert all(np.all(np.asarray(a.qd) == 0.0) for a in answers)
    assert controller.last_hold_reason == "safety_stale"
    assert controller.last_stale_input == "safety"


def test_lockstep_waits_for_the_tick_inputs_instead_of_holding(robot: RobotModel) -> None:
    """In lockstep a hold would release the sim ahead of its inputs: the controller waits."""
    controller = ControllerLogic(ControllerConfig(clock="lockstep"), robot)
    true_tool = ToolParams(
        G=robot.tool.weight_N, r=np.array(robot.tool.tool_com), f0=np.zeros(3), tau0=np.zeros(3)
    )
    zero = ToolParams.offsets_only(np.zeros(3), np.zeros(3))
    plant = KinematicPlant(robot, np.array(Q_HOME), 0.0, true_tool, zero, PERIOD)
    sensor_io = SensorIOLogic(
        SensorIOConfig(sensor_rate_hz=125.0), {Sensor.TOOL: true_tool, Sensor.HANDLE: zero}, robot
    )
    safety = SafetyLogic(SafetyConfig(region=RegionSpec(type="none")), robot)
    for _ in range(5):  # states with wrenches but no safety command: nothing is answered
        state, raws = plant.measure()
        for raw in raws:
            sensor_io.update(raw, 0.0)
        for msg in [state, *sensor_io.update(state, 0.0)]:
            assert controller.update(msg, 0.0) is None
        plant.step(np.zeros(6))
    state, raws = plant.measure()
    for raw in raws:
        sensor_io.update(raw, 0.0)
    answers = []
    for msg in [state, *sensor_io.update(state, 0.0)]:
        for item in (msg, safety.update(msg, 0.0)):
            if item is not None and (command := controller.update(item, 0.0)) is not None:
                answers.append(command)
    assert len(answers) == 1 and answers[0].state_seq == state.seq
    assert controller.holds == 0

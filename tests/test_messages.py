"""Tests of the message models: construction, validation rules, numpy access."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError

from comanip.errors import ParameterError
from comanip.keys import Sensor
from comanip.message_fields import (
    MAX_FAULTS,
    NORMAL_UNIT_TOLERANCE,
    SCHEMA_VERSION,
    FaultCode,
    RobotMode,
    SafetyMode,
)
from comanip.messages import (
    MESSAGE_TYPES,
    CompensatedWrench,
    FaultStatus,
    JointVelocityCommand,
    RawWrench,
    RobotState,
    SafetyCommand,
)

RNG_SEED = 20170449


def _state(**overrides: Any) -> RobotState:
    fields: dict[str, Any] = {
        "stamp": 1.25,
        "seq": 7,
        "q": [0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
        "qd": [0.0] * 6,
        "robot_mode": RobotMode.RUNNING,
        "safety_mode": SafetyMode.NORMAL,
        "period": 0.008,
    }
    fields.update(overrides)
    return RobotState(**fields)


def _tool_wrench(**overrides: Any) -> CompensatedWrench:
    fields: dict[str, Any] = {
        "stamp": 2.0,
        "seq": 1,
        "sensor": Sensor.TOOL,
        "wrench_sensor": [0.0, 0.0, -6.0, 0.0, 0.0, 0.0],
        "wrench_world": [0.0, 0.0, 6.0, 0.0, 0.0, 0.0],
        "wrench_world_rate": [0.0, 0.0, 0.5, 0.0, 0.0, 0.0],
        "in_contact": True,
        "normal": [0.0, 0.0, 1.0],
        "state_stamp": 1.99,
    }
    fields.update(overrides)
    return CompensatedWrench(**fields)


def _safety(**overrides: Any) -> SafetyCommand:
    fields: dict[str, Any] = {
        "stamp": 3.0,
        "seq": 0,
        "W": [1.0] * 6,
        "ydot_r": [0.0] * 6,
        "state_stamp": 2.99,
    }
    fields.update(overrides)
    return SafetyCommand(**fields)


def test_ur_rtde_mode_codes() -> None:
    assert {m.name: int(m) for m in RobotMode} == {
        "NO_CONTROLLER": -1,
        "DISCONNECTED": 0,
        "CONFIRM_SAFETY": 1,
        "BOOTING": 2,
        "POWER_OFF": 3,
        "POWER_ON": 4,
        "IDLE": 5,
        "BACKDRIVE": 6,
        "RUNNING": 7,
        "UPDATING_FIRMWARE": 8,
    }
    assert [m.name for m in SafetyMode] == [
        "NORMAL",
        "REDUCED",
        "PROTECTIVE_STOP",
        "RECOVERY",
        "SAFEGUARD_STOP",
        "SYSTEM_EMERGENCY_STOP",
        "ROBOT_EMERGENCY_STOP",
        "VIOLATION",
        "FAULT",
        "VALIDATE_JOINT_ID",
        "UNDEFINED_SAFETY_MODE",
        "AUTOMATIC_MODE_SAFEGUARD_STOP",
        "SYSTEM_THREE_POSITION_ENABLING_STOP",
    ]
    assert [int(m) for m in SafetyMode] == list(range(1, 14))


def test_numpy_in_numpy_out() -> None:
    rng = np.random.default_rng(RNG_SEED)
    q = rng.uniform(-np.pi, np.pi, 6)
    state = _state(q=q, qd=rng.normal(size=6).astype(np.float32))
    assert state.schema_version == SCHEMA_VERSION
    assert all(type(v) is float for v in state.q)
    out = state.array("q")
    assert out.dtype == np.float64
    assert out.shape == (6,)
    np.testing.assert_array_equal(out, q)
    out[0] = 99.0  # a fresh copy: the message is not changed
    assert state.q[0] == q[0]


def test_array_rejects_non_vector_and_absent_fields() -> None:
    state = _state()
    with pytest.raises(ParameterError, match="not a vector field"):
        state.array("period")
    with pytest.raises(ParameterError, match="is None"):
        state.array("tcp_pose")
    np.testing.assert_array_equal(_state(tcp_pose=[1.0] * 6).array("tcp_pose"), np.ones(6))


def test_vector_fields_name_real_fields() -> None:
    for model in MESSAGE_TYPES:
        assert set(model.model_fields) >= model.VECTOR_FIELDS, model.__name__
        if model is not FaultStatus:  # the one message with no vectors
            assert model.VECTOR_FIELDS, model.__name__


def test_every_field_is_documented() -> None:
    for model in MESSAGE_TYPES:
        for name, info in model.model_fields.items():
            assert info.description, f"{model.__name__}.{name} has no description"


def test_messages_are_frozen_and_hashable() -> None:
    state = _state()
    with pytest.raises(ValidationError, match="frozen"):
        state.seq = 8  # type: ignore[misc]
    assert hash(state) == hash(_state())
    assert state == _state()
    assert state != _state(seq=8)


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"q": [0.0] * 5}, "q"),
        ({"q": [0.0] * 7}, "q"),
        ({"qd": [0.0] * 5 + [math.nan]}, "qd"),
        ({"qd": [0.0] * 5 + [math.inf]}, "qd"),
        ({"q": np.zeros((6, 1))}, "q"),
        ({"q": "012345"}, "q"),
        ({"q": [True] * 6}, "q"),
        ({"stamp": -1e-9}, "stamp"),
        ({"stamp": math.inf}, "stamp"),
        ({"seq": -1}, "seq"),
        ({"seq": 2**63}, "seq"),
        ({"seq": 10**30}, "seq"),
        ({"q": [10**400] * 6}, "q"),
        ({"period": -(10**400)}, "period"),
        ({"seq": True}, "seq"),
        ({"seq": 1.0}, "seq"),
        ({"period": 0.0}, "period"),
        ({"robot_mode": 42}, "robot_mode"),
        ({"robot_mode": 7.0}, "robot_mode"),
        ({"robot_mode": "7"}, "robot_mode"),
        ({"safety_mode": True}, "safety_mode"),
        ({"safety_mode": 0}, "safety_mode"),
        ({"schema_version": 2}, "schema_version"),
        ({"tcp_force": [0.0] * 3}, "tcp_force"),
        ({"extra": 1}, "extra"),
    ],
)
def test_robot_state_rejects(overrides: dict[str, Any], field: str) -> None:
    with pytest.raises(ValidationError) as info:
        _state(**overrides)
    assert info.value.errors()[0]["loc"][0] == field


def test_robot_state_requires_modes() -> None:
    fields = _state().model_dump()
    del fields["safety_mode"]
    with pytest.raises(ValidationError, match="safety_mode"):
        RobotState(**fields)


def test_can_move_only_when_running_and_normal_or_reduced() -> None:
    for robot_mode in RobotMode:
        for safety_mode in SafetyMode:
            state = _state(robot_mode=robot_mode, safety_mode=safety_mode)
            expected = robot_mode == RobotMode.RUNNING and safety_mode in (
                SafetyMode.NORMAL,
                SafetyMode.REDUCED,
            )
            assert state.can_move == expected


def test_raw_wrench() -> None:
    raw = RawWrench(stamp=0.0, seq=0, sensor="handle", wrench=np.arange(6.0))
    assert raw.sensor is Sensor.HANDLE
    assert raw.saturated is False
    with pytest.raises(ValidationError, match="sensor"):
        RawWrench(stamp=0.0, seq=0, sensor="wrist", wrench=[0.0] * 6)
    with pytest.raises(ValidationError, match="sensor"):
        RawWrench(stamp=0.0, seq=0, sensor=b"tool", wrench=[0.0] * 6)
    with pytest.raises(ValidationError, match="saturated"):
        RawWrench(stamp=0.0, seq=0, sensor="tool", wrench=[0.0] * 6, saturated=1)  # type: ignore[arg-type]


def test_normal_must_be_unit_within_tolerance() -> None:
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(100):
        direction = rng.normal(size=3)
        n = direction / np.linalg.norm(direction)
        np.testing.assert_array_equal(_tool_wrench(normal=n).array("normal"), n)
        with pytest.raises(ValidationError, match="unit vector"):
            _tool_wrench(normal=n * (1.0 + 10 * NORMAL_UNIT_TOLERANCE))
        with pytest.raises(ValidationError, match="unit vector"):
            _tool_wrench(normal=n * (1.0 - 10 * NORMAL_UNIT_TOLERANCE))


def test_contact_and_normal_go_together() -> None:
    no_contact = _tool_wrench(in_contact=False, normal=None)
    assert no_contact.normal is None
    with pytest.raises(ValidationError, match="normal: required"):
        _tool_wrench(in_contact=True, normal=None)
    with pytest.raises(ValidationError, match="must be None"):
        _tool_wrench(in_contact=False, normal=[0.0, 0.0, 1.0])
    with pytest.raises(ValidationError, match="handle"):
        _tool_wrench(sensor=Sensor.HANDLE)
    handle = _tool_wrench(sensor=Sensor.HANDLE, in_contact=False, normal=None)
    assert handle.sensor is Sensor.HANDLE


def test_safety_weights_in_unit_interval() -> None:
    assert _safety(W=[0.0, 0.25, 0.5, 0.75, 1.0, 1]).W == (0.0, 0.25, 0.5, 0.75, 1.0, 1.0)
    for bad in (-1e-12, 1.0 + 1e-12, math.nan, math.inf):
        weights = [0.5] * 6
        weights[3] = bad
        with pytest.raises(ValidationError) as info:
            _safety(W=weights)
        assert info.value.errors()[0]["loc"] == ("W", 3)


def test_safety_angle_distance_and_faults() -> None:
    healthy = _safety(signed_distance=-0.02, tool_angle=math.radians(19.0))
    assert not healthy.is_faulted
    assert healthy.signed_distance == -0.02
    faulted = _safety(faults=[FaultCode.FT_SATURATED, "custom_fault_2"])
    assert faulted.is_faulted
    assert faulted.faults == ("ft_saturated", "custom_fault_2")
    for bad_angle in (-0.1, math.pi + 1e-9, math.nan):
        with pytest.raises(ValidationError, match="tool_angle"):
            _safety(tool_angle=bad_angle)
    for bad_code in ("", "Upper", "has space", "9starts_with_digit", "x" * 65):
        with pytest.raises(ValidationError, match="faults"):
            _safety(faults=[bad_code])
    _safety(faults=["f"] * MAX_FAULTS)
    with pytest.raises(ValidationError, match="faults"):
        _safety(faults=["f"] * (MAX_FAULTS + 1))
    with pytest.raises(ValidationError, match="signed_distance"):
        _safety(signed_distance=math.inf)


def test_fault_codes_match_the_pattern() -> None:
    for code in FaultCode:
        assert _safety(faults=[code]).faults == (code.value,)


def test_joint_velocity_command() -> None:
    cmd = JointVelocityCommand(stamp=0.5, seq=3, qd=np.full(6, 0.1), state_stamp=0.49, state_seq=2)
    np.testing.assert_array_equal(cmd.array("qd"), np.full(6, 0.1))
    with pytest.raises(ValidationError, match="state_seq"):
        JointVelocityCommand(stamp=0.5, seq=3, qd=[0.0] * 6, state_stamp=0.49, state_seq=-1)
    with pytest.raises(ValidationError, match="state_stamp"):
        JointVelocityCommand(stamp=0.5, seq=3, qd=[0.0] * 6, state_seq=2)  # type: ignore[call-arg]

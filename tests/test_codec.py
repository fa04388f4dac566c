"""Tests of the msgpack codec: round trips, every rejection, fuzzing with hostile input."""

from __future__ import annotations

import math
import struct
from typing import Any

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from comanip.codec import MAX_PAYLOAD_BYTES, MAX_STR_LEN, DecodeError, decode, encode
from comanip.errors import ComanipError, ParameterError
from comanip.keys import Sensor
from comanip.message_fields import (
    MAX_FAULTS,
    SCHEMA_VERSION,
    SEQ_LIMIT,
    FaultCode,
    RobotMode,
    SafetyMode,
)
from comanip.messages import (
    MESSAGE_TYPES,
    CompensatedWrench,
    FaultStatus,
    JointVelocityCommand,
    Message,
    RawWrench,
    RobotState,
    SafetyCommand,
)
from comanip.wire_schema import built

# ---------------------------------------------------------------------------------------------
# Strategies of valid messages
# ---------------------------------------------------------------------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False)
non_negative = st.floats(min_value=0.0, allow_nan=False, allow_infinity=False)
seqs = st.integers(min_value=0, max_value=SEQ_LIMIT - 1)
vec6 = st.tuples(finite, finite, finite, finite, finite, finite)
weight = st.floats(min_value=0.0, max_value=1.0)
weights6 = st.tuples(weight, weight, weight, weight, weight, weight)


def _normalised(v: tuple[float, float, float]) -> tuple[float, float, float]:
    norm = math.hypot(*v)
    return (v[0] / norm, v[1] / norm, v[2] / norm)


component = st.floats(min_value=-1.0, max_value=1.0)
unit_vec3 = (
    st.tuples(component, component, component)
    .filter(lambda v: math.hypot(*v) > 1e-3)
    .map(_normalised)
)

robot_states = st.builds(
    RobotState,
    stamp=non_negative,
    seq=seqs,
    q=vec6,
    qd=vec6,
    robot_mode=st.sampled_from(RobotMode),
    safety_mode=st.sampled_from(SafetyMode),
    period=st.floats(min_value=1e-6, max_value=1.0),
    tcp_pose=st.none() | vec6,
    tcp_force=st.none() | vec6,
)
raw_wrenches = st.builds(
    RawWrench,
    stamp=non_negative,
    seq=seqs,
    sensor=st.sampled_from(Sensor),
    wrench=vec6,
    saturated=st.booleans(),
)


@st.composite
def compensated_wrenches(draw: st.DrawFn) -> CompensatedWrench:
    sensor = draw(st.sampled_from(Sensor))
    in_contact = sensor == Sensor.TOOL and draw(st.booleans())
    return CompensatedWrench(
        stamp=draw(non_negative),
        seq=draw(seqs),
        sensor=sensor,
        wrench_sensor=draw(vec6),
        wrench_world=draw(vec6),
        wrench_world_rate=draw(vec6),
        in_contact=in_contact,
        normal=draw(unit_vec3) if in_contact else None,
        saturated=draw(st.booleans()),
        state_stamp=draw(non_negative),
    )


_LOWER = "abcdefghijklmnopqrstuvwxyz"
fault_codes = st.sampled_from(FaultCode) | st.builds(
    str.__add__, st.sampled_from(_LOWER), st.text(alphabet=_LOWER + "0123456789_", max_size=63)
)
safety_commands = st.builds(
    SafetyCommand,
    stamp=non_negative,
    seq=seqs,
    W=weights6,
    ydot_r=vec6,
    signed_distance=st.none() | finite,
    tool_angle=st.none() | st.floats(min_value=0.0, max_value=math.pi),
    faults=st.lists(fault_codes, max_size=MAX_FAULTS).map(tuple),
    state_stamp=non_negative,
)
joint_velocity_commands = st.builds(
    JointVelocityCommand,
    stamp=non_negative,
    seq=seqs,
    qd=vec6,
    state_stamp=non_negative,
    state_seq=seqs,
)
fault_statuses = st.builds(
    FaultStatus,
    stamp=non_negative,
    seq=seqs,
    service=st.sampled_from(["sim", "ur_bridge", "sensor_io", "safety", "controller"]),
    faults=st.lists(st.from_regex(r"[a-z][a-z0-9_]{0,20}", fullmatch=True), max_size=4).map(tuple),
    detail=st.text(max_size=40),
    input_ages=st.dictionaries(
        st.sampled_from(["state", "tool", "handle", "safety", "command"]), non_negative
    ),
    rate_hz=non_negative,
)
messages: st.SearchStrategy[Message] = st.one_of(
    robot_states,
    raw_wrenches,
    compensated_wrenches(),
    safety_commands,
    joint_velocity_commands,
    fault_statuses,
)
models = st.sampled_from(MESSAGE_TYPES)


def _wire(msg: Message) -> dict[str, Any]:
    """The map a client sees after unpacking ``encode(msg)``."""
    document: dict[str, Any] = msgpack.unpackb(encode(msg))
    return document


def _pack(document: Any) -> bytes:
    packed: bytes = msgpack.packb(document, use_bin_type=True)
    return packed


# A valid payload of each message, as a hand-written dict (what a C++ client would write).
VALID: dict[type[Message], dict[str, Any]] = {
    RobotState: {
        "schema_version": 1,
        "stamp": 12.5,
        "seq": 1500,
        "q": [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0],
        "qd": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        "robot_mode": 7,
        "safety_mode": 1,
        "period": 0.008,
        "tcp_pose": [0.4, -0.1, 0.3, 0.0, 3.1416, 0.0],
        "tcp_force": None,
        "raw_seq": [-1, 41],
    },
    RawWrench: {
        "schema_version": 1,
        "stamp": 12.5,
        "seq": 2500,
        "sensor": "tool",
        "wrench": [0.1, -0.2, -6.3, 0.01, 0.02, 0.0],
        "saturated": False,
    },
    CompensatedWrench: {
        "schema_version": 1,
        "stamp": 12.5,
        "seq": 2500,
        "sensor": "tool",
        "wrench_sensor": [0.0, 0.0, -6.0, 0.0, 0.0, 0.0],
        "wrench_world": [0.0, 0.0, 6.0, 0.0, 0.0, 0.0],
        "wrench_world_rate": [0.0, 0.0, 0.5, 0.0, 0.0, 0.0],
        "in_contact": True,
        "normal": [0.0, 0.6, 0.8],
        "normal_held": True,
        "saturated": False,
        "force_peak": 6.2,
        "state_stamp": 12.496,
    },
    SafetyCommand: {
        "schema_version": 1,
        "stamp": 12.5,
        "seq": 2500,
        "W": [1.0, 1.0, 0.5, 1.0, 1.0, 1.0],
        "ydot_r": [0.0, 0.0, -0.01, 0.0, 0.0, 0.0],
        "signed_distance": -0.05,
        "tool_angle": 0.3316,
        "edge_weight": 0.25,
        "edge_limit": "elbow",
        "faults": [],
        "state_stamp": 12.496,
    },
    JointVelocityCommand: {
        "schema_version": 1,
        "stamp": 12.501,
        "seq": 2500,
        "qd": [0.0, 0.01, -0.02, 0.0, 0.0, 0.1],
        "state_stamp": 12.496,
        "state_seq": 1499,
    },
    FaultStatus: {
        "schema_version": 1,
        "stamp": 812.25,
        "seq": 40,
        "service": "controller",
        "faults": ["input_lost_tool"],
        "detail": "tool: no wrench for 0.031 s (3 periods) after one had arrived",
        "input_ages": {"state": 0.001, "tool": 0.031},
        "rate_hz": 125.0,
        "armed": False,
        "unarmed_reason": "no tool wrench yet (sensor_io: no parameter file at params.json)",
    },
}


def _decode_error(payload: Any, model: type[Message]) -> DecodeError:
    with pytest.raises(DecodeError) as info:
        decode(payload, model)
    return info.value


# ---------------------------------------------------------------------------------------------
# Round trips and the wire format
# ---------------------------------------------------------------------------------------------


@settings(max_examples=500)
@given(messages)
def test_round_trip(msg: Message) -> None:
    decoded = decode(encode(msg), type(msg))
    assert decoded == msg
    # Bit-exact floats, not just ==: -0.0 stays -0.0 and nothing passes through float32.
    for name, value in msg.__dict__.items():
        if isinstance(value, float):
            assert struct.pack("<d", getattr(decoded, name)) == struct.pack("<d", value)


@settings(max_examples=200)
@given(messages)
def test_wire_is_a_flat_map_of_named_fields(msg: Message) -> None:
    document = _wire(msg)
    assert list(document) == list(type(msg).model_fields)
    assert document["schema_version"] == SCHEMA_VERSION
    for name in type(msg).VECTOR_FIELDS:
        value = document[name]
        assert value is None or all(type(x) is float for x in value)
    for name in ("robot_mode", "safety_mode"):
        if name in document:
            assert type(document[name]) is int
    if "sensor" in document:
        assert document["sensor"] in ("handle", "tool")


def test_floats_are_written_as_float64() -> None:
    payload = encode(RobotState.model_validate(VALID[RobotState]))
    # 0xcb is msgpack's float64 marker, 0xca its float32 one: 0.008 must travel as float64.
    assert b"\xcb" + struct.pack(">d", 0.008) in payload
    assert b"\xca" + struct.pack(">f", 0.008) not in payload


@pytest.mark.parametrize("model", MESSAGE_TYPES)
def test_hand_written_payload_decodes(model: type[Message]) -> None:
    payload = _pack(VALID[model])
    msg = decode(payload, model)
    assert type(msg) is model
    assert _wire(msg) == VALID[model]


def test_client_conveniences_are_accepted() -> None:
    # Integers in float fields, float32 numbers and omitted optional fields are all fine.
    document = dict(VALID[RobotState], qd=[0, 0, 0, 0, 0, 1], stamp=12)
    del document["tcp_pose"]
    del document["tcp_force"]
    state = decode(msgpack.packb(document, use_single_float=True), RobotState)
    assert state.qd == (0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    assert state.stamp == 12.0
    assert state.period == struct.unpack("<f", struct.pack("<f", 0.008))[0]
    assert state.tcp_pose is None
    assert state.robot_mode is RobotMode.RUNNING


def test_bytearray_and_memoryview_payloads() -> None:
    payload = _pack(VALID[JointVelocityCommand])
    expected = decode(payload, JointVelocityCommand)
    assert decode(bytearray(payload), JointVelocityCommand) == expected
    assert decode(memoryview(payload), JointVelocityCommand) == expected


def test_decode_error_is_a_comanip_error() -> None:
    error = _decode_error(b"\xc1", RobotState)
    assert isinstance(error, ComanipError)
    assert isinstance(error, ValueError)


# ---------------------------------------------------------------------------------------------
# Field-level rejections: DecodeError naming the field
# ---------------------------------------------------------------------------------------------

NAN, INF = math.nan, math.inf

FIELD_CASES: list[tuple[type[Message], dict[str, Any], str]] = [
    (RobotState, {"q": [0.0] * 5}, "q"),
    (RobotState, {"q": [0.0] * 7}, "q"),
    (RobotState, {"q": [0.0, 0.0, NAN, 0.0, 0.0, 0.0]}, "q"),
    (RobotState, {"qd": [0.0, 0.0, 0.0, 0.0, 0.0, -INF]}, "qd"),
    (RobotState, {"q": "six"}, "q"),
    (RobotState, {"q": {"0": 1.0}}, "q"),
    (RobotState, {"q": [[0.0]] * 6}, "q"),
    (RobotState, {"q": [b"\x00"] * 6}, "q"),
    (RobotState, {"q": None}, "q"),
    (RobotState, {"stamp": "12.5"}, "stamp"),
    (RobotState, {"stamp": -0.001}, "stamp"),
    (RobotState, {"stamp": NAN}, "stamp"),
    (RobotState, {"seq": 2**64 - 1}, "seq"),
    (RobotState, {"seq": -(2**63)}, "seq"),
    (RobotState, {"seq": 1.0}, "seq"),
    (RobotState, {"seq": True}, "seq"),
    (RobotState, {"robot_mode": 9}, "robot_mode"),
    (RobotState, {"robot_mode": "RUNNING"}, "robot_mode"),
    (RobotState, {"robot_mode": 7.0}, "robot_mode"),
    (RobotState, {"safety_mode": 14}, "safety_mode"),
    (RobotState, {"period": 0.0}, "period"),
    (RobotState, {"tcp_force": [1.0] * 6 + [2.0]}, "tcp_force"),
    (RobotState, {"unknown_field": 1.0}, "unknown_field"),
    (RawWrench, {"sensor": "wrist"}, "sensor"),
    (RawWrench, {"sensor": b"tool"}, "sensor"),
    (RawWrench, {"saturated": 1}, "saturated"),
    (RawWrench, {"wrench": [1e308, 1e308, 1e308, INF, 0.0, 0.0]}, "wrench"),
    (CompensatedWrench, {"normal": [0.0, 0.0, 2.0]}, "normal"),
    (CompensatedWrench, {"normal": [0.0, 1.0]}, "normal"),
    (CompensatedWrench, {"normal": None}, "normal"),
    (CompensatedWrench, {"in_contact": False}, "normal"),
    (CompensatedWrench, {"sensor": "handle"}, "in_contact"),
    (CompensatedWrench, {"in_contact": "yes"}, "in_contact"),
    (SafetyCommand, {"W": [1.0, 1.0, NAN, 1.0, 1.0, 1.0]}, "W"),
    (SafetyCommand, {"W": [1.0, 1.0, 1.0, 1.0, 1.0, 1.5]}, "W"),
    (SafetyCommand, {"W": [-0.1, 1.0, 1.0, 1.0, 1.0, 1.0]}, "W"),
    (SafetyCommand, {"ydot_r": [0.0] * 3}, "ydot_r"),
    (SafetyCommand, {"tool_angle": -0.1}, "tool_angle"),
    (SafetyCommand, {"tool_angle": NAN}, "tool_angle"),
    (SafetyCommand, {"signed_distance": INF}, "signed_distance"),
    (SafetyCommand, {"edge_weight": 1.5}, "edge_weight"),
    (SafetyCommand, {"edge_weight": NAN}, "edge_weight"),
    (SafetyCommand, {"edge_limit": "Elbow joint"}, "edge_limit"),
    (SafetyCommand, {"faults": ["Not A Code"]}, "faults"),
    (SafetyCommand, {"faults": "state_stale"}, "faults"),
    (SafetyCommand, {"faults": ["f"] * (MAX_FAULTS + 1)}, "faults"),
    (JointVelocityCommand, {"state_seq": -1}, "state_seq"),
    (JointVelocityCommand, {"qd": [0.0] * 6 + [0.0]}, "qd"),
    (JointVelocityCommand, {"state_stamp": None}, "state_stamp"),
    (FaultStatus, {"service": "Controller"}, "service"),
    (FaultStatus, {"faults": ["Bad Code"]}, "faults"),
    (FaultStatus, {"input_ages": {"tool": -1.0}}, "input_ages.tool"),
    (FaultStatus, {"input_ages": {"tool": NAN}}, "input_ages.tool"),
    (FaultStatus, {"rate_hz": INF}, "rate_hz"),
    (FaultStatus, {"armed": 1}, "armed"),
]


@pytest.mark.parametrize(("model", "change", "field"), FIELD_CASES)
def test_bad_field_is_named(model: type[Message], change: dict[str, Any], field: str) -> None:
    error = _decode_error(_pack(dict(VALID[model], **change)), model)
    assert error.field == field
    assert field in str(error)
    assert model.__name__ in str(error)


@pytest.mark.parametrize("model", MESSAGE_TYPES)
def test_every_required_field_missing_is_named(model: type[Message]) -> None:
    for name, info in model.model_fields.items():
        if not info.is_required() and name != "schema_version":
            continue
        document = dict(VALID[model])
        del document[name]
        error = _decode_error(_pack(document), model)
        assert error.field == name
        assert "missing" in str(error) or "required" in str(error)


@pytest.mark.parametrize("version", [0, 2, -1, 1.0, "1", True, None])
def test_other_schema_versions_are_rejected(version: Any) -> None:
    error = _decode_error(_pack(dict(VALID[RobotState], schema_version=version)), RobotState)
    assert error.field == "schema_version"


def test_payload_of_another_message_type_is_rejected() -> None:
    error = _decode_error(_pack(VALID[RobotState]), JointVelocityCommand)
    assert error.field is not None


# ---------------------------------------------------------------------------------------------
# Whole-payload rejections: DecodeError with field None
# ---------------------------------------------------------------------------------------------

_VALID_STATE = _pack(VALID[RobotState])

PAYLOAD_CASES: dict[str, Any] = {
    "empty": b"",
    "garbage": b"\xc1\xc1\xc1",
    "truncated": _VALID_STATE[:-3],
    "trailing bytes": _VALID_STATE + b"\x00",
    "two documents": _VALID_STATE + _VALID_STATE,
    "top-level list": _pack([1.0, 2.0]),
    "top-level int": _pack(7),
    "top-level nil": _pack(None),
    "integer key": _pack({1: 1.0}),
    "binary key": _pack({b"q": [0.0] * 6}),
    "ext type": _pack({"q": msgpack.ExtType(5, b"abc")}),
    "timestamp ext": b"\x81\xa5stamp\xd6\xff\x00\x00\x00\x01",
    "invalid utf-8": b"\x81\xa1q\xa2\xff\xfe",
    "deep nesting": b"\x81\xa1q" + b"\x91" * 20_000 + b"\xc0",
    "huge array header": b"\x81\xa1q\xdd\xff\xff\xff\xff",
    "huge map header": b"\xdf\xff\xff\xff\xff",
    "oversized": _pack(dict(VALID[RobotState], pad="x" * MAX_PAYLOAD_BYTES)),
    "not bytes": "a string",
    "none": None,
}


@pytest.mark.parametrize("case", list(PAYLOAD_CASES))
def test_bad_payload_is_rejected_as_a_whole(case: str) -> None:
    error = _decode_error(PAYLOAD_CASES[case], RobotState)
    assert error.field is None
    assert str(error)


def test_size_limit_is_exact() -> None:
    # Pad with an unknown field made of many short strings (each under MAX_STR_LEN), sized so
    # the payload is exactly MAX_PAYLOAD_BYTES long.
    chunks = ["x" * 253] * 255

    def padded(last: int) -> bytes:
        return _pack(dict(VALID[RawWrench], pad=[*chunks, "y" * last]))

    last = MAX_PAYLOAD_BYTES - len(padded(256)) + 256
    at_limit = padded(last)
    assert 256 < last < MAX_STR_LEN
    assert len(at_limit) == MAX_PAYLOAD_BYTES
    # At the limit the payload is parsed: it fails on the unknown field, not on its size.
    assert _decode_error(at_limit, RawWrench).field == "pad"
    over = _decode_error(padded(last + 1), RawWrench)
    assert over.field is None
    assert "exceeds" in str(over)


# ---------------------------------------------------------------------------------------------
# Fuzzing: decode returns a valid message or raises DecodeError, nothing else
# ---------------------------------------------------------------------------------------------


def _decode_or_error(payload: Any, model: type[Message]) -> DecodeError | None:
    try:
        msg = decode(payload, model)
    except DecodeError as error:
        return error
    assert type(msg) is model
    assert decode(encode(msg), model) == msg
    return None


@settings(max_examples=1000)
@given(st.binary(max_size=512), models)
def test_fuzz_arbitrary_bytes(payload: bytes, model: type[Message]) -> None:
    error = _decode_or_error(payload, model)
    if error is not None and error.field is not None:
        # A named field is a field of the model, or an unknown key the payload really has.
        document = msgpack.unpackb(payload)
        assert error.field in model.model_fields or error.field in document


leaves = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**64 - 1)
    | st.floats()  # includes nan, inf and -0.0
    | st.floats(width=32)
    | st.text(max_size=20)
    | st.binary(max_size=20)
)


def _containers(
    keys: st.SearchStrategy[Any],
) -> Any:
    def extend(children: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
        return st.lists(children, max_size=8) | st.dictionaries(keys, children, max_size=6)

    return extend


msgpack_objects = st.recursive(
    leaves, _containers(st.text(max_size=12) | st.integers(-5, 5)), max_leaves=20
)
# Maps with string keys only: msgpack unpacks these, so validation must name the field.
string_keyed_objects = st.recursive(leaves, _containers(st.text(max_size=12)), max_leaves=20)


@settings(max_examples=500, suppress_health_check=[HealthCheck.too_slow])
@given(msgpack_objects, models)
def test_fuzz_arbitrary_msgpack_objects(document: Any, model: type[Message]) -> None:
    _decode_or_error(_pack(document), model)


@st.composite
def mutated_documents(draw: st.DrawFn) -> tuple[type[Message], dict[str, Any], str, str]:
    """A valid wire map with one field replaced, deleted, or an extra one added."""
    msg = draw(messages)
    document = _wire(msg)
    action = draw(st.sampled_from(["replace", "delete", "add"]))
    if action == "add":
        name = draw(st.text(min_size=1, max_size=12).filter(lambda k: k not in document))
        document[name] = draw(string_keyed_objects)
    else:
        name = draw(st.sampled_from(sorted(document)))
        if action == "delete":
            del document[name]
        else:
            document[name] = draw(string_keyed_objects)
    return type(msg), document, name, action


@settings(max_examples=500, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_documents())
def test_fuzz_one_bad_field_is_blamed(case: tuple[type[Message], dict[str, Any], str, str]) -> None:
    model, document, name, action = case
    error = _decode_or_error(_pack(document), model)
    if action == "add":
        assert error is not None
    if error is None:
        return
    # The blame goes to the changed field; the contact rules may name their partner field.
    allowed = {name}
    if model is CompensatedWrench and name in {"sensor", "in_contact", "normal"}:
        allowed |= {"in_contact", "normal"}
    # A map field is blamed with the path into it ("input_ages.tool", "input_ages..[key]").
    top = error.field
    if top is not None and top not in allowed:
        top = top.split(".")[0]
    assert top in allowed, (error.field, name, str(error))


@settings(max_examples=500)
@given(messages, st.data())
def test_fuzz_corrupted_valid_payloads(msg: Message, data: st.DataObject) -> None:
    payload = bytearray(encode(msg))
    for _ in range(data.draw(st.integers(min_value=1, max_value=4))):
        position = data.draw(st.integers(min_value=0, max_value=len(payload) - 1))
        payload[position] = data.draw(st.integers(min_value=0, max_value=255))
    cut = data.draw(st.integers(min_value=0, max_value=len(payload)))
    _decode_or_error(bytes(payload[:cut]), type(msg))


# ---------------------------------------------------------------------------------------------
# The quick path (comanip.wire_schema): never laxer than the models, equal where it accepts
# ---------------------------------------------------------------------------------------------

HOT_MODELS = [RobotState, RawWrench, CompensatedWrench, SafetyCommand, JointVelocityCommand]


def _full_path(payload: bytes, model: type[Message]) -> Message | DecodeError:
    """What pydantic makes of the payload, the quick path bypassed."""
    from comanip.codec import _validate

    try:
        return _validate(msgpack.unpackb(payload, strict_map_key=True), model)
    except DecodeError as error:
        return error
    except Exception as error:  # not msgpack at all
        return DecodeError(str(error))


def _quick_path(payload: bytes, model: type[Message]) -> Message | None:
    """What the msgspec mirror accepts, or None."""
    from comanip.wire_schema import build_mirror

    try:
        msg: Message = build_mirror(model).decode(payload)
    except Exception:  # a rejection of any kind
        return None
    return msg


def _agree(payload: bytes, model: type[Message]) -> None:
    quick = _quick_path(payload, model)
    if quick is None:
        return
    full = _full_path(payload, model)
    assert not isinstance(full, DecodeError), f"quick path took what the model rejects: {full}"
    assert quick == full
    # Same values of the same types (1 and 1.0 compare equal; a float field must hold a float).
    assert [type(v) for v in quick.__dict__.values()] == [type(v) for v in full.__dict__.values()]
    assert list(quick.__dict__) == list(full.__dict__)


@pytest.mark.parametrize("model", HOT_MODELS)
def test_every_message_on_the_hot_path_has_a_mirror(model: type[Message]) -> None:
    from comanip.wire_schema import mirror_of as _quick

    assert _quick(model) is not None
    assert _quick_path(_pack(VALID[model]), model) == decode(_pack(VALID[model]), model)


def test_a_model_the_mirror_cannot_express_keeps_the_full_path() -> None:
    from comanip.wire_schema import mirror_of as _quick

    assert _quick(FaultStatus) is None  # its input_ages map
    assert decode(_pack(VALID[FaultStatus]), FaultStatus).service == VALID[FaultStatus]["service"]


@pytest.mark.parametrize(("model", "change", "field"), FIELD_CASES)
def test_quick_path_rejects_every_bad_field(
    model: type[Message], change: dict[str, Any], field: str
) -> None:
    if model in HOT_MODELS:
        assert _quick_path(_pack(dict(VALID[model], **change)), model) is None


@pytest.mark.parametrize(
    ("model", "change"),
    [
        (SafetyCommand, {"faults": ["state_stale\n"]}),  # Python's $ matches before a newline
        (SafetyCommand, {"edge_limit": "elbow\n"}),
        (RobotState, {"q": [0.0] * 5 + [-INF]}),
        (RobotState, {"stamp": INF}),
        (RobotState, {"seq": SEQ_LIMIT}),
        (RobotState, {"raw_seq": [-2, 0]}),
        (RobotState, {"safety_mode": True}),
        (RawWrench, {"sensor": "TOOL"}),
        (CompensatedWrench, {"force_peak": -1e-300}),
    ],
)
def test_quick_path_is_as_strict_at_the_edges(model: type[Message], change: dict[str, Any]) -> None:
    payload = _pack(dict(VALID[model], **change))
    assert _quick_path(payload, model) is None
    assert isinstance(_full_path(payload, model), DecodeError)


def test_quick_path_takes_integers_for_floats_as_the_model_does() -> None:
    payload = _pack(dict(VALID[RobotState], stamp=3, q=[0, 1, 2, 3, 4, 5]))
    quick = _quick_path(payload, RobotState)
    assert quick is not None and type(quick.stamp) is float
    assert quick.q == (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
    _agree(payload, RobotState)


@settings(max_examples=500)
@given(messages)
def test_quick_path_equals_the_model_on_valid_messages(msg: Message) -> None:
    payload = encode(msg)
    if type(msg) in HOT_MODELS:
        assert _quick_path(payload, type(msg)) == msg
        _agree(payload, type(msg))


@settings(max_examples=1000, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_documents())
def test_fuzz_quick_path_never_laxer(case: tuple[type[Message], dict[str, Any], str, str]) -> None:
    model, document, _, _ = case
    if model in HOT_MODELS:
        _agree(_pack(document), model)


@settings(max_examples=500, suppress_health_check=[HealthCheck.too_slow])
@given(string_keyed_objects, st.sampled_from(HOT_MODELS))
def test_fuzz_quick_path_on_arbitrary_maps(document: Any, model: type[Message]) -> None:
    _agree(_pack(document), model)


@settings(max_examples=300)
@given(messages)
def test_encode_is_msgpacks_own_bytes(msg: Message) -> None:
    assert encode(msg) == msgpack.packb(msg.__dict__, use_bin_type=True)


def test_a_message_built_by_its_producer_is_the_validated_one_with_its_defaults() -> None:
    fields = {
        "stamp": 1.5,
        "seq": 3,
        "sensor": Sensor.TOOL,
        "wrench": (1.0, 2.0, 3.0, 0.1, 0.2, 0.3),
    }
    msg = built(RawWrench, **fields)
    assert msg == RawWrench(**fields)
    assert msg.schema_version == SCHEMA_VERSION and msg.saturated is False
    assert decode(encode(msg), RawWrench) == msg
    with pytest.raises(ParameterError, match=r"missing \['wrench'\]"):
        built(RawWrench, stamp=1.5, seq=3, sensor=Sensor.TOOL)
    with pytest.raises(ParameterError, match=r"unknown \['colour'\]"):
        built(RawWrench, **fields, colour="red")

"""Which message class each comanip key carries, for the schema of a recording's channel.

A key is ``comanip/<robot>/<rest>``; the robot chunk may be any name, so a recording of robot
``arm2`` gets the same schemas. A key this table does not know (another project's, a future
one) is recorded without a schema (schema id 0 in MCAP), its payload still as sent.
"""

from __future__ import annotations

import json
from typing import Final

from comanip.keys import ROOT, Sensor, Service
from comanip.messages import (
    CompensatedWrench,
    FaultStatus,
    JointVelocityCommand,
    Message,
    RawWrench,
    RobotState,
    SafetyCommand,
)

from ..sim.control import SimRun, SimStatus
from ..sim.truth import SimTruth

MESSAGE_ENCODING: Final = "msgpack"
"""The ``message_encoding`` of every channel: the payload as comanip.codec wrote it."""

SCHEMA_ENCODING: Final = "jsonschema"
"""The ``encoding`` of every schema: pydantic's ``model_json_schema`` of the message class."""

_FIXED: Final[dict[str, type[Message]]] = {
    "robot/state": RobotState,
    "robot/command_sent": JointVelocityCommand,
    "cmd/joint_velocity": JointVelocityCommand,
    "safety/command": SafetyCommand,
    "sim/truth": SimTruth,
    "sim/run": SimRun,
    "sim/status": SimStatus,
}
_SENSORS: Final = frozenset(s.value for s in Sensor)
_SERVICES: Final = frozenset(s.value for s in Service)


def model_for_key(key: str) -> type[Message] | None:
    """The message class published on ``key``, or None for a key comanip does not define.

    Example:
        >>> model_for_key("comanip/ur5/ft/tool/raw").__name__
        'RawWrench'
    """
    parts = key.split("/")
    if len(parts) < 3 or parts[0] != ROOT:
        return None
    rest = parts[2:]
    fixed = _FIXED.get("/".join(rest))
    if fixed is not None:
        return fixed
    if len(rest) == 3 and rest[0] == "ft" and rest[1] in _SENSORS:
        wrenches: dict[str, type[Message]] = {"raw": RawWrench, "wrench": CompensatedWrench}
        return wrenches.get(rest[2])
    if len(rest) == 2 and rest[0] == "fault" and rest[1] in _SERVICES:
        return FaultStatus
    return None


def schema_bytes(model: type[Message]) -> bytes:
    """The JSON schema of ``model`` as UTF-8 bytes, keys sorted (the same class gives the same
    bytes, so one schema record serves every channel of that class)."""
    return json.dumps(model.model_json_schema(), sort_keys=True).encode()

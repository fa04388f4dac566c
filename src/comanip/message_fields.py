"""The field types of the messages: the schema version, numbers that must be finite, ``seq``,
fault codes, the robot's and safety's modes as the UR reports them, the sensor's name.
:mod:`comanip.messages` builds the messages from them.
"""

from __future__ import annotations

import math
from enum import IntEnum, StrEnum
from typing import Annotated, Any, Final

from pydantic import (
    AllowInfNan,
    BeforeValidator,
    Field,
    Strict,
    StringConstraints,
)
from pydantic_core import PydanticCustomError

from comanip.keys import Sensor

SCHEMA_VERSION: Final = 1
"""Version of the message schema this build reads and writes."""

SEQ_LIMIT: Final = 2**63
"""``seq`` is in ``[0, SEQ_LIMIT)`` so that it fits a signed 64-bit integer in any client."""

NORMAL_UNIT_TOLERANCE: Final = 1e-6
"""Allowed deviation of ``|normal|`` from 1 (a float64 normalisation is off by ~1e-16)."""

MAX_FAULTS: Final = 32
"""Most fault codes one :class:`SafetyCommand` may carry."""

FAULT_CODE_PATTERN: Final = r"^[a-z][a-z0-9_]{0,63}$"
"""A fault code is a snake_case identifier of at most 64 characters."""

FiniteFloat = Annotated[float, Strict(), AllowInfNan(False)]
"""A finite float; integers are accepted and converted, bools and strings are not."""

NonNegativeFloat = Annotated[FiniteFloat, Field(ge=0.0)]
PositiveFloat = Annotated[FiniteFloat, Field(gt=0.0)]
UnitInterval = Annotated[FiniteFloat, Field(ge=0.0, le=1.0)]
Angle = Annotated[FiniteFloat, Field(ge=0.0, le=math.pi)]

Vec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]
"""Three finite floats (a list, tuple or (3,) array on input; a tuple once validated)."""

Vec6 = tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat]
"""Six finite floats: joint vectors, wrenches [f; τ], twists [v; ω], poses."""

Weights6 = tuple[UnitInterval, UnitInterval, UnitInterval, UnitInterval, UnitInterval, UnitInterval]
"""Six weights, each in [0, 1]: the diagonal of W (Eq. 33)."""

Seq = Annotated[int, Strict(), Field(ge=0, lt=SEQ_LIMIT)]
RawSeq = Annotated[int, Strict(), Field(ge=-1, lt=SEQ_LIMIT)]
SchemaVersion = Annotated[int, Strict(), Field(ge=SCHEMA_VERSION, le=SCHEMA_VERSION)]
FaultCodeText = Annotated[str, Strict(), StringConstraints(pattern=FAULT_CODE_PATTERN)]
EdgeLimitName = Annotated[str, Strict(), StringConstraints(pattern=r"^[a-z][a-z0-9_]{0,31}$")]


def _exact_int(value: Any) -> Any:
    """Reject everything but an ``int`` (or an IntEnum member) before enum lookup.

    Pydantic's lax enum validation would take ``7.0``, ``"7"`` or ``True`` for code 7.
    """
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    raise PydanticCustomError("int_type", "Input should be an integer code")


def _exact_str(value: Any) -> Any:
    """Reject everything but a ``str`` before enum lookup (lax mode would take bytes)."""
    if isinstance(value, str):
        return value
    raise PydanticCustomError("string_type", "Input should be a string")


class RobotMode(IntEnum):
    """Robot mode, with the integer codes of ur_rtde ``RTDEReceiveInterface.getRobotMode``."""

    NO_CONTROLLER = -1
    DISCONNECTED = 0
    CONFIRM_SAFETY = 1
    BOOTING = 2
    POWER_OFF = 3
    POWER_ON = 4
    IDLE = 5
    BACKDRIVE = 6
    RUNNING = 7
    UPDATING_FIRMWARE = 8


class SafetyMode(IntEnum):
    """Safety mode, with the integer codes of ur_rtde ``RTDEReceiveInterface.getSafetyMode``."""

    NORMAL = 1
    REDUCED = 2
    PROTECTIVE_STOP = 3
    RECOVERY = 4
    SAFEGUARD_STOP = 5
    SYSTEM_EMERGENCY_STOP = 6
    ROBOT_EMERGENCY_STOP = 7
    VIOLATION = 8
    FAULT = 9
    VALIDATE_JOINT_ID = 10
    UNDEFINED_SAFETY_MODE = 11
    AUTOMATIC_MODE_SAFEGUARD_STOP = 12
    SYSTEM_THREE_POSITION_ENABLING_STOP = 13


MOVABLE_SAFETY_MODES: Final = frozenset({SafetyMode.NORMAL, SafetyMode.REDUCED})
"""Safety modes in which the UR controller executes motion commands."""


class FaultCode(StrEnum):
    """Fault codes used across the services; producers may send other snake_case codes."""

    STATE_STALE = "state_stale"
    """The newest robot state is older than the allowed input age."""

    WRENCH_STALE = "wrench_stale"
    """The newest compensated wrench is older than the allowed input age."""

    FT_SATURATED = "ft_saturated"
    """A force/torque reading exceeds the fault fraction of the sensor range."""

    ROBOT_NOT_RUNNING = "robot_not_running"
    """The robot is not in RUNNING mode with a NORMAL or REDUCED safety mode."""

    BAD_PAYLOAD = "bad_payload"
    """Inputs arrive that fail to decode."""


RobotModeField = Annotated[RobotMode, BeforeValidator(_exact_int)]
SafetyModeField = Annotated[SafetyMode, BeforeValidator(_exact_int)]
SensorField = Annotated[Sensor, BeforeValidator(_exact_str)]

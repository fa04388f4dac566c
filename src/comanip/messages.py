"""The messages the comanip services exchange, as frozen pydantic models.

Every message carries ``schema_version``, ``stamp`` (the source's clock, in s) and ``seq`` (per
publisher, +1 a message). Vectors are fixed-length tuples of finite floats, in the library's
conventions (``comanip/__init__.py``): a wrench is ``[f; τ]`` in [N, N·m], a twist ``[v; ω]`` in
[m/s, rad/s]. Models validate on construction and reject unknown fields, so a message that exists
is a valid one. :mod:`comanip.codec` turns them into msgpack maps and back; the field reference is
``docs/interfaces.md``.

Construction accepts numpy arrays for vector fields; :meth:`Message.array` gives one back::

    state = RobotState(
        stamp=0.0, seq=0, q=np.zeros(6), qd=np.zeros(6),
        robot_mode=RobotMode.RUNNING, safety_mode=SafetyMode.NORMAL, period=0.008,
    )
    q = state.array("q")  # (6,) float64
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Final

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    StringConstraints,
    model_validator,
)
from pydantic_core import PydanticCustomError

from comanip._typing import FloatArray
from comanip.errors import ParameterError
from comanip.keys import Sensor
from comanip.message_fields import (
    MAX_FAULTS,
    MOVABLE_SAFETY_MODES,
    NORMAL_UNIT_TOLERANCE,
    SCHEMA_VERSION,
    Angle,
    EdgeLimitName,
    FaultCodeText,
    FiniteFloat,
    NonNegativeFloat,
    PositiveFloat,
    RawSeq,
    RobotMode,
    RobotModeField,
    SafetyModeField,
    SchemaVersion,
    SensorField,
    Seq,
    UnitInterval,
    Vec3,
    Vec6,
    Weights6,
)


class Message(BaseModel):
    """Fields and behaviour shared by every comanip message."""

    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=False)

    VECTOR_FIELDS: ClassVar[frozenset[str]] = frozenset()
    """Names of the fields that hold fixed-length float vectors (for :meth:`array`)."""

    schema_version: SchemaVersion = Field(
        default=SCHEMA_VERSION,
        description="Schema version of the message; only SCHEMA_VERSION is accepted.",
    )
    stamp: NonNegativeFloat = Field(
        description="Time the data was sampled, on the source's clock, in [s].",
    )
    seq: Seq = Field(
        description="Per-publisher message counter, +1 a message, in [0, 2**63).",
    )

    def array(self, name: str) -> FloatArray:
        """Return a vector field as a fresh float64 numpy array.

        Args:
            name: A name in ``VECTOR_FIELDS``, e.g. ``"q"``.

        Returns:
            The field's values, shape ``(n,)``.

        Raises:
            ParameterError: If ``name`` is not a vector field of this message, or the optional
                field is None.
        """
        if name not in self.VECTOR_FIELDS:
            valid = ", ".join(sorted(self.VECTOR_FIELDS))
            raise ParameterError(
                f"{type(self).__name__}.{name}: not a vector field (valid: {valid})"
            )
        value = getattr(self, name)
        if value is None:
            raise ParameterError(f"{type(self).__name__}.{name}: is None in this message")
        return np.array(value, dtype=np.float64)


class RobotState(Message):
    """State of the arm, published by ``sim`` or ``ur_bridge`` once a robot control period."""

    VECTOR_FIELDS: ClassVar[frozenset[str]] = frozenset({"q", "qd", "tcp_pose", "tcp_force"})

    q: Vec6 = Field(description="Joint positions, shoulder_pan to wrist_3, in [rad].")
    qd: Vec6 = Field(description="Joint velocities (measured), in [rad/s].")
    robot_mode: RobotModeField = Field(
        description="Robot mode, ur_rtde getRobotMode code.",
    )
    safety_mode: SafetyModeField = Field(
        description="Safety mode, ur_rtde getSafetyMode code.",
    )
    period: PositiveFloat = Field(
        description="The robot's control period in [s] (0.008 CB3, 0.002 e-Series).",
    )
    tcp_pose: Vec6 | None = Field(
        default=None,
        description=(
            "Actual TCP pose [x, y, z, rx, ry, rz] in the base frame, [m] and axis-angle [rad] "
            "(ur_rtde getActualTCPPose); None when the source does not report it."
        ),
    )
    tcp_force: Vec6 | None = Field(
        default=None,
        description=(
            "The controller's TCP wrench estimate [f; τ] in base axes, [N, N·m] "
            "(ur_rtde getActualTCPForce); None when the source does not report it."
        ),
    )
    raw_seq: tuple[RawSeq, RawSeq] | None = Field(
        default=None,
        description="seq of the newest raw sample (handle, tool) the source published before "
        "this state, −1 for none yet: in lockstep sensor_io answers the state only once it has "
        "them. None: the sensors are not the source's (the real arm).",
    )

    @property
    def can_move(self) -> bool:
        """True if the robot runs and its safety mode lets it execute motion commands."""
        return self.robot_mode == RobotMode.RUNNING and self.safety_mode in MOVABLE_SAFETY_MODES


class RawWrench(Message):
    """One reading of a 6-axis force/torque sensor, as the device gives it."""

    VECTOR_FIELDS: ClassVar[frozenset[str]] = frozenset({"wrench"})

    sensor: SensorField = Field(description='Which sensor: "handle" (S1) or "tool" (S2).')
    wrench: Vec6 = Field(
        description="Raw reading [f; τ] in the sensor frame {S1}/{S2}, [N, N·m] (Eq. 22).",
    )
    saturated: bool = Field(
        default=False,
        strict=True,
        description="True if the device flags any channel as saturated or out of range.",
    )


class CompensatedWrench(Message):
    """A wrench with offsets and tool gravity removed (Eq. 22–27), from ``sensor_io``.

    ``stamp`` is the stamp of the raw reading it was computed from. Consistency rules, checked
    on construction: ``normal`` is a unit vector, present exactly when ``in_contact`` is True;
    ``normal_held`` only with a normal; the handle sensor never reports contact.
    """

    VECTOR_FIELDS: ClassVar[frozenset[str]] = frozenset(
        {"wrench_sensor", "wrench_world", "wrench_world_rate", "normal"}
    )

    sensor: SensorField = Field(description='Which sensor: "handle" (S1) or "tool" (S2).')
    wrench_sensor: Vec6 = Field(
        description="Compensated wrench [f; τ] in the sensor frame, about its origin, filtered "
        "in that frame, [N, N·m].",
    )
    wrench_world: Vec6 = Field(
        description="The same wrench in world axes, about the same point (sensor origin).",
    )
    wrench_world_rate: Vec6 = Field(
        description=(
            "Time derivative of wrench_world from the low-pass filter's derivative state "
            "(§3.2), world axes, [N/s, N·m/s]; the D term of Eq. (17) uses it."
        ),
    )
    in_contact: bool = Field(
        strict=True,
        description="Tool sensor: the tool touches the environment. Always False for the handle.",
    )
    normal: Vec3 | None = Field(
        default=None,
        description=(
            "Contact normal n = f_t/|f_t| in world axes, unit (Eq. 28); present exactly when "
            "in_contact is True (so never for the handle), else None."
        ),
    )
    normal_held: bool = Field(
        default=False,
        strict=True,
        description=(
            "Tool sensor, in contact: the normal is one measured free of friction (sliding, or "
            "the probe's stroke) and held because the tip is within sensor_io's hold radius of "
            "where it was measured and not seen sliding; it changes only when the tip moves "
            "on. Never True without a normal."
        ),
    )
    saturated: bool = Field(
        default=False,
        strict=True,
        description="True if the raw reading was flagged saturated or exceeds the fault range.",
    )
    force_peak: NonNegativeFloat | None = Field(
        default=None,
        description=(
            "Largest |f| of the compensated, unfiltered readings since the previous state, "
            "[N]: what the contact-force ceiling checks (comanip.force_ceiling); None when no "
            "reading came in between, or from a publisher that does not report it."
        ),
    )
    state_stamp: NonNegativeFloat = Field(
        description="Stamp of the RobotState whose pose was used for compensation, in [s].",
    )

    @model_validator(mode="after")
    def _check_contact(self) -> CompensatedWrench:
        if self.sensor == Sensor.HANDLE and self.in_contact:
            raise PydanticCustomError(
                "contact_rule",
                "in_contact: must be False for the handle sensor",
                {"field": "in_contact"},
            )
        if self.in_contact and self.normal is None:
            raise PydanticCustomError(
                "contact_rule",
                "normal: required when in_contact is True",
                {"field": "normal"},
            )
        if self.normal is not None:
            if not self.in_contact:
                raise PydanticCustomError(
                    "contact_rule",
                    "normal: must be None when in_contact is False",
                    {"field": "normal"},
                )
            norm = math.hypot(*self.normal)
            if abs(norm - 1.0) > NORMAL_UNIT_TOLERANCE:
                raise PydanticCustomError(
                    "unit_vector",
                    "normal: must be a unit vector, |normal| = {norm}",
                    {"field": "normal", "norm": norm},
                )
        if self.normal_held and self.normal is None:
            raise PydanticCustomError(
                "contact_rule",
                "normal_held: must be False without a normal",
                {"field": "normal_held"},
            )
        return self


class SafetyCommand(Message):
    """Weights and reference velocity of Eq. 33–35, from ``safety``.

    The controller blends ẏ = (I − W) ẏ_r + W ẏ_fh + ẏ_fc (Eq. 34); any fault code means: hold
    still.
    """

    VECTOR_FIELDS: ClassVar[frozenset[str]] = frozenset({"W", "ydot_r"})

    W: Weights6 = Field(
        description=(
            "Diagonal of the weight matrix W (Eq. 33), each in [0, 1]; 1 = free hand guiding "
            "on that axis, 0 = follow ydot_r only."
        ),
    )
    ydot_r: Vec6 = Field(
        description="Reference velocity [v; ω] in world axes at the contact point, [m/s, rad/s].",
    )
    signed_distance: FiniteFloat | None = Field(
        default=None,
        description=(
            "Signed distance of the tool tip to the boundary of the safe region, in [m]: "
            "negative inside, positive outside; None when no region is configured."
        ),
    )
    tool_angle: Angle | None = Field(
        default=None,
        description=(
            "Angle between the tool axis and the contact normal, in [rad], in [0, π]; 0 when the "
            "tool is perpendicular to the surface; None when there is no normal (no contact)."
        ),
    )
    edge_weight: UnitInterval = Field(
        default=1.0,
        description=(
            "The workspace edge's factor w_edge in [0, 1] already in W (comanip.edges): 1 when "
            "no edge is in the way of the person's push, 0 at an edge being pushed across."
        ),
    )
    edge_limit: EdgeLimitName | None = Field(
        default=None,
        description=(
            "The limit setting edge_weight (elbow, wrist, shoulder, manipulability, "
            "joint_<i>_min/max); None when edge_weight is 1."
        ),
    )
    faults: tuple[FaultCodeText, ...] = Field(
        default=(),
        max_length=MAX_FAULTS,
        description="Active fault codes (snake_case, see FaultCode); empty when healthy.",
    )
    state_stamp: NonNegativeFloat = Field(
        description="Stamp of the RobotState this command was computed from, in [s].",
    )

    @property
    def is_faulted(self) -> bool:
        """True if any fault code is set: the controller must command zero velocity."""
        return bool(self.faults)


class JointVelocityCommand(Message):
    """Joint velocity command q̇ (Eq. 19), from ``controller`` to ``sim`` or ``ur_bridge``."""

    VECTOR_FIELDS: ClassVar[frozenset[str]] = frozenset({"qd"})

    qd: Vec6 = Field(description="Commanded joint velocities, in [rad/s].")
    state_stamp: NonNegativeFloat = Field(
        description="Stamp of the RobotState this command answers, in [s].",
    )
    state_seq: Seq = Field(description="seq of the RobotState this command answers.")


MAX_INPUTS: Final = 16
"""Most inputs one :class:`FaultStatus` reports the age of."""

InputName = Annotated[str, Strict(), StringConstraints(pattern=r"^[a-z][a-z0-9_]{0,31}$")]


class FaultStatus(Message):
    """A service's latched faults and health, on ``…/fault/<service>`` twice a second and at
    once whenever its faults change (``docs/interfaces.md``: faults and reset).

    A latched fault holds until an explicit reset (``comanip reset``), also across a restart of
    the service; while any live service reports a fault, the controller commands zero and the
    robot side (sim, ur_bridge) stops.
    """

    VECTOR_FIELDS: ClassVar[frozenset[str]] = frozenset()

    service: Annotated[str, Strict(), StringConstraints(pattern=r"^[a-z][a-z_]{0,31}$")] = Field(
        description='The reporting service, e.g. "controller".'
    )
    faults: tuple[FaultCodeText, ...] = Field(
        default=(),
        max_length=MAX_FAULTS,
        description="Latched fault codes (snake_case); empty when healthy.",
    )
    detail: Annotated[str, Strict(), StringConstraints(max_length=300)] = Field(
        default="", description="What latched the first fault, for people; empty when healthy."
    )
    input_ages: dict[InputName, NonNegativeFloat] = Field(
        default_factory=dict,
        max_length=MAX_INPUTS,
        description="Age of each input's newest message on the service's monotonic clock, [s]; "
        "an input never received is absent.",
    )
    rate_hz: NonNegativeFloat = Field(
        default=0.0, description="Messages the service published per second lately, [Hz]."
    )
    armed: bool | None = Field(
        default=None,
        strict=True,
        description="Whether the service does its part in moving the arm: sensor_io has "
        "identified parameters and publishes wrenches, safety publishes W and ẏ_r, the "
        "controller commands the arm. None: the service does not arm (sim, ur_bridge).",
    )
    unarmed_reason: Annotated[str, Strict(), StringConstraints(max_length=300)] = Field(
        default="",
        description="Why the service is not armed and what arms it, for people; empty when "
        "armed or when it does not arm.",
    )


MESSAGE_TYPES: Final[tuple[type[Message], ...]] = (
    RobotState,
    RawWrench,
    CompensatedWrench,
    SafetyCommand,
    JointVelocityCommand,
    FaultStatus,
)
"""Every message model, for documentation and tests."""

"""The Zenoh key expressions of comanip, in one place.

Every key lives under ``comanip/<robot>`` (default robot ``ur5``), so several robots can share one
Zenoh network. The table of keys, publishers and message types is in ``docs/interfaces.md``.

Example:
    >>> keys = Keys()
    >>> keys.robot_state
    'comanip/ur5/robot/state'
    >>> keys.ft_wrench(Sensor.TOOL)
    'comanip/ur5/ft/tool/wrench'
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Final

from comanip.errors import ParameterError

ROOT: Final = "comanip"
"""First chunk of every comanip key expression."""

DEFAULT_ROBOT: Final = "ur5"
"""Robot name used when none is given."""

_FORBIDDEN_CHUNK_CHARS: Final = frozenset("/*$?#")
"""Characters Zenoh reserves in key expressions (separator, wildcards, DSL, query, fragment)."""


class Sensor(StrEnum):
    """The two force/torque sensors of the end structure (Fig. 1)."""

    HANDLE = "handle"
    """Sensor I, {S1}: measures the operator's force f_h on the handle."""

    TOOL = "tool"
    """Sensor II, {S2}: measures the contact force f_c behind the tool spring."""


class Service(StrEnum):
    """The comanip services, as they name themselves in ``alive``/``config``/``fault`` keys."""

    SIM = "sim"
    UR_BRIDGE = "ur_bridge"
    SENSOR_IO = "sensor_io"
    SAFETY = "safety"
    CONTROLLER = "controller"


def validate_chunk(value: str, name: str) -> str:
    """Return ``value`` if it is a valid single, literal Zenoh key chunk, else raise.

    A chunk is the text between two ``/``: it must be non-empty and contain no ``/``, no
    wildcard or DSL character (``*``, ``$``), no ``?`` or ``#`` and no whitespace.

    Args:
        value: The candidate chunk.
        name: What the chunk is (``"robot"``...), used in the error message.

    Raises:
        ParameterError: If ``value`` is not a string or not a valid literal chunk.
    """
    if not isinstance(value, str):
        raise ParameterError(f"{name}: must be a string, got {type(value).__name__}")
    if not value:
        raise ParameterError(f"{name}: must be a non-empty key chunk")
    bad = sorted({c for c in value if c in _FORBIDDEN_CHUNK_CHARS or c.isspace()})
    if bad:
        raise ParameterError(
            f"{name}: {value!r} is not a literal Zenoh key chunk (contains {bad!r}; "
            "'/', '*', '$', '?', '#' and whitespace are not allowed)"
        )
    return value


def _sensor(sensor: Sensor | str) -> Sensor:
    try:
        return Sensor(sensor)
    except ValueError:
        valid = ", ".join(repr(s.value) for s in Sensor)
        raise ParameterError(f"sensor: {sensor!r} is not one of {valid}") from None


def _service(service: Service | str) -> Service:
    try:
        return Service(service)
    except ValueError:
        valid = ", ".join(repr(s.value) for s in Service)
        raise ParameterError(f"service: {service!r} is not one of {valid}") from None


@dataclass(frozen=True)
class Keys:
    """The key expressions of one robot.

    Attributes:
        robot: Robot name, the second chunk of every key; a literal Zenoh chunk.
    """

    robot: str = DEFAULT_ROBOT

    def __post_init__(self) -> None:
        validate_chunk(self.robot, "robot")

    @property
    def prefix(self) -> str:
        """``comanip/<robot>``: the common prefix of every key of this robot."""
        return f"{ROOT}/{self.robot}"

    @property
    def robot_state(self) -> str:
        """``…/robot/state``: :class:`~comanip.messages.RobotState` from sim or ur_bridge."""
        return f"{self.prefix}/robot/state"

    def ft_raw(self, sensor: Sensor | str) -> str:
        """``…/ft/<sensor>/raw``: :class:`~comanip.messages.RawWrench` of one sensor.

        Raises:
            ParameterError: If ``sensor`` is not ``"handle"`` or ``"tool"``.
        """
        return f"{self.prefix}/ft/{_sensor(sensor).value}/raw"

    def ft_wrench(self, sensor: Sensor | str) -> str:
        """``…/ft/<sensor>/wrench``: :class:`~comanip.messages.CompensatedWrench` from sensor_io.

        Raises:
            ParameterError: If ``sensor`` is not ``"handle"`` or ``"tool"``.
        """
        return f"{self.prefix}/ft/{_sensor(sensor).value}/wrench"

    @property
    def safety_command(self) -> str:
        """``…/safety/command``: :class:`~comanip.messages.SafetyCommand` from safety."""
        return f"{self.prefix}/safety/command"

    @property
    def joint_velocity_cmd(self) -> str:
        """``…/cmd/joint_velocity``: :class:`~comanip.messages.JointVelocityCommand`."""
        return f"{self.prefix}/cmd/joint_velocity"

    def alive(self, service: Service | str) -> str:
        """``…/alive/<service>``: the Zenoh liveliness token of one service.

        Raises:
            ParameterError: If ``service`` is not a :class:`Service`.
        """
        return f"{self.prefix}/alive/{_service(service).value}"

    @property
    def alive_all(self) -> str:
        """``…/alive/*``: matches the liveliness token of every service of this robot."""
        return f"{self.prefix}/alive/*"

    def config(self, service: Service | str) -> str:
        """``…/config/<service>``: queryable answering with the settings in force.

        Raises:
            ParameterError: If ``service`` is not a :class:`Service`.
        """
        return f"{self.prefix}/config/{_service(service).value}"

    def fault(self, service: Service | str) -> str:
        """``…/fault/<service>``: one service's latched faults, a
        :class:`~comanip.messages.FaultStatus` (docs/faults.md).

        Raises:
            ParameterError: If ``service`` is not a :class:`Service`.
        """
        return f"{self.prefix}/fault/{_service(service).value}"

    @property
    def fault_all(self) -> str:
        """``…/fault/*``: matches the fault key of every service of this robot."""
        return f"{self.prefix}/fault/*"

    @property
    def reset(self) -> str:
        """``…/reset``: the operator's reset query (``comanip reset``); each service answers."""
        return f"{self.prefix}/reset"

    @property
    def joint_velocity_sent(self) -> str:
        """``…/robot/command_sent``: :class:`~comanip.messages.JointVelocityCommand` from
        ur_bridge: the joint velocity it actually sent to the robot (after its clamping; zero
        for a ``speedStop``)."""
        return f"{self.prefix}/robot/command_sent"

    @property
    def sim_truth(self) -> str:
        """``…/sim/truth``: the sim's ground truth each tick, for experiments only."""
        return f"{self.prefix}/sim/truth"

    @property
    def sim_run(self) -> str:
        """``…/sim/run``: a lockstep sim waiting for this message starts its run."""
        return f"{self.prefix}/sim/run"

    @property
    def sim_status(self) -> str:
        """``…/sim/status``: the sim's run status (running, done, failed)."""
        return f"{self.prefix}/sim/status"

"""ur_bridge as a Zenoh service: the real UR5 through ur_rtde, on the sim's keys.

Publishes :class:`~comanip.messages.RobotState` on ``keys.robot_state`` every robot period and
what it sent to the arm on ``keys.joint_velocity_sent``; consumes
:class:`~comanip.messages.JointVelocityCommand` on ``keys.joint_velocity_cmd``. The rules it
enforces are in :mod:`.core`, the loop in :mod:`.loop`. Realtime only.

Like the sim it follows latched faults (:class:`~comanip.services.runtime.FaultMonitor`): it
holds the arm while it or a live peer reports one, latches ``command_lost`` when commands stop
while it publishes states, and ``peer_lost_<service>`` when a service in ``watch`` disappears.

Run: ``python -m comanip.services.ur_bridge --config ur_bridge.toml``.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path
from typing import Final, Literal, Protocol, Self

import zenoh
from pydantic import Field, field_validator, model_validator

from comanip.keys import Keys, Service
from comanip.messages import JointVelocityCommand

from ..runtime import FaultMonitor, Node, ServiceSettings, run_service, service_settings_config
from .core import BridgeConfig, BridgeLogic, CommandLossWatch
from .fake import FakeRobot
from .loop import BridgeLoop, LatestCommand, LoopConfig, PeriodHooks, shut_down, stop_arm
from .rtde import RobotInterface, UrRtdeInterface

DEFAULT_RATE_HZ: Final = 500.0
"""The robot's rate when ``robot_rate_hz`` is not set: an e-Series (a CB3 runs at 125 Hz)."""

UR_JOINT_SPEED_MAX: Final = 3.14
"""Largest joint speed ur_rtde accepts [rad/s]."""

UR_JOINT_ACCELERATION_MAX: Final = 40.0
"""Largest joint acceleration ur_rtde accepts [rad/s²] (``speedJ`` raises above it)."""

log = logging.getLogger("comanip.ur_bridge")


class UrBridgeSettings(ServiceSettings):
    """Settings of ur_bridge (environment prefix ``COMANIP_UR_BRIDGE_``)."""

    model_config = service_settings_config(Service.UR_BRIDGE)

    host: str | None = Field(
        None,
        min_length=1,
        description="The robot's IP or host name; required with backend rtde (no default: "
        "ur_rtde skips its remote-control check for URSim's 192.168.56.101 and localhost).",
    )
    backend: Literal["rtde", "fake"] = Field(
        "rtde", description="rtde: the arm through ur_rtde; fake: the FakeRobot test double."
    )
    watchdog_hz: float = Field(
        50.0, ge=50.0, description="RTDE watchdog minimum frequency [Hz] (setWatchdog)."
    )
    command_timeout_periods: float = Field(
        3.0, gt=0.0, description="A command older than this many robot periods stops the arm."
    )
    acceleration: float = Field(
        2.0,
        gt=0.0,
        le=UR_JOINT_ACCELERATION_MAX,
        description="Joint acceleration limit and speedJ acceleration [rad/s²].",
    )
    stop_deceleration: float = Field(
        2.0,
        gt=0.0,
        le=UR_JOINT_ACCELERATION_MAX,
        description="speedStop deceleration of the leading joint [rad/s²].",
    )
    max_joint_speed: float = Field(
        1.0, gt=0.0, le=UR_JOINT_SPEED_MAX, description="Joint speed limit [rad/s]."
    )
    reconnect_interval_s: float = Field(
        1.0, gt=0.0, description="Time between reconnection attempts [s]."
    )
    fake_log: Path | None = Field(
        None, description="backend fake: JSON-lines file the FakeRobot writes every call to."
    )
    watch: tuple[str, ...] = Field(
        (),
        description="Services whose lost liveliness (once seen alive) latches "
        "peer_lost_<service>. None by default: command_lost latches when the controller dies "
        "and the controller latches the loss of sensor_io and safety; a peer_lost code stays "
        "until that service is back, which would block `comanip calibrate` (docs/faults.md).",
    )
    command_loss_fault_s: float = Field(
        0.1,
        gt=0.0,
        description="Commands silent this long [s] while the bridge publishes states latch "
        "command_lost (at least command_timeout_periods; shorter gaps only stop the arm).",
    )

    @field_validator("watch")
    @classmethod
    def _check_watch(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        services = {s.value for s in Service} - {Service.UR_BRIDGE.value, Service.SIM.value}
        unknown = sorted(set(value) - services)
        if unknown:
            raise ValueError(f"unknown services {unknown}; choose from {sorted(services)}")
        return value

    @property
    def rate_hz(self) -> float:
        """The robot's control rate [Hz]: ``robot_rate_hz``, or 500 (e-Series)."""
        return self.robot_rate_hz if self.robot_rate_hz is not None else DEFAULT_RATE_HZ

    @model_validator(mode="after")
    def _check_bridge(self) -> Self:
        if self.backend == "rtde" and self.host is None:
            raise ValueError("host: set the robot's address (docs/real-robot.md) for backend rtde")
        if self.mode != "realtime":
            raise ValueError("mode: ur_bridge runs in realtime only (the arm sets the clock)")
        if self.watchdog_hz > self.rate_hz / 2.0:
            raise ValueError(
                f"watchdog_hz: {self.watchdog_hz} Hz leaves no slack at a robot rate of "
                f"{self.rate_hz} Hz (the bridge kicks once a period): at most rate / 2"
            )
        return self

    def bridge_config(self) -> BridgeConfig:
        """The limits of :class:`~.core.BridgeLogic`."""
        return BridgeConfig(
            period=1.0 / self.rate_hz,
            command_timeout_periods=self.command_timeout_periods,
            max_joint_speed=self.max_joint_speed,
            acceleration=self.acceleration,
        )

    def command_loss(self) -> CommandLossWatch:
        """When commands count as lost: after ``command_loss_fault_s``, never sooner than the
        stop (``command_timeout_periods``)."""
        timeout = self.command_timeout_periods / self.rate_hz
        return CommandLossWatch(max(self.command_loss_fault_s, timeout))

    def loop_config(self) -> LoopConfig:
        """The settings of :class:`~.loop.BridgeLoop`."""
        return LoopConfig(
            watchdog_hz=self.watchdog_hz,
            acceleration=self.acceleration,
            stop_deceleration=self.stop_deceleration,
            reconnect_interval_s=self.reconnect_interval_s,
        )


def connect_robot(settings: UrBridgeSettings) -> RobotInterface:
    """The arm the settings name: ur_rtde at ``host``, or a :class:`FakeRobot`.

    Raises:
        RobotUnavailableError: ur_rtde is missing or the robot does not answer.
    """
    if settings.backend == "fake":
        return FakeRobot(settings.rate_hz, log_path=settings.fake_log, keep_calls=False)
    log.info("connecting to the UR at %s (%.0f Hz)", settings.host, settings.rate_hz)
    assert settings.host is not None  # the settings' validator requires it for rtde
    return UrRtdeInterface(settings.host, settings.rate_hz)


class BridgeHost(Protocol):
    """What runs the bridge with other services in its process (the composed deployment)."""

    @property
    def lock(self) -> threading.RLock:
        """The one lock of every node in the process."""
        ...

    def bridge_hooks(self, commands: LatestCommand) -> PeriodHooks:
        """Each period's state through the hosted services, their command into ``commands``."""
        ...


def main(
    conf: zenoh.Config,
    settings: UrBridgeSettings,
    stop: threading.Event,
    robot: RobotInterface | None = None,
) -> None:
    """Run the bridge until ``stop``; the arm is stopped and disconnected on every exit.

    Args:
        conf: Zenoh configuration.
        settings: The bridge's settings.
        stop: Set to end the service.
        robot: An already connected arm (tests pass a :class:`FakeRobot`); None: connect as
            ``settings.backend`` says.
    """
    with zenoh.open(conf) as session:
        serve(session, settings, stop, robot)


def serve(
    session: zenoh.Session,
    settings: UrBridgeSettings,
    stop: threading.Event,
    robot: RobotInterface | None = None,
    host: BridgeHost | None = None,
) -> None:
    """Run the bridge on ``session`` until ``stop``, alone or hosting services (``host``); the
    arm is stopped and disconnected on every exit."""
    keys = Keys(settings.robot)
    logic = BridgeLogic(settings.bridge_config())
    if robot is None:
        robot = connect_robot(settings)
    stopped = False
    observers = host is not None
    try:
        with Node(
            session, keys, Service.UR_BRIDGE, settings, lock=host.lock if host else None
        ) as node:
            commands = LatestCommand()

            def on_reset(cleared: tuple[str, ...]) -> None:
                # A person reset command_lost: the commands before it are history. Forget
                # them, so that nothing is "lost" again until commands flow anew (as at start:
                # `comanip calibrate` after the stack, or a controller started later).
                if "command_lost" in cleared:
                    commands.forget()

            with FaultMonitor(
                session,
                node,
                Service.UR_BRIDGE,
                settings.fault_file,
                watch=settings.watch,
                on_reset=on_reset,
            ) as faults:
                loop = BridgeLoop(
                    robot,
                    logic,
                    settings.loop_config(),
                    node.lock,
                    commands,
                    state_pub=node.publisher(keys.robot_state, observers=observers),
                    sent_pub=node.publisher(keys.joint_velocity_sent, observers=observers),
                    faults=faults,
                    command_loss=settings.command_loss(),
                    hooks=host.bridge_hooks(commands) if host is not None else None,
                )
                node.subscribe(keys.joint_velocity_cmd, JointVelocityCommand, commands.on_command)
                node.announce()
                try:
                    loop.run(stop)
                finally:
                    # Stop the arm before closing the session, which may take a while.
                    log.info("stopping the arm")
                    stopped = stop_arm(robot, settings.stop_deceleration)
    finally:
        shut_down(robot, settings.stop_deceleration, stopped=stopped)


if __name__ == "__main__":
    run_service(UrBridgeSettings, Service.UR_BRIDGE, main)

"""controller as a Zenoh service: Eq. 34 + DLS, a joint-velocity command each tick.

It publishes nothing until it is armed (:mod:`.arming`): every input has arrived once and no
other publisher commands the arm. Its status says whether it is armed and why not.

Run: ``python -m comanip.services.controller --config controller.toml``.
"""

from __future__ import annotations

import threading
import time

import zenoh
from pydantic import Field

from comanip.keys import Service

from ..runtime import (
    Node,
    ServiceSettings,
    run_service,
    service_settings_config,
)
from ..runtime.component_process import Deliver, run_component
from .component import CEILING_FAULT, ControllerComponent, unarmed_reason
from .core import ControllerConfig


class ControllerSettings(ServiceSettings):
    """Settings of the controller service (environment prefix ``COMANIP_CONTROLLER_``)."""

    model_config = service_settings_config(Service.CONTROLLER)

    control: ControllerConfig = Field(
        default_factory=ControllerConfig, description="Gains, limits, setpoint, tool."
    )
    input_loss_fault_s: float = Field(
        0.1,
        ge=0.0,
        description="Realtime: an input that had arrived and is older than this [s] (and than "
        "the 3-period hold deadline) latches input_lost_<name>; a shorter gap only holds.",
    )
    arm_quiet_s: float = Field(
        0.5,
        gt=0.0,
        description="The controller arms only after no other publisher's joint-velocity "
        "command (comanip calibrate --connect) arrived for this long [s]; in realtime also "
        "this long after its start.",
    )


class _ForeignCommands:
    """Listens on the command key until the controller arms: while it is not armed, anything
    there is another publisher's (this controller sends nothing), and the arming gate waits
    for quiet. Not decoded, so that listening costs little (even a flood of payloads that would
    not decode keeps it from arming: fails safe). Once armed the commands there are its own,
    and the listener goes, so a flood on the key costs the controller nothing."""

    def __init__(self, session: zenoh.Session, node: Node, component: ControllerComponent) -> None:
        self._session, self._node, self._component = session, node, component
        self._listener: zenoh.Subscriber[None] | None = None

    def start(self, deliver: Deliver) -> None:
        del deliver

        def on_command(sample: zenoh.Sample) -> None:
            t_receive = time.monotonic()
            del sample
            with self._node.lock:
                self._component.foreign_command(t_receive)

        key = self._node.keys.joint_velocity_cmd
        self._listener = self._session.declare_subscriber(key, on_command)

    def poll(self) -> None:
        if self._component.armed:
            self.close()

    def close(self) -> None:
        listener, self._listener = self._listener, None
        if listener is not None:
            listener.undeclare()  # type: ignore[no-untyped-call]


def main(conf: zenoh.Config, settings: ControllerSettings, stop: threading.Event) -> None:
    component = ControllerComponent(
        settings.control.model_copy(update={"clock": settings.mode}),
        settings.input_loss_fault_s,
        settings.arm_quiet_s,
    )
    run_component(
        conf,
        settings,
        component,
        stop,
        extras=lambda session, node: _ForeignCommands(session, node, component),
    )


__all__ = ["CEILING_FAULT", "ControllerSettings", "main", "unarmed_reason"]

if __name__ == "__main__":
    run_service(ControllerSettings, Service.CONTROLLER, main)

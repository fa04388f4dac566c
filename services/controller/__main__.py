"""controller as a Zenoh service: Eq. 34 + DLS, a joint-velocity command each tick.

It publishes nothing until it is armed (:mod:`.arming`): every input has arrived once and no
other publisher commands the arm. Its status says whether it is armed and why not.

Run: ``python -m comanip.services.controller --config controller.toml``.
"""

from __future__ import annotations

import threading

import zenoh
from pydantic import Field

from comanip.keys import Service

from ..runtime import (
    ServiceSettings,
    run_service,
    service_settings_config,
)
from ..runtime.component_process import run_component
from .component import CEILING_FAULT, ControllerComponent, unarmed_reason
from .core import ControllerConfig
from .foreign_commands import ForeignCommands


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
        extras=lambda session, node: ForeignCommands(session, node, component),
    )


__all__ = ["CEILING_FAULT", "ControllerSettings", "main", "unarmed_reason"]

if __name__ == "__main__":
    run_service(ControllerSettings, Service.CONTROLLER, main)

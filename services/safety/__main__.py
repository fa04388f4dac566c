"""safety as a Zenoh service: state and tool wrench in, W and ẏ_r out (Eq. 33).

Its status says it is armed once it has answered a state, i.e. once sensor_io publishes the
tool wrench; until then it says what it waits for.

Run: ``python -m comanip.services.safety --config safety.toml``.
"""

from __future__ import annotations

import threading

import zenoh
from pydantic import Field

from comanip.keys import Keys, Sensor, Service
from comanip.messages import CompensatedWrench, RobotState

from ..runtime import (
    FaultMonitor,
    Node,
    ServiceSettings,
    run_service,
    service_settings_config,
)
from .component import SafetyComponent
from .core import SafetyConfig


class SafetySettings(ServiceSettings):
    """Settings of the safety service (environment prefix ``COMANIP_SAFETY_``)."""

    model_config = service_settings_config(Service.SAFETY)

    safety: SafetyConfig = Field(
        default_factory=SafetyConfig, description="Region, cone, gains, tool description."
    )


def main(conf: zenoh.Config, settings: SafetySettings, stop: threading.Event) -> None:
    keys = Keys(settings.robot)
    component = SafetyComponent(settings.safety)
    with (
        zenoh.open(conf) as session,
        Node(session, keys, Service.SAFETY, settings) as node,
    ):
        faults = FaultMonitor(
            session,
            node,
            Service.SAFETY,
            settings.fault_file,
            arming=lambda: component.arming(faults),
        )
        with faults:
            command = node.publisher(keys.safety_command)

            def on_message(msg: CompensatedWrench | RobotState, t_receive: float) -> None:
                out = component.step(msg, t_receive, faults)
                if out is not None:
                    command.put(out)

            node.subscribe(keys.robot_state, RobotState, on_message)
            for sensor in Sensor:
                node.subscribe(keys.ft_wrench(sensor), CompensatedWrench, on_message)
            node.announce()
            stop.wait()


if __name__ == "__main__":
    run_service(SafetySettings, Service.SAFETY, main)

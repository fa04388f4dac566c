"""sensor_io as a Zenoh service: raw wrenches and robot state in, compensated wrenches out.

It publishes wrenches only with identified parameters (``params_file``, the file ``comanip
calibrate`` writes): it is then *armed*. A ``params_file`` that does not exist yet at start is
waited for: every ``comanip reset`` looks again, and loads it once it is there (the lab's flow:
``comanip up``, ``comanip calibrate --connect … --out FILE``, ``comanip reset``). A file that
exists but cannot be read or parsed stops the service at start, and stays unloaded (with the
reason in the status) on a reset. Once loaded, the parameters hold until the service stops.

Run: ``python -m comanip.services.sensor_io --config sensor_io.toml``.
"""

from __future__ import annotations

import threading
from pathlib import Path

import zenoh
from pydantic import Field, model_validator

from comanip.keys import Keys, Sensor, Service
from comanip.messages import RawWrench, RobotState

from ..runtime import (
    FaultMonitor,
    Node,
    ServiceSettings,
    run_service,
    service_settings_config,
)
from .component import SensorIOComponent
from .core import SensorIOConfig
from .sources import SourceSelection, make_source


class SensorIOSettings(ServiceSettings):
    """Settings of the sensor_io service (environment prefix ``COMANIP_SENSOR_IO_``)."""

    model_config = service_settings_config(Service.SENSOR_IO)

    sensors: SensorIOConfig = Field(
        default_factory=SensorIOConfig, description="Filter, thresholds, tool description."
    )
    sources: SourceSelection = Field(
        default_factory=SourceSelection,
        description="Where each sensor's raw readings come from: zenoh (the raw keys, the sim), "
        "netft (an ATI Net F/T) or ur_ft (the UR wrist sensor); docs/sensors.md.",
    )
    params_file: Path | None = Field(
        None,
        description="JSON file of identified parameters {tool: {G, r, f0, tau0, "
        "spring_compliance, mount_rotation}, handle: {...}} (comanip calibrate writes it). "
        "Missing at start: no wrench is published until a comanip reset finds it; None: none "
        "ever is.",
    )

    @model_validator(mode="after")
    def _check_source_rates(self) -> SensorIOSettings:
        self.sources.check_rate(self.sensors.sensor_rate_hz)
        return self


def main(conf: zenoh.Config, settings: SensorIOSettings, stop: threading.Event) -> None:
    keys = Keys(settings.robot)
    config = settings.sensors.model_copy(update={"clock": settings.mode})
    connect = settings.zenoh.connect
    component = SensorIOComponent(
        config, settings.params_file, connect[0] if connect else "ENDPOINT"
    )
    with zenoh.open(conf) as session, Node(session, keys, Service.SENSOR_IO, settings) as node:
        publishers = {s: node.publisher(keys.ft_wrench(s)) for s in Sensor}
        with FaultMonitor(
            session,
            node,
            Service.SENSOR_IO,
            settings.fault_file,
            on_reset=component.on_reset,
            arming=component.arming,
        ) as faults:

            def on_message(msg: RawWrench | RobotState, t_receive: float) -> None:
                for wrench in component.step(msg, t_receive, faults):
                    publishers[Sensor(wrench.sensor)].put(wrench)

            source = make_source(settings.sources, node, keys, settings.sensors.sensor_rate_hz)
            try:
                source.start(on_message)
                node.subscribe(keys.robot_state, RobotState, on_message)
                node.announce()
                stop.wait()
            finally:
                source.close()  # before the node: a device thread must not outlive it


if __name__ == "__main__":
    run_service(SensorIOSettings, Service.SENSOR_IO, main)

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

from comanip.keys import Service

from ..runtime import (
    Node,
    ServiceSettings,
    run_service,
    service_settings_config,
)
from ..runtime.component_process import Deliver, run_component
from .component import SensorIOComponent
from .config import SensorIOConfig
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


class _Sources:
    """The raw readings' sources (the raw keys, a Net F/T, the UR's wrist sensor) as the
    component's extra inputs."""

    def __init__(self, settings: SensorIOSettings, node: Node) -> None:
        rate = settings.sensors.sensor_rate_hz
        self._source = make_source(settings.sources, node, node.keys, rate)

    def start(self, deliver: Deliver) -> None:
        self._source.start(deliver)

    def poll(self) -> None:
        pass

    def close(self) -> None:
        self._source.close()


def main(conf: zenoh.Config, settings: SensorIOSettings, stop: threading.Event) -> None:
    connect = settings.zenoh.connect
    component = SensorIOComponent(
        settings.sensors.model_copy(update={"clock": settings.mode}),
        settings.params_file,
        connect[0] if connect else "ENDPOINT",
    )
    run_component(
        conf, settings, component, stop, extras=lambda _session, node: _Sources(settings, node)
    )


if __name__ == "__main__":
    run_service(SensorIOSettings, Service.SENSOR_IO, main)

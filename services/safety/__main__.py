"""safety as a Zenoh service: state and tool wrench in, W and ẏ_r out (Eq. 33).

Its status says it is armed once it has answered a state, i.e. once sensor_io publishes the
tool wrench; until then it says what it waits for.

Run: ``python -m comanip.services.safety --config safety.toml``.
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
from .component import SafetyComponent
from .core import SafetyConfig


class SafetySettings(ServiceSettings):
    """Settings of the safety service (environment prefix ``COMANIP_SAFETY_``)."""

    model_config = service_settings_config(Service.SAFETY)

    safety: SafetyConfig = Field(
        default_factory=SafetyConfig, description="Region, cone, gains, tool description."
    )


def main(conf: zenoh.Config, settings: SafetySettings, stop: threading.Event) -> None:
    run_component(conf, settings, SafetyComponent(settings.safety), stop)


if __name__ == "__main__":
    run_service(SafetySettings, Service.SAFETY, main)

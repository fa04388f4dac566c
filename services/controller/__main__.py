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

from comanip.keys import Keys, Sensor, Service
from comanip.messages import CompensatedWrench, RobotState, SafetyCommand

from ..runtime import (
    FaultMonitor,
    Node,
    ServiceSettings,
    run_service,
    service_settings_config,
)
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


def main(conf: zenoh.Config, settings: ControllerSettings, stop: threading.Event) -> None:
    keys = Keys(settings.robot)
    component = ControllerComponent(
        settings.control.model_copy(update={"clock": settings.mode}),
        settings.input_loss_fault_s,
        settings.arm_quiet_s,
    )
    with (
        zenoh.open(conf) as session,
        Node(session, keys, Service.CONTROLLER, settings) as node,
    ):
        faults = FaultMonitor(
            session,
            node,
            Service.CONTROLLER,
            settings.fault_file,
            still_faulty=component.still_faulty,
            arming=lambda: component.arming(faults),
        )
        with faults:
            command = node.publisher(keys.joint_velocity_cmd)
            armed = threading.Event()

            def on_command(sample: zenoh.Sample) -> None:
                # Not decoded, so that listening costs little: while not armed anything on the
                # key is another publisher's (this controller sends nothing), even a payload
                # that would not decode (a flood of them keeps it from arming: fails safe).
                t_receive = time.monotonic()
                del sample
                with node.lock:
                    component.foreign_command(t_receive)

            def on_message(
                msg: RobotState | CompensatedWrench | SafetyCommand, t_receive: float
            ) -> None:
                out = component.step(msg, t_receive, faults)
                if component.armed:
                    armed.set()  # the main thread stops listening to the command key
                if out is not None:
                    command.put(out)

            node.subscribe(keys.robot_state, RobotState, on_message)
            for sensor in Sensor:
                node.subscribe(keys.ft_wrench(sensor), CompensatedWrench, on_message)
            node.subscribe(keys.safety_command, SafetyCommand, on_message)
            listener = session.declare_subscriber(keys.joint_velocity_cmd, on_command)
            try:
                node.announce()
                # An event wait, woken by the arming; 0.1 s to notice a stop.
                while not (stop.is_set() or armed.wait(0.1)):
                    pass
            finally:
                # Armed (or stopping): the commands on the key are its own from now on, and a
                # flood there must not cost the controller anything.
                listener.undeclare()  # type: ignore[no-untyped-call]
            stop.wait()


__all__ = ["CEILING_FAULT", "ControllerSettings", "main", "unarmed_reason"]

if __name__ == "__main__":
    run_service(ControllerSettings, Service.CONTROLLER, main)

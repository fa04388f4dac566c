"""controller as a Zenoh service: Eq. 34 + DLS, a joint-velocity command each tick.

It publishes nothing until it is armed (:mod:`.arming`): every input has arrived once and no
other publisher commands the arm. Its status says whether it is armed and why not.

Run: ``python -m comanip.services.controller --config controller.toml``.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Final

import numpy as np
import zenoh
from pydantic import Field

from comanip.contact_loss import ContactLossDetector
from comanip.force_ceiling import ForceCeiling
from comanip.keys import Keys, Sensor, Service
from comanip.messages import (
    CompensatedWrench,
    FaultStatus,
    RobotState,
    SafetyCommand,
)

from ..runtime import (
    Arming,
    FaultMonitor,
    Node,
    ServiceSettings,
    run_service,
    service_settings_config,
)
from .arming import ArmingEvent, ArmingGate
from .core import ControllerConfig, ControllerLogic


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


ZERO: Final = (0.0,) * 6

#: The fault code of the contact-force ceiling (comanip.force_ceiling, docs/faults.md).
CEILING_FAULT: Final = "contact_force_ceiling"


def tool_force(msg: CompensatedWrench) -> float:
    """The contact force the ceiling checks [N]: the largest unfiltered reading since the
    previous state (sensor_io's ``force_peak``), or the filtered force if larger or alone."""
    filtered = math.hypot(*msg.wrench_world[:3])
    return filtered if msg.force_peak is None else max(msg.force_peak, filtered)


class InputLossDetector:
    """Which input was lost: one that had arrived and then went stale (realtime only).

    An input missing since start-up is a hold, not a fault (the stack is still coming up); one
    that stops after it was flowing (a killed or stopped service, a cut link) latches
    ``input_lost_<name>`` once it is past the 3-period hold deadline and ``latch_after_s`` (0.1 s
    by default: a scheduling hiccup of a few periods holds, a lost service latches). A gap in
    the robot states
    themselves (the robot side was stopped) latches ``input_lost_state`` when states come back.
    """

    def __init__(self, logic: ControllerLogic, latch_after_s: float) -> None:
        self._logic = logic
        self._latch_after = latch_after_s
        self._t_state = -math.inf

    def check(self, msg: object, t_receive: float, held: bool) -> tuple[str, str] | None:
        """The fault to latch after ``msg`` was taken (``held``: its answer was a hold)."""
        logic = self._logic
        if logic.config.clock != "realtime" or not isinstance(msg, RobotState):
            return None
        limit = max(self._latch_after, logic.config.stale_periods * msg.period)
        gap, self._t_state = t_receive - self._t_state, t_receive
        if math.isfinite(gap) and gap > limit:
            return "input_lost_state", f"no robot state for {gap:.3f} s (> {limit:.3f} s)"
        name = logic.last_stale_input if held else None
        if name is not None and math.isfinite(logic.t_receive[name]):
            age = t_receive - logic.t_receive[name]
            if age > limit:
                return f"input_lost_{name}", f"{name}: newest input {age:.3f} s old (> {limit} s)"
        return None

    def ages(self, now: float) -> dict[str, float]:
        ages = {k: now - t for k, t in self._logic.t_receive.items() if math.isfinite(t)}
        if math.isfinite(self._t_state):
            ages["state"] = now - self._t_state
        return ages


def _event(msg: RobotState | CompensatedWrench | SafetyCommand) -> ArmingEvent:
    if isinstance(msg, CompensatedWrench):
        return "tool" if msg.sensor == Sensor.TOOL else "handle"
    return "safety" if isinstance(msg, SafetyCommand) else "state"


def unarmed_reason(gate_reason: str, sensor_io: FaultStatus | None) -> str:
    """The gate's reason, and who holds things up when it is sensor_io (its own status says
    why, and what arms it)."""
    if sensor_io is not None and sensor_io.armed is False and gate_reason.startswith("waiting"):
        return f"{gate_reason}: sensor_io is not armed"
    return gate_reason


def main(conf: zenoh.Config, settings: ControllerSettings, stop: threading.Event) -> None:
    keys = Keys(settings.robot)
    logic = ControllerLogic(settings.control.model_copy(update={"clock": settings.mode}))
    losses = InputLossDetector(logic, settings.input_loss_fault_s)
    gate = ArmingGate(settings.arm_quiet_s, quiet_from_start=settings.mode == "realtime")
    with (
        zenoh.open(conf) as session,
        Node(session, keys, Service.CONTROLLER, settings) as node,
    ):

        def arming() -> Arming:
            decision = gate.decision
            if decision.armed:
                return Arming(True)
            return Arming(False, unarmed_reason(decision.reason, faults.peer(Service.SENSOR_IO)))

        ceiling = ForceCeiling(settings.control.ceiling_N)

        def still_faulty(code: str) -> bool:
            # The ceiling's fault stays through a reset while the force is still above it.
            return code == CEILING_FAULT and ceiling.above

        faults = FaultMonitor(
            session,
            node,
            Service.CONTROLLER,
            settings.fault_file,
            still_faulty=still_faulty,
            arming=arming,
        )
        with faults:
            command = node.publisher(keys.joint_velocity_cmd)
            contact = (
                ContactLossDetector(settings.control.setpoint_N)
                if settings.control.setpoint_N > 0.0
                else None
            )

            armed = threading.Event()

            def on_command(sample: zenoh.Sample) -> None:
                # Not decoded, so that listening costs little: while not armed anything on the
                # key is another publisher's (this controller sends nothing), even a payload
                # that would not decode (a flood of them keeps it from arming: fails safe).
                t_receive = time.monotonic()
                del sample
                with node.lock:
                    gate.update("command", t_receive)

            def on_message(
                msg: RobotState | CompensatedWrench | SafetyCommand, t_receive: float
            ) -> None:
                decision = gate.update(_event(msg), t_receive)
                if not decision.armed:
                    # Publish nothing, not even zeros: another publisher may drive the arm.
                    logic.observe(msg, t_receive)
                    losses.check(msg, t_receive, held=False)
                    faults.set_input_ages(losses.ages(t_receive))
                    return
                if decision.just_armed:
                    faults.publish()  # "armed" goes out before the first command does
                    armed.set()  # the main thread stops listening to the command key
                if isinstance(msg, CompensatedWrench) and msg.sensor == Sensor.TOOL:
                    force = tool_force(msg)
                    if ceiling.update(force):
                        # Pressing harder than the task allows (a stiff bump, a force loop
                        # gone unstable): stop at once, hold, and let a person decide.
                        faults.latch(CEILING_FAULT, ceiling.detail(force))
                if contact is not None and logic.lift_off is not None and logic.lift_off.lifting:
                    contact.armed = False  # the person ends the contact on purpose
                if (
                    contact is not None
                    and isinstance(msg, CompensatedWrench)
                    and msg.sensor == Sensor.TOOL
                    and contact.update(msg.stamp, math.hypot(*msg.wrench_world[:3]))
                ):
                    # The surface went away: pushing on along the old normal would run the tool
                    # into the free space where it was. Latched: a person decides what next.
                    faults.latch(
                        "contact_lost",
                        f"contact force below {contact.threshold:.1f} N for {contact.hold_s} s",
                    )
                holds = logic.holds
                out = logic.update(msg, t_receive)
                lost = losses.check(msg, t_receive, out is not None and logic.holds > holds)
                if lost is not None:
                    faults.latch(*lost)
                if out is None:
                    return
                if faults.blocked is not None:
                    # A latched fault here or at a live peer: zero, and forget the last command
                    # so the acceleration limit ramps up from rest after the reset.
                    logic.qd_previous = np.zeros(6)
                    out = out.model_copy(update={"qd": ZERO})
                command.put(out)
                faults.count_output()
                faults.set_input_ages(losses.ages(t_receive))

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


if __name__ == "__main__":
    run_service(ControllerSettings, Service.CONTROLLER, main)

"""The controller as a component: its logic and every decision around it, no I/O.

:class:`ControllerComponent` is what the controller does with each input, whoever delivers
it: the controller's own process (``__main__``, over Zenoh) or the composed deployment
(:mod:`comanip.services.composed`, in process). Around :class:`.core.ControllerLogic` (Eq. 34
+ DLS) it keeps

* the arming gate (:mod:`.arming`): nothing is commanded until every input has come once and
  no other publisher commands the arm;
* the contact-force ceiling (:mod:`comanip.force_ceiling`) and the contact-loss latch
  (:mod:`comanip.contact_loss`);
* the input-loss detector (realtime): an input that had been flowing and stopped;
* the zero command while a fault is latched here or at a live peer.

Faults are reported through the :class:`~comanip.services.runtime.component.Faults` it is
handed on each call; the component never opens a session.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np

from comanip.contact_loss import ContactLossDetector
from comanip.force_ceiling import ForceCeiling
from comanip.keys import Keys, Sensor, Service
from comanip.messages import (
    CompensatedWrench,
    FaultStatus,
    JointVelocityCommand,
    Message,
    RobotState,
    SafetyCommand,
)

from ..runtime.component import Faults
from ..runtime.faults import Arming
from .arming import ArmingEvent, ArmingGate
from .core import ControllerConfig, ControllerLogic

ZERO: Final = (0.0,) * 6

#: The fault code of the contact-force ceiling (comanip.force_ceiling, docs/faults.md).
CEILING_FAULT: Final = "contact_force_ceiling"

ControllerInput = RobotState | CompensatedWrench | SafetyCommand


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
    the robot states themselves (the robot side was stopped) latches ``input_lost_state`` when
    states come back.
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


def _event(msg: ControllerInput) -> ArmingEvent:
    if isinstance(msg, CompensatedWrench):
        return "tool" if msg.sensor == Sensor.TOOL else "handle"
    return "safety" if isinstance(msg, SafetyCommand) else "state"


def unarmed_reason(gate_reason: str, sensor_io: FaultStatus | None) -> str:
    """The gate's reason, and who holds things up when it is sensor_io (its own status says
    why, and what arms it)."""
    if sensor_io is not None and sensor_io.armed is False and gate_reason.startswith("waiting"):
        return f"{gate_reason}: sensor_io is not armed"
    return gate_reason


class ControllerComponent:
    """The controller's step: one input in, at most one joint-velocity command out.

    Args:
        control: Gains, limits, setpoint, tool; ``control.clock`` is the deployment's mode.
        input_loss_fault_s: See ``ControllerSettings.input_loss_fault_s``.
        arm_quiet_s: See ``ControllerSettings.arm_quiet_s``.
    """

    service: Final = Service.CONTROLLER

    def __init__(
        self, control: ControllerConfig, input_loss_fault_s: float, arm_quiet_s: float
    ) -> None:
        self.logic = ControllerLogic(control)
        self._losses = InputLossDetector(self.logic, input_loss_fault_s)
        self._gate = ArmingGate(arm_quiet_s, quiet_from_start=control.clock == "realtime")
        self._ceiling = ForceCeiling(control.ceiling_N)
        self._contact = (
            ContactLossDetector(control.setpoint_N) if control.setpoint_N > 0.0 else None
        )

    @property
    def armed(self) -> bool:
        """True once the gate armed the controller (it then stays armed)."""
        return self._gate.decision.armed

    def inputs(self, keys: Keys) -> list[tuple[str, type[Message]]]:
        """The robot state, both compensated wrenches and the safety command."""
        wrenches = [(keys.ft_wrench(s), CompensatedWrench) for s in Sensor]
        return [(keys.robot_state, RobotState), *wrenches, (keys.safety_command, SafetyCommand)]

    def output_keys(self, keys: Keys) -> list[str]:
        return [keys.joint_velocity_cmd]

    def output_key(self, keys: Keys, msg: Message) -> str:
        del msg
        return keys.joint_velocity_cmd

    def on_reset(self, cleared: tuple[str, ...]) -> None:
        """Nothing to forget here: after a reset the acceleration limit already ramps from the
        zero commanded while blocked."""
        del cleared

    def arming(self, faults: Faults) -> Arming:
        """Whether armed, and why not (for the fault status)."""
        decision = self._gate.decision
        if decision.armed:
            return Arming(True)
        return Arming(False, unarmed_reason(decision.reason, faults.peer(Service.SENSOR_IO)))

    def still_faulty(self, code: str) -> bool:
        """The ceiling's fault stays through a reset while the force is still above it."""
        return code == CEILING_FAULT and self._ceiling.above

    def foreign_command(self, t_receive: float) -> None:
        """Another publisher's joint-velocity command was heard (before arming)."""
        self._gate.update("command", t_receive)

    def step(
        self, msg: ControllerInput, t_receive: float, faults: Faults
    ) -> JointVelocityCommand | None:
        """Take one input; the command to send, if this input completes a tick and the
        controller is armed (zero while ``faults`` says something is blocked)."""
        logic, losses = self.logic, self._losses
        decision = self._gate.update(_event(msg), t_receive)
        if not decision.armed:
            # Publish nothing, not even zeros: another publisher may drive the arm.
            logic.observe(msg, t_receive)
            losses.check(msg, t_receive, held=False)
            faults.set_input_ages(losses.ages(t_receive))
            return None
        if decision.just_armed:
            faults.publish()  # "armed" goes out before the first command does
        self._check_contact(msg, faults)
        holds = logic.holds
        out = logic.update(msg, t_receive)
        lost = losses.check(msg, t_receive, out is not None and logic.holds > holds)
        if lost is not None:
            faults.latch(*lost)
        if out is None:
            return None
        if faults.blocked is not None:
            # A latched fault here or at a live peer: zero, and forget the last command so the
            # acceleration limit ramps up from rest after the reset.
            logic.qd_previous = np.zeros(6)
            out = out.model_copy(update={"qd": ZERO})
        faults.count_output()
        faults.set_input_ages(losses.ages(t_receive))
        return out

    def _check_contact(self, msg: ControllerInput, faults: Faults) -> None:
        """The ceiling and the contact-loss latch, on each tool wrench."""
        tool = msg if isinstance(msg, CompensatedWrench) and msg.sensor == Sensor.TOOL else None
        if tool is not None:
            force = tool_force(tool)
            if self._ceiling.update(force):
                # Pressing harder than the task allows (a stiff bump, a force loop gone
                # unstable): stop at once, hold, and let a person decide.
                faults.latch(CEILING_FAULT, self._ceiling.detail(force))
        contact, lift_off = self._contact, self.logic.lift_off
        if contact is None:
            return
        if lift_off is not None and lift_off.lifting:
            contact.armed = False  # the person ends the contact on purpose
        if tool is not None and contact.update(tool.stamp, math.hypot(*tool.wrench_world[:3])):
            # The surface went away: pushing on along the old normal would run the tool into
            # the free space where it was. Latched: a person decides what next.
            faults.latch(
                "contact_lost",
                f"contact force below {contact.threshold:.1f} N for {contact.hold_s} s",
            )

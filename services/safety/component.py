"""safety as a component: state and tool wrench in, W and ẏ_r out (Eq. 33), no I/O.

:class:`SafetyComponent` wraps :class:`.core.SafetyLogic` with what the service says about
itself: it is armed once it has answered a state (i.e. once sensor_io publishes the tool
wrench), and says so at once. The service's own process (``__main__``) and the composed
deployment (:mod:`comanip.services.composed`) both run it.
"""

from __future__ import annotations

from typing import Final

from comanip.keys import Keys, Sensor, Service
from comanip.messages import CompensatedWrench, Message, RobotState, SafetyCommand

from ..runtime.component import Faults
from ..runtime.faults import Arming
from .core import SafetyConfig, SafetyLogic


class SafetyComponent:
    """safety's step: one state or wrench in, at most one safety command out."""

    service: Final = Service.SAFETY

    def __init__(self, config: SafetyConfig) -> None:
        self.logic = SafetyLogic(config)

    def inputs(self, keys: Keys) -> list[tuple[str, type[Message]]]:
        """The robot state and both compensated wrenches."""
        wrenches = [(keys.ft_wrench(s), CompensatedWrench) for s in Sensor]
        return [(keys.robot_state, RobotState), *wrenches]

    def output_keys(self, keys: Keys) -> list[str]:
        return [keys.safety_command]

    def output_key(self, keys: Keys, msg: Message) -> str:
        del msg
        return keys.safety_command

    def on_reset(self, cleared: tuple[str, ...]) -> None:
        """Nothing of its own to forget: safety latches no fault."""
        del cleared

    def still_faulty(self, code: str) -> bool:
        del code
        return False

    def arming(self, faults: Faults) -> Arming:
        """Armed once it has answered a state; else what it waits for."""
        if self.logic.answered:
            return Arming(True)
        reason = "waiting for the first tool wrench"
        sensor_io = faults.peer(Service.SENSOR_IO)
        if sensor_io is not None and sensor_io.armed is False:
            reason += ": sensor_io is not armed"  # its own status says why
        return Arming(False, reason)

    def step(
        self, msg: CompensatedWrench | RobotState, t_receive: float, faults: Faults
    ) -> SafetyCommand | None:
        """Take one input; the command to publish when it completes a tick."""
        out = self.logic.update(msg, t_receive)
        if out is not None:
            faults.count_output()
            if out.seq == 0:
                faults.publish()  # just armed: say so at once
        return out

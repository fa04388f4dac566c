"""When the controller may start commanding the arm: the arming gate, no I/O.

Until it is armed the controller publishes no joint velocity at all (not even zeros), so that
another publisher can drive the arm meanwhile: ``comanip calibrate --connect`` moves it through
its poses while the stack is up, before the sensors' parameters exist. Two publishers of joint
velocity would fight; the gate keeps the controller out of the way, and ``comanip calibrate``
refuses to start, or stops, while the controller says it is armed.

The gate arms once, and then stays armed while the controller runs, when both hold:

1. every input of a tick has arrived at least once: the tool and the handle wrenches and the
   safety command. sensor_io publishes wrenches only with identified parameters, and safety
   answers only with a tool wrench, so this says that the sensors are calibrated;
2. the command key has been quiet for ``quiet_s``: no joint-velocity command from another
   publisher arrived within that time. In realtime the quiet time also counts from the gate's
   first update, so a controller that starts while something else commands the arm hears it
   before it arms. In lockstep it does not: there the sim steps only on commands, and nothing
   else commands it at start-up.

While not armed, anything that arrives on the command key is another publisher's (the
controller sends none); once armed, the controller stops listening there (and the gate
ignores what still comes).

What follows arming (holds on stale inputs, latched faults) is the controller's usual logic.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Literal, NamedTuple

ArmingEvent = Literal["state", "tool", "handle", "safety", "command"]
"""What reached the controller: a robot state, one of the three tick inputs, or a
joint-velocity command on the command key."""

INPUTS: tuple[ArmingEvent, ...] = ("tool", "handle", "safety")
"""The inputs that must each have arrived once."""

_NAMES = {"tool": "tool wrench", "handle": "handle wrench", "safety": "safety command"}


class ArmingDecision(NamedTuple):
    """The gate's answer.

    Attributes:
        armed: The controller may publish its commands.
        reason: Why not, for people; empty when armed.
        just_armed: This update armed it (the controller says so before its first command).
    """

    armed: bool
    reason: str
    just_armed: bool = False


class ArmingGate:
    """Decides when the controller arms (see the module docstring).

    Args:
        quiet_s: How long the command key must have been quiet before arming [s] (> 0).
        quiet_from_start: Count the quiet time from the first update too (realtime).
        inputs: The inputs that must each have arrived once.

    Raises:
        ValueError: If ``quiet_s`` is not positive and finite.
    """

    def __init__(
        self,
        quiet_s: float,
        quiet_from_start: bool,
        inputs: Iterable[ArmingEvent] = INPUTS,
    ) -> None:
        if not (quiet_s > 0.0 and math.isfinite(quiet_s)):
            raise ValueError(f"quiet_s: must be a positive time [s], got {quiet_s}")
        self.quiet_s = quiet_s
        self._quiet_from_start = quiet_from_start
        self._required = tuple(inputs)
        self._seen: set[str] = set()
        self._t_other = -math.inf
        self._t_first: float | None = None
        self._armed = False
        self.decision = ArmingDecision(False, self._explain(math.inf, math.inf))

    @property
    def armed(self) -> bool:
        """True once armed (for good)."""
        return self._armed

    def update(self, event: ArmingEvent, now: float) -> ArmingDecision:
        """Take what arrived at ``now`` (receive time, monotonic clock [s]); decide.

        Args:
            event: What arrived.
            now: When it arrived [s].
        """
        if self._armed:
            self.decision = ArmingDecision(True, "")
            return self.decision
        if self._t_first is None:
            self._t_first = now
        if event == "command":
            self._t_other = now
        elif event != "state":
            self._seen.add(event)
        since_other = now - self._t_other
        since_start = now - self._t_first if self._quiet_from_start else math.inf
        missing = [name for name in self._required if name not in self._seen]
        if not missing and min(since_other, since_start) >= self.quiet_s:
            self._armed = True
            self.decision = ArmingDecision(True, "", just_armed=True)
        else:
            self.decision = ArmingDecision(False, self._explain(since_other, since_start))
        return self.decision

    def _explain(self, since_other: float, since_start: float) -> str:
        missing = [_NAMES[name] for name in self._required if name not in self._seen]
        if missing:
            return f"waiting for the first {', '.join(missing)}"
        if since_other < self.quiet_s:
            return (
                "another publisher commands the arm (comanip calibrate?): arming "
                f"{self.quiet_s:g} s after its last command"
            )
        return f"listening for another publisher of joint velocity for {self.quiet_s:g} s"

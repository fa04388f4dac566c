"""The loop's timing as the view hears it: state → command latency and the states' spacing.

A :class:`~comanip.messages.JointVelocityCommand` names the state it answers by that state's
``stamp`` (``state_stamp``). The view notes when it received each state (its own clock: the
Zenoh callback's ``time.monotonic()`` live, the recorder's ``log_time`` in a recording) and,
when the command answering it arrives, the difference is the loop's latency: sensor_io →
safety → controller, computation and hops, as an observer on the same router sees it
(one hop fewer than the robot side sees). The states' spacing is the wall time between
consecutive states received: the loop's period as it runs, in lockstep too.

Every message is observed (before the view decimates); :meth:`LoopTiming.take` gives the
largest latency and spacing since it was last called, so a spike between two logged points is
not lost.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Final, NamedTuple

PENDING_STATES: Final = 256
"""States remembered while waiting for their command (a few ticks are in flight at most)."""


class TimingSample(NamedTuple):
    """Largest values since the last :meth:`LoopTiming.take`, [s]; None if none seen."""

    latency: float | None
    state_spacing: float | None


class LoopTiming:
    """Latency of each command after its state, and the spacing of the states, by receive time."""

    def __init__(self) -> None:
        self._received: OrderedDict[float, float] = OrderedDict()
        self._last_state: float | None = None
        self._latency: float | None = None
        self._spacing: float | None = None

    def on_state(self, stamp: float, received: float) -> None:
        """A state of ``stamp`` received at ``received`` [s]; a resent one keeps its first time."""
        if stamp in self._received:
            return
        self._received[stamp] = received
        while len(self._received) > PENDING_STATES:
            self._received.popitem(last=False)
        if self._last_state is not None:
            spacing = received - self._last_state
            self._spacing = spacing if self._spacing is None else max(self._spacing, spacing)
        self._last_state = received

    def on_command(self, state_stamp: float, received: float) -> float | None:
        """A command answering the state ``state_stamp``; its latency [s], None if unmatched."""
        sent = self._received.pop(state_stamp, None)
        if sent is None:
            return None
        latency = received - sent
        self._latency = latency if self._latency is None else max(self._latency, latency)
        return latency

    def take(self) -> TimingSample:
        """The largest latency and spacing since the last call, then forget them."""
        sample = TimingSample(self._latency, self._spacing)
        self._latency = self._spacing = None
        return sample

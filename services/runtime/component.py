"""What a component needs of the deployment that runs it: the :class:`Faults` it reports to.

A component (``services/<service>/component.py``) is one service's logic and every decision
around it — arming, latches, holds — as a step over its inputs that returns its outputs. It
opens no session and publishes nothing itself: the deployment delivers its inputs and sends
its outputs, over Zenoh (the service's own ``__main__``) or in process
(:mod:`comanip.services.composed`). Faults go through the :class:`Faults` the deployment hands
it, which :class:`~comanip.services.runtime.faults.FaultMonitor` is in both deployments.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

from comanip.keys import Service
from comanip.messages import FaultStatus


class Faults(Protocol):
    """A component's latch, its status's counters and its view of its peers."""

    @property
    def blocked(self) -> str | None:
        """Why nothing may move (a fault here or at a live peer), else None."""
        ...

    @property
    def resets(self) -> int:
        """How many resets have been answered."""
        ...

    def latch(self, code: str, detail: str, *, since_reset: int | None = None) -> None:
        """Latch ``code`` until a reset."""
        ...

    def peer(self, service: Service | str) -> FaultStatus | None:
        """A live peer's newest status, or None."""
        ...

    def publish(self) -> None:
        """Publish the status now."""
        ...

    def count_output(self) -> None:
        """Count one output toward the status's rate."""
        ...

    def set_input_ages(self, ages: Mapping[str, float]) -> None:
        """The age of each input's newest message [s]."""
        ...

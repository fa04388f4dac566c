"""StatusWatch: every service's newest FaultStatus, for the operator's commands.

Each service publishes its :class:`~comanip.messages.FaultStatus` on ``…/fault/<service>`` twice
a second and at once when its faults or its arming change (:mod:`.faults`). ``comanip status``,
``comanip reset``, ``comanip calibrate --connect`` and ``comanip up`` follow them with this.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from typing import Any

import zenoh

from comanip.keys import Keys, Service
from comanip.messages import FaultStatus

from .closing import Closing
from .decoding import decoding
from .publisher import undeclare

StatusPredicate = Callable[[Mapping[str, FaultStatus]], bool]
"""Judges the newest status of each service that reported, by service name."""


class StatusWatch(Closing):
    """Follows ``fault/<service>`` of every service of one robot, event-driven.

    Args:
        session: An open Zenoh session.
        keys: The robot's keys.
        on_status: Called with each status as it arrives, from a Zenoh thread (exceptions are
            the caller's to avoid: they are lost in that thread).
    """

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        on_status: Callable[[FaultStatus], None] | None = None,
    ) -> None:
        self._changed = threading.Condition()
        self._newest: dict[str, FaultStatus] = {}
        self._on_status = on_status
        # A bad status is no status (dropped): the commands say "did not report".
        on_sample = decoding(FaultStatus, self._on_status_message)
        # Exact keys, not fault/*: the secure profile's ACL announces no wildcard subscriber.
        self._subscribers: list[Any] = [
            session.declare_subscriber(keys.fault(service), on_sample) for service in Service
        ]

    def newest(self) -> dict[str, FaultStatus]:
        """The newest status of each service that reported, by service name."""
        with self._changed:
            return dict(self._newest)

    def wait_for(self, predicate: StatusPredicate, timeout: float) -> bool:
        """Wait until ``predicate`` holds for the newest statuses, at most ``timeout`` [s].

        Returns:
            Whether it holds on return.
        """
        with self._changed:
            return self._changed.wait_for(lambda: predicate(self._newest), timeout)

    def close(self) -> None:
        """Undeclare the subscribers."""
        for subscriber in self._subscribers:
            undeclare(subscriber)
        self._subscribers.clear()

    def _on_status_message(self, status: FaultStatus) -> None:
        with self._changed:
            self._newest[status.service] = status
            self._changed.notify_all()
        if self._on_status is not None:
            self._on_status(status)

"""Liveliness: which comanip services are up, event-driven.

Each service holds the token ``comanip/<robot>/alive/<service>`` while it runs and is ready
(:meth:`~comanip.services.runtime.Node.announce`); Zenoh removes it when the node closes or
its session dies. :class:`AliveWatcher` follows those tokens; :func:`wait_for_alive` waits for
a set of them.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterable

import zenoh

from comanip.keys import Keys, Service

from .closing import Closing
from .publisher import undeclare

_log = logging.getLogger(__name__)

_STOP_POLL = 0.1
"""How often a wait checks its stop event, in [s]."""


class AliveWatcher(Closing):
    """Follows the liveliness tokens ``alive/<service>`` of one robot, event-driven.

    Args:
        session: An open Zenoh session.
        keys: The robot's keys.
        on_change: Called as ``on_change(service, alive)`` from a Zenoh thread whenever a token
            appears (True) or disappears (False); exceptions are logged.
    """

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        on_change: Callable[[str, bool], None] | None = None,
    ) -> None:
        self._changed = threading.Condition()
        self._alive: set[str] = set()
        self._on_change = on_change
        self._prefix = f"{keys.prefix}/alive/"
        self._subscriber = session.liveliness().declare_subscriber(
            keys.alive_all, self._on_sample, history=True
        )

    @property
    def alive(self) -> frozenset[str]:
        """The services whose token is visible now."""
        with self._changed:
            return frozenset(self._alive)

    def wait_alive(
        self,
        services: Iterable[Service | str],
        timeout: float,
        stop: threading.Event | None = None,
    ) -> frozenset[str]:
        """Wait until every one of ``services`` is alive, ``timeout`` [s] passes, or ``stop``
        is set (noticed within :data:`_STOP_POLL`: a service told to stop during start-up must
        not wait out its whole start timeout for a peer that died).

        Returns:
            The ones of ``services`` alive on return (all of them unless it timed out or was
            stopped).
        """
        wanted = _names(services)
        deadline = time.monotonic() + timeout
        with self._changed:
            while not wanted <= self._alive:
                remaining = deadline - time.monotonic()
                if remaining <= 0.0 or (stop is not None and stop.is_set()):
                    break
                self._changed.wait(min(remaining, _STOP_POLL))
            return frozenset(wanted & self._alive)

    def wait_gone(self, services: Iterable[Service | str], timeout: float) -> frozenset[str]:
        """Wait until none of ``services`` is alive, or ``timeout`` [s] passes.

        Returns:
            The ones of ``services`` still alive on return (none unless it timed out).
        """
        wanted = _names(services)
        with self._changed:
            self._changed.wait_for(lambda: not wanted & self._alive, timeout)
            return frozenset(wanted & self._alive)

    def close(self) -> None:
        """Undeclare the liveliness subscriber."""
        undeclare(self._subscriber)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if not key.startswith(self._prefix):
            return
        service = key[len(self._prefix) :]
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._changed:
            if alive:
                self._alive.add(service)
            else:
                self._alive.discard(service)
            self._changed.notify_all()
        if self._on_change is not None:
            try:
                self._on_change(service, alive)
            except Exception:
                _log.exception("liveliness callback failed for %s", service)


def _names(services: Iterable[Service | str]) -> set[str]:
    return {Service(service).value for service in services}


def wait_for_alive(
    session: zenoh.Session,
    keys: Keys,
    services: Iterable[Service | str],
    timeout: float,
) -> set[str]:
    """Wait until the liveliness token of every one of ``services`` is visible.

    Args:
        session: An open Zenoh session.
        keys: The robot's keys.
        services: The services to wait for, e.g. ``{"sim", "controller"}``.
        timeout: Longest wait in [s].

    Returns:
        The ones of ``services`` alive on return; fewer than asked means it timed out.
    """
    with AliveWatcher(session, keys) as watcher:
        return set(watcher.wait_alive(services, timeout))

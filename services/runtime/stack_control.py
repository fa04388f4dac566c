"""The launcher's operator interface over Zenoh: which process died and why; restart one.

``comanip up`` keeps a stack running when one of its services dies (the robot side brings the
arm to rest and holds its latch). Two queryables on the launcher's own session tell the
operator's tools about it:

* ``comanip/<robot>/launcher/status`` answers a :class:`StackStatus`: every process of the
  stack, its pid, and for each that has exited how it ended (``was killed by SIGKILL``);
  ``comanip status`` prints it next to the services' fault reports;
* ``comanip/<robot>/launcher/restart`` (the query's payload: one service's name) starts that
  service again with the same settings file and answers a :class:`RestartReply`
  (``comanip restart SERVICE``). A restart never re-arms motion: the robot side's latch
  (``peer_lost_<service>``, ``command_lost``) and the restarted service's own fault file
  hold until ``comanip reset``.

A stack run by ``docker compose`` has no launcher: nothing answers, and the commands say so.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Annotated, Any, Final

import zenoh
from pydantic import Field, Strict, StringConstraints

from comanip.codec import encode
from comanip.keys import Keys
from comanip.messages import Message

from .closing import Closing
from .decoding import decoded_replies
from .launch_types import ROUTER, LaunchError, ProcessExit
from .publisher import undeclare
from .zenoh_config import ZenohSettings, make_config

_log = logging.getLogger(__name__)

_Name = Annotated[str, Strict(), StringConstraints(pattern=r"^[a-z][a-z_]{0,31}$")]
_Text = Annotated[str, Strict(), StringConstraints(max_length=500)]


def status_key(keys: Keys) -> str:
    """``comanip/<robot>/launcher/status``: the launcher's :class:`StackStatus` queryable."""
    return f"{keys.prefix}/launcher/status"


def restart_key(keys: Keys) -> str:
    """``comanip/<robot>/launcher/restart``: restart the service named in the payload."""
    return f"{keys.prefix}/launcher/restart"


class StackStatus(Message):
    """The launcher's view of its processes (answer to ``…/launcher/status``)."""

    services: tuple[_Name, ...] = Field(
        max_length=16, description="The stack's services, in start order."
    )
    pids: dict[_Name, int] = Field(
        max_length=17, description="Process id of each process started (router included)."
    )
    exits: dict[_Name, _Text] = Field(
        max_length=17,
        description="For each process that has exited and was not restarted since: how it "
        'ended, e.g. "controller (pid 42) was killed by SIGKILL unexpectedly".',
    )
    restarts: dict[_Name, int] = Field(
        default_factory=dict, max_length=17, description="Restarts of each process so far."
    )


class RestartReply(Message):
    """The launcher's answer to ``…/launcher/restart``."""

    service: _Name = Field(description="The service asked for.")
    ok: bool = Field(description="True if it was started again.")
    message: _Text = Field(description="What happened, for people.")


class StackControl(Closing):
    """Declares the two queryables on the launcher's session.

    Args:
        session: The launcher's open session.
        keys: The stack's keys.
        snapshot: Builds the current :class:`StackStatus` (called from a Zenoh thread).
        restart: Restarts one service by name; raises to refuse (its message is the answer).
    """

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        snapshot: Callable[[], StackStatus],
        restart: Callable[[str], str],
    ) -> None:
        self._snapshot = snapshot
        self._restart = restart
        self._seq = 0
        self._lock = threading.Lock()
        self._queryables: list[Any] = [
            session.declare_queryable(status_key(keys), self._on_status),
            session.declare_queryable(restart_key(keys), self._on_restart),
        ]

    def _next_seq(self) -> int:
        with self._lock:
            self._seq += 1
            return self._seq

    def _on_status(self, query: zenoh.Query) -> None:
        query.reply(query.key_expr, encode(self._snapshot()))

    def _on_restart(self, query: zenoh.Query) -> None:
        payload = query.payload
        name = payload.to_string() if payload is not None else ""
        try:
            message, ok = self._restart(name), True
        except Exception as exc:  # the refusal is the answer
            message, ok = str(exc), False
        _log.warning("restart %s asked by the operator: %s", name, message)
        stamp = float(self._next_seq())
        safe_name = name if name.replace("_", "").isalpha() and name.islower() else "unknown"
        reply = RestartReply(
            stamp=stamp, seq=int(stamp), service=safe_name[:32], ok=ok, message=message[:500]
        )
        query.reply(query.key_expr, encode(reply))

    def close(self) -> None:
        """Undeclare the queryables."""
        for queryable in self._queryables:
            undeclare(queryable)
        self._queryables.clear()


def query_stack(session: zenoh.Session, keys: Keys, timeout: float) -> StackStatus | None:
    """The launcher's :class:`StackStatus`, or None if no launcher answered (compose)."""
    return next(decoded_replies(session.get(status_key(keys), timeout=timeout), StackStatus), None)


def ask_restart(
    session: zenoh.Session, keys: Keys, service: str, timeout: float
) -> RestartReply | None:
    """Ask the launcher to restart ``service``; its answer, or None if none answered."""
    replies = session.get(restart_key(keys), payload=service, timeout=timeout)
    return next(decoded_replies(replies, RestartReply), None)


__all__ = [
    "RestartReply",
    "StackControl",
    "StackStatus",
    "ask_restart",
    "query_stack",
    "restart_key",
    "status_key",
]


_ROUTER_ATTEMPT: Final = 1.0
"""Length of one attempt to reach the router, in [s]; between attempts the router's process
is checked, so a router that died is reported at once instead of after the full timeout."""

_FAST_RETRY: Final = {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 2}
"""Zenoh connect retry of the launcher's own session: the router comes up within a second."""


def connect_operator(
    listen: str,
    config_file: Path | None,
    timeout: float,
    interrupted: threading.Event,
    exits: Callable[[], Mapping[str, ProcessExit]],
) -> zenoh.Session:
    """The launcher's client session to the router at ``listen``, retried while the router
    starts.

    Raises:
        LaunchError: If ``interrupted`` is set, the router's process has exited, or no router
            answers within ``timeout`` [s].
    """
    settings = ZenohSettings(
        mode="client",
        connect=(listen,),
        connect_timeout=_ROUTER_ATTEMPT,
        extra={"connect/retry": _FAST_RETRY},
        config_file=config_file,
    )
    deadline = time.monotonic() + timeout
    while True:
        try:
            return zenoh.open(make_config(settings))
        except zenoh.ZError as exc:
            if interrupted.is_set():
                raise LaunchError("start interrupted: stop requested", dict(exits())) from None
            router_exit = exits().get(ROUTER)
            if router_exit is not None:
                message = f"the router did not start: {router_exit.describe()}"
                raise LaunchError(message, dict(exits())) from None
            if time.monotonic() > deadline:
                message = f"no router reachable at {listen} after {timeout:.0f} s: {exc}"
                raise LaunchError(message, dict(exits())) from None

"""Typed publishers: comanip messages on one key, ``seq`` checked, and Zenoh entities undeclared.

:class:`TypedPublisher` is what :meth:`~.node.Node.publisher` gives; :func:`undeclare` is the one
way every runtime object lets go of a Zenoh entity.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import zenoh

from comanip.codec import encode
from comanip.errors import ComanipError, ParameterError
from comanip.messages import Message


class NodeClosedError(ComanipError):
    """A publisher or node is used after :meth:`Node.close`."""


class TypedPublisher:
    """Publishes comanip messages on one key, checking that ``seq`` goes +1 a message.

    The caller builds each message with ``seq=pub.seq`` (cheaper than copying a validated
    frozen model to fill it in); :meth:`put` rejects any other value, so a service cannot
    skip or repeat a number by mistake.

    Example:
        >>> cmd = node.publisher(keys.joint_velocity_cmd)  # doctest: +SKIP
        >>> cmd.put(JointVelocityCommand(stamp=t, seq=cmd.seq, ...))  # doctest: +SKIP
    """

    def __init__(self, publisher: zenoh.Publisher, key: str, *, observers: bool = False) -> None:
        self._publisher = publisher
        self._key = key
        self._seq = 0
        self._closed = False
        # observers: a message nobody subscribes to is numbered but not encoded nor sent.
        self._matching = True
        self._listener: Any = None
        if observers:
            self._matching = bool(getattr(publisher.matching_status, "matching", False))
            self._listener = publisher.declare_matching_listener(self._on_matching)

    def _on_matching(self, status: zenoh.MatchingStatus) -> None:
        self._matching = status.matching

    @property
    def key(self) -> str:
        """The key expression published on."""
        return self._key

    @property
    def seq(self) -> int:
        """The ``seq`` the next message must carry: the number of messages put so far."""
        return self._seq

    def put(self, msg: Message) -> None:
        """Encode and publish one message.

        Args:
            msg: A comanip message whose ``seq`` equals :attr:`seq`.

        Raises:
            ParameterError: If ``msg.seq`` is not :attr:`seq`.
            NodeClosedError: If the publisher or its node was closed.
        """
        if self._closed:
            raise NodeClosedError(f"{self._key}: publisher is closed")
        if msg.seq != self._seq:
            raise ParameterError(
                f"{self._key}: message has seq={msg.seq}, the next seq of this publisher is "
                f"{self._seq} (build the message with seq=publisher.seq)"
            )
        if self._matching:
            self._publisher.put(encode(msg))
        self._seq += 1

    def wait_matching(self, timeout: float, stop: threading.Event | None = None) -> bool:
        """Wait until Zenoh knows a subscriber matching this key, at most ``timeout`` [s], or
        until ``stop`` is set (checked every 0.1 s).

        A peer's liveliness token can reach us before its subscriptions do; a message put in
        between may be dropped at the source. The lockstep sim waits on this before its first
        state, which nothing would otherwise resend.

        Returns:
            True if a matching subscriber is known.
        """
        matched = threading.Event()

        def on_status(status: zenoh.MatchingStatus) -> None:
            if status.matching:
                matched.set()

        listener = self._publisher.declare_matching_listener(on_status)
        try:
            # zenoh's stub says bool; at run time it is a MatchingStatus (zenoh-python 1.10).
            status: Any = self._publisher.matching_status
            if status.matching:
                return True
            deadline = time.monotonic() + timeout
            while not matched.is_set():
                remaining = deadline - time.monotonic()
                if remaining <= 0.0 or (stop is not None and stop.is_set()):
                    return False
                matched.wait(min(remaining, 0.1))
            return True
        finally:
            undeclare(listener)

    def close(self) -> None:
        """Undeclare the Zenoh publisher; later :meth:`put` calls raise."""
        if not self._closed:
            self._closed = True
            if self._listener is not None:
                undeclare(self._listener)
            undeclare(self._publisher)


def undeclare(entity: Any) -> None:
    """Undeclare a Zenoh entity (the stubs leave ``undeclare`` unannotated)."""
    entity.undeclare()

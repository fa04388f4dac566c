"""What a node keeps of each subscribed key: its counters (:class:`KeyStats`) and its ``seq``
bookkeeping (one publisher a key is expected; see :data:`REORDER_WINDOW`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Final, Generic, TypeVar

import zenoh

from comanip.messages import Message

REORDER_WINDOW: Final = 16
"""A ``seq`` at most this far behind the newest one is a late duplicate and dropped; one
further behind (or a 0) means the publisher restarted, and it is accepted."""

M = TypeVar("M", bound=Message)

MessageCallback = Callable[[M, float], None]
"""``on_message(msg, t_receive)``: the decoded message and ``time.monotonic()`` at receipt [s]."""


@dataclass(frozen=True)
class KeyStats:
    """Counters of one subscribed key since the subscription was declared.

    Attributes:
        received: Samples that arrived.
        delivered: Messages handed to the callback (which returned normally).
        decode_errors: Payloads that failed :func:`comanip.codec.decode`; dropped.
        duplicates: Messages whose ``seq`` equals the newest accepted one; dropped.
        out_of_order: Messages at most :data:`REORDER_WINDOW` behind the newest; dropped.
        gaps: Times ``seq`` jumped forward by more than one (messages lost on the way).
        missed: Messages skipped by those jumps, in total.
        restarts: Times the publisher restarted (``seq`` back to 0 or far back).
        callback_errors: Exceptions raised by the callback; caught and logged.
    """

    received: int = 0
    delivered: int = 0
    decode_errors: int = 0
    duplicates: int = 0
    out_of_order: int = 0
    gaps: int = 0
    missed: int = 0
    restarts: int = 0
    callback_errors: int = 0

    @property
    def dropped(self) -> int:
        """Messages received but not delivered for any reason."""
        return self.decode_errors + self.duplicates + self.out_of_order


class SeqTracker:
    """Per-key ``seq`` bookkeeping: one publisher a key is expected."""

    def __init__(self) -> None:
        self.newest: int | None = None

    def classify(self, seq: int) -> tuple[str, int]:
        """Judge ``seq`` against the newest accepted one and accept it if it is not stale.

        Returns:
            The verdict, one of ``"next"``, ``"gap"``, ``"restart"`` (accepted) or
            ``"duplicate"``, ``"out_of_order"`` (dropped), and the number of messages a gap
            skipped (0 otherwise).
        """
        newest = self.newest
        missed = 0
        if newest is None or seq == newest + 1:
            verdict = "next"
        elif seq > newest:
            verdict, missed = "gap", seq - newest - 1
        elif seq == newest:
            return "duplicate", 0
        elif seq == 0 or newest - seq > REORDER_WINDOW:
            verdict = "restart"
        else:
            return "out_of_order", 0
        self.newest = seq
        return verdict, missed


class Subscription(Generic[M]):
    """One subscribed key: its model, callback, counters and Zenoh subscriber."""

    def __init__(self, key: str, model: type[M], on_message: MessageCallback[M]) -> None:
        self.key = key
        self.model = model
        self.on_message = on_message
        self.seq = SeqTracker()
        self.counts: dict[str, int] = dict.fromkeys(KeyStats.__dataclass_fields__, 0)
        self.subscriber: zenoh.Subscriber[None] | None = None

    def snapshot(self) -> KeyStats:
        return KeyStats(**self.counts)

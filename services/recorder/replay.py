"""Republish a recording's messages on Zenoh with their original spacing.

Message *i* goes out at ``start + (log_time_i − log_time_0) / speed`` on the monotonic clock:
the schedule is absolute, so one late message does not delay the next ones. The wait sleeps to
within :data:`SPIN_S` of the due time and then yields in a short loop, for sub-millisecond
spacing on a loaded machine. Each payload goes out as recorded, on its recorded key.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Final

import zenoh

from .mcap_reader import RecordedMessage

SPIN_S: Final = 0.001
"""How close to a message's due time the replay stops sleeping and polls, in [s]."""


@dataclass
class ReplayStats:
    """What a replay did.

    Attributes:
        sent: Messages published, by key.
        lateness_s: For each message, how late it went out against its schedule, in [s].
    """

    sent: dict[str, int] = field(default_factory=dict)
    lateness_s: list[float] = field(default_factory=list)


def _wait_until(due: float, stop: threading.Event) -> None:
    while True:
        left = due - time.monotonic()
        if left <= 0 or stop.is_set():
            return
        if left > SPIN_S:
            stop.wait(left - SPIN_S)
        else:
            time.sleep(0)


def replay(
    session: zenoh.Session,
    messages: Sequence[RecordedMessage],
    *,
    speed: float = 1.0,
    stop: threading.Event | None = None,
    on_sent: Callable[[RecordedMessage], None] | None = None,
) -> ReplayStats:
    """Publish ``messages`` (in log-time order) with their recorded spacing divided by ``speed``.

    Args:
        session: The session to publish from.
        messages: What to publish, e.g. :func:`~.mcap_reader.select` of a recording.
        speed: 2.0 replays twice as fast; must be > 0.
        stop: Set to end the replay early.
        on_sent: Called after each message is published.

    Raises:
        ValueError: If ``speed`` is not positive.
    """
    if not speed > 0:
        raise ValueError(f"speed must be > 0, got {speed}")
    stop = stop or threading.Event()
    stats = ReplayStats()
    if not messages:
        return stats
    publishers: dict[str, Any] = {}
    for key in sorted({m.key for m in messages}):
        publishers[key] = session.declare_publisher(key)
    try:
        t0_log = messages[0].log_time
        start = time.monotonic()
        for msg in messages:
            due = start + (msg.log_time - t0_log) * 1e-9 / speed
            _wait_until(due, stop)
            if stop.is_set():
                break
            publishers[msg.key].put(msg.payload)
            stats.lateness_s.append(time.monotonic() - due)
            stats.sent[msg.key] = stats.sent.get(msg.key, 0) + 1
            if on_sent is not None:
                on_sent(msg)
    finally:
        for publisher in publishers.values():
            publisher.undeclare()
    return stats

"""LogThrottle: one log record of each kind per interval, the rest counted.

A bad payload or a failing driver can repeat at the message rate; logging each would bury the
log (and cost the loop its deadline). The node's drop warnings and sensor_io's driver warnings
both let one record of a kind through per :data:`LOG_INTERVAL` and say how many were held back.
"""

from __future__ import annotations

import time
from collections.abc import Hashable
from typing import Final

LOG_INTERVAL: Final = 1.0
"""Shortest time between two log records of one kind, in [s]."""


class LogThrottle:
    """Lets one log record of each kind through per ``interval``; counts the rest.

    Args:
        interval: Shortest time between two records of one kind [s].
    """

    def __init__(self, interval: float = LOG_INTERVAL) -> None:
        self._interval = interval
        self._last: dict[Hashable, float] = {}
        self._suppressed: dict[Hashable, int] = {}

    def allow(self, kind: Hashable) -> str | None:
        """None if a record of ``kind`` was let through less than the interval ago, else a
        suffix for the record (``""`` or ``" (n more since the last report)"``)."""
        now = time.monotonic()
        last = self._last.get(kind)
        if last is not None and now - last < self._interval:
            self._suppressed[kind] = self._suppressed.get(kind, 0) + 1
            return None
        self._last[kind] = now
        more = self._suppressed.pop(kind, 0)
        return f" ({more} more since the last report)" if more else ""

"""The composed loop's thread at real-time priority, memory locked, the collector out of it.

:func:`lock_all_memory` is called once when the composed host starts, before any robot state
flows (locking a process of about 900 MB takes half a second, which at the first tick
latched the controller's input-loss fault); :func:`enter_realtime` from the loop's own thread
before its first tick. Each step is taken where the OS allows it and said once where it does
not (an unprivileged user, a container without ``SYS_NICE`` / ``IPC_LOCK``): the loop runs
anyway.

* ``SCHED_FIFO`` at ``priority`` for the calling thread only (Linux applies
  ``sched_setscheduler(0, …)`` to the thread; Zenoh's and the fault monitors' threads, made
  before, keep their normal policy). The kernel's real-time throttling
  (``sched_rt_runtime_us``, 95 % by default) still leaves the other threads time.
* ``mlockall(MCL_CURRENT | MCL_FUTURE)``: no page of the process is paged out, so no tick
  waits for a page fault from swap.
* The cyclic garbage collector disabled: :class:`GcInLoop` runs its youngest generation at a
  tick's end, every ``every`` ticks, only when the command is out and time is left before the
  next tick (everything imported was frozen out of its passes at start).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import logging
import os
from typing import Final

log = logging.getLogger("comanip.composed")

MCL_CURRENT: Final = 1
MCL_FUTURE: Final = 2

DEFAULT_PRIORITY: Final = 80
"""SCHED_FIFO priority of the loop (1–99): above every normal thread, below the kernel's own
real-time threads (ur_rtde's own example uses 80 for its RTDE thread)."""


def enter_realtime(priority: int = DEFAULT_PRIORITY) -> list[str]:
    """Make the calling thread the real-time loop (SCHED_FIFO), as far as the OS allows.

    Returns:
        What could not be done (also logged once as a warning); empty when all was done.
    """
    missing: list[str] = []
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            log.info("loop thread at SCHED_FIFO priority %d", priority)
        except (OSError, AttributeError) as exc:
            missing.append(f"SCHED_FIFO priority {priority} refused ({exc}): normal priority")
    return _warn(missing)


def lock_all_memory() -> list[str]:
    """``mlockall(MCL_CURRENT | MCL_FUTURE)`` for the whole process, as far as the OS allows.

    Returns:
        What could not be done (also logged once as a warning); empty when done.
    """
    missing: list[str] = []
    libc_name = ctypes.util.find_library("c")
    libc = ctypes.CDLL(libc_name, use_errno=True) if libc_name else None
    if libc is None or libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        err = ctypes.get_errno()
        missing.append(f"mlockall refused ({os.strerror(err) if err else 'no libc'})")
    else:
        log.info("memory locked (mlockall)")
    return _warn(missing)


def _warn(missing: list[str]) -> list[str]:
    for line in missing:
        log.warning("real time: %s; the loop runs anyway", line)
    return missing


class GcInLoop:
    """The cyclic collector off, its youngest generation run at quiet tick ends.

    Args:
        every: Run a generation-0 collection at most once per this many ticks.
    """

    def __init__(self, every: int = 50) -> None:
        self._every = every
        self._count = 0
        self.enabled_before = gc.isenabled()
        gc.disable()

    def tick_done(self, time_left_s: float, period_s: float) -> None:
        """The tick's work is done with ``time_left_s`` before the next tick."""
        self._count += 1
        if self._count >= self._every and time_left_s > 0.5 * period_s:
            self._count = 0
            gc.collect(0)

    def close(self) -> None:
        """Give the collector back its automatic passes."""
        if self.enabled_before:
            gc.enable()

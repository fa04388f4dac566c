"""Every compiled kernel of the services' ticks, in one import.

Each kernel module compiles its functions when it is imported (explicit signatures) into
numba's on-disk cache, and later imports load them from there in about a second. On a machine
whose cache is cold (a fresh install) compiling them all takes 20–25 s of one core; three
services started together would each compile what they import at the same time, on two cores
past a realtime start's 30 s. :func:`warm` compiles them once, in the calling process, before
the services start (:meth:`comanip.services.runtime.launcher.Launcher.start` calls it).
"""

from __future__ import annotations

import importlib
import time

#: The modules whose import compiles a service's tick (sensor_io, safety, controller) and
#: what they call.
KERNEL_MODULES = (
    "comanip.chain",
    "comanip.dls",
    "comanip.edge_kernel",
    "comanip.guiding",
    "comanip.sample_kernel",
    "comanip.safety_kernel",
    "comanip.tick_kernel",
)


def warm(*extra: str) -> float:
    """Import (and so compile, or load from the cache) every kernel module, and the modules
    named in ``extra`` (the services' own: the library never names them); the time it took
    [s] (seconds when they were compiled, nothing when they were imported already)."""
    start = time.monotonic()
    for name in (*KERNEL_MODULES, *extra):
        importlib.import_module(name)
    return time.monotonic() - start

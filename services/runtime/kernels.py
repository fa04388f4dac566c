"""Every compiled kernel a stack runs, the library's and the services' own, warmed at once.

:func:`comanip.kernels.warm` imports the library's kernel modules (the library never names a
service); :func:`warm_kernels` adds the services' own, :data:`SERVICE_KERNEL_MODULES`. The
launcher calls it before it starts any service, and the image at build (Dockerfile), so that
services started together load their kernels from numba's cache instead of compiling them side
by side.
"""

from __future__ import annotations

from typing import Final

from comanip import kernels

#: The services' own compiled modules (the sim's step).
SERVICE_KERNEL_MODULES: Final = ("comanip.services.sim.kernel",)


def warm_kernels() -> float:
    """:func:`comanip.kernels.warm` of the library's kernels and the services' own; seconds."""
    return kernels.warm(*SERVICE_KERNEL_MODULES)

"""The subcommands of the ``comanip`` console script, one module each, and their table.

``comanip <name> ...`` runs the module :data:`COMMANDS` lists under ``name``. A command module
defines::

    HELP = "one line for `comanip --help`"

    def add_arguments(parser: argparse.ArgumentParser) -> None:
        ...  # parser.add_argument(...)

    def run(args: argparse.Namespace) -> int:
        ...  # the exit code

The module's top level imports only the standard library: ``comanip --help`` imports every
command module, so heavy imports (zenoh, mujoco, pinocchio, the services) go inside ``run``.
Adding a command is adding a module here and a line in :data:`COMMANDS`; ``src/comanip/cli.py``
reads the table through the ``comanip`` entry point ``commands`` (``pyproject.toml``), so the
library never imports the services by name.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType, ModuleType
from typing import Final

from . import (
    bench,
    calibrate,
    certs,
    demo,
    experiment,
    record,
    replay,
    reset,
    restart,
    soak,
    status,
    up,
    view,
)

COMMANDS: Final[Mapping[str, ModuleType]] = MappingProxyType(
    {
        "up": up,
        "experiment": experiment,
        "demo": demo,
        "bench": bench,
        "status": status,
        "reset": reset,
        "calibrate": calibrate,
        "certs": certs,
        "record": record,
        "replay": replay,
        "restart": restart,
        "soak": soak,
        "view": view,
    }
)
"""Every subcommand's module by its name, in the order of ``comanip --help``."""

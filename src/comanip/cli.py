"""The ``comanip`` console script: ``comanip <command> [options]``.

The commands are a static table in the services, ``comanip.services.commands.COMMANDS`` (one
module a command; that package's docstring says what a module defines). The library does not
import the services: it finds the table through the entry point :data:`COMMAND_TABLE` of the
package's metadata (``pyproject.toml``), then builds the parser and dispatches.

Importing this module imports neither zenoh nor the services; :func:`discover_commands` imports
the command modules, whose top level is standard library only.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Final

from comanip.errors import ComanipError

COMMAND_GROUP: Final = "comanip"
"""The entry-point group of the command table (``[project.entry-points."comanip"]``)."""

COMMAND_TABLE: Final = "commands"
"""The entry point naming the table: a mapping of command names to their modules, in the order
of ``comanip --help``."""


class CommandTableError(ComanipError):
    """The installed command table is empty or names a module that is not a command."""


@dataclass(frozen=True)
class Command:
    """One subcommand: its help line, argument declaration and entry point."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


def _command(name: str, module: object) -> Command:
    help_line = getattr(module, "HELP", None)
    add_arguments = getattr(module, "add_arguments", None)
    run = getattr(module, "run", None)
    if not isinstance(help_line, str) or not callable(add_arguments) or not callable(run):
        raise CommandTableError(f"comanip {name}: {module!r} lacks HELP, add_arguments() or run()")
    return Command(name, help_line, add_arguments, run)


def discover_commands() -> list[Command]:
    """Every command of the installed table, in its order.

    Raises:
        CommandTableError: If the table is not installed (the package's metadata is stale or
            missing: reinstall it), or names a module that is not a command.
    """
    entries = entry_points(group=COMMAND_GROUP, name=COMMAND_TABLE)
    if not entries:
        raise CommandTableError(
            f"no entry point {COMMAND_GROUP}:{COMMAND_TABLE}: reinstall comanip (pip install -e .)"
        )
    table = next(iter(entries)).load()
    return [_command(name, module) for name, module in table.items()]


def build_parser(commands: Sequence[Command]) -> argparse.ArgumentParser:
    """The argument parser with one subparser a command."""
    parser = argparse.ArgumentParser(
        prog="comanip",
        description="Hybrid position/impedance/force co-manipulation for a UR5 (Duan et al. 2017).",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in commands:
        sub = subparsers.add_parser(command.name, help=command.help, description=command.help)
        command.add_arguments(sub)
        sub.set_defaults(_run=command.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``comanip`` console script.

    Args:
        argv: Arguments without the program name; None reads ``sys.argv``.

    Returns:
        The command's exit code.
    """
    args = build_parser(discover_commands()).parse_args(argv)
    run: Callable[[argparse.Namespace], int] = args._run
    return run(args)


if __name__ == "__main__":
    sys.exit(main())

"""``comanip restart SERVICE``: start one dead service of a ``comanip up`` stack again.

Asks the launcher (its ``launcher/restart`` queryable, :mod:`..runtime.stack_control`) to start
the service again with the settings it had, then waits for its liveliness token. It never
re-arms motion: what the robot side latched when the service died (``peer_lost_<service>``,
``command_lost``) and the service's own fault file hold until ``comanip reset``, which this
command leaves to the person. Exit code 0: restarted and alive; 1: refused (it still runs, or
is no process of the stack) or not alive in time; 2: no launcher answered (a compose stack:
``docker compose start SERVICE`` there).
"""

from __future__ import annotations

import argparse
import sys
from typing import Final

HELP: Final = "start one dead service of the stack again (motion still needs `comanip reset`)"

EXIT_REFUSED: Final = 1
EXIT_NO_LAUNCHER: Final = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``comanip restart``."""
    from ._connect import add_connect_arguments

    parser.add_argument("service", help="the service (or router) to start again")
    add_connect_arguments(parser)
    parser.add_argument(
        "--timeout", type=float, default=30.0, metavar="S", help="how long to wait for it [s]"
    )


def run(args: argparse.Namespace) -> int:
    """Ask the launcher to restart the service; wait until it is alive; say what holds."""
    from comanip.keys import Keys, Service

    from ..runtime import AliveWatcher
    from ..runtime.stack_control import ask_restart
    from ._connect import open_session

    keys = Keys(args.robot)
    with open_session(args) as session:
        reply = ask_restart(session, keys, args.service, timeout=args.timeout)
        if reply is None:
            print(
                "comanip restart: no launcher answered (not a `comanip up` stack? under "
                f"compose: docker compose start {args.service})",
                file=sys.stderr,
            )
            return EXIT_NO_LAUNCHER
        print(f"comanip restart: {reply.message}", file=sys.stderr)
        if not reply.ok:
            return EXIT_REFUSED
        if args.service not in {s.value for s in Service}:
            return 0  # the router: no liveliness token of its own
        with AliveWatcher(session, keys) as watcher:
            alive = watcher.wait_alive({args.service}, args.timeout)
    if args.service not in alive:
        print(f"comanip restart: {args.service} not alive after {args.timeout:.0f} s")
        return EXIT_REFUSED
    print(
        f"comanip restart: {args.service} alive; the arm stays at rest until `comanip reset`",
        file=sys.stderr,
    )
    return 0

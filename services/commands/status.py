"""``comanip status``: each service's liveliness, rate, input ages and latched faults.

Listens to ``comanip/<robot>/fault/<service>`` (every service publishes its
:class:`~comanip.messages.FaultStatus` twice a second) and the liveliness tokens. A service that
arms (sensor_io, safety, controller) and is not armed gets a second line saying why. A service
that is not alive gets a second line saying why, from what the launcher of ``comanip up``
answers on ``launcher/status`` (``controller (pid 42) was killed by SIGKILL unexpectedly``) or,
without a launcher (compose), from the ``peer_lost_<service>`` a peer latched. Exit code 0:
every service that reported is healthy (armed or not); 1: a fault is latched somewhere or a
service of the stack is not alive; 2: nothing reported.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import TYPE_CHECKING, Final

if TYPE_CHECKING:
    from collections.abc import Mapping

    from comanip.messages import FaultStatus

    from ..runtime.stack_control import StackStatus

HELP: Final = "show each service: alive, rate, age of its inputs, latched faults"

EXIT_FAULTED: Final = 1
EXIT_NOTHING: Final = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``comanip status``."""
    from ._connect import add_connect_arguments

    add_connect_arguments(parser)
    parser.add_argument(
        "--listen", type=float, default=1.2, metavar="S", help="how long to listen [s]"
    )


def run(args: argparse.Namespace) -> int:
    """Listen for the services' statuses and print one line per service (and, under a service
    that is not armed, why not)."""
    from comanip.keys import Keys, Service

    from ..runtime import AliveWatcher, StatusWatch
    from ..runtime.stack_control import query_stack
    from ._connect import open_session

    keys = Keys(args.robot)
    with (
        open_session(args) as session,
        AliveWatcher(session, keys) as watcher,
        StatusWatch(session, keys) as statuses,
    ):
        time.sleep(args.listen)  # statuses come twice a second: listen for a few
        stack = query_stack(session, keys, timeout=1.0)
        alive = watcher.alive
        seen = statuses.newest()
    expected = set(stack.services) if stack is not None else set()
    expected |= {code.removeprefix("peer_lost_") for s in seen.values() for code in s.faults}
    names = [s.value for s in Service if s.value in seen or s.value in alive or s.value in expected]
    if not names:
        print("comanip status: no service reported (is the stack running?)", file=sys.stderr)
        return EXIT_NOTHING
    print(f"{'service':<10} {'alive':<5} {'rate':>8}  {'inputs (age ms)':<40} {'armed':<5} faults")
    for name in names:
        status = seen.get(name)
        rate = f"{status.rate_hz:7.1f}" if status else "      -"
        ages = (
            " ".join(f"{k}={1e3 * v:.0f}" for k, v in sorted(status.input_ages.items()))
            if status
            else "-"
        )
        armed = "-" if status is None or status.armed is None else "yes" if status.armed else "NO"
        faults = ", ".join(status.faults) if status and status.faults else "-"
        print(
            f"{name:<10} {'yes' if name in alive else 'NO':<5} {rate} Hz  {ages:<40} "
            f"{armed:<5} {faults}"
        )
        if status is not None and status.armed is False and status.unarmed_reason:
            print(f"    not armed: {status.unarmed_reason}")
        if name not in alive:
            print(f"    not alive: {why_not_alive(name, stack, seen)}")
    if stack is not None and "router" in stack.exits:
        print(f"router: {stack.exits['router']}; `comanip restart router`")
    dead = [name for name in names if name not in alive]
    return EXIT_FAULTED if dead or any(s.faults for s in seen.values()) else 0


def why_not_alive(name: str, stack: StackStatus | None, seen: Mapping[str, FaultStatus]) -> str:
    """Why ``name`` has no liveliness token, as far as the launcher and the peers know."""
    if stack is not None and name in stack.exits:
        return f"{stack.exits[name]}; `comanip restart {name}`, then `comanip reset`"
    code = f"peer_lost_{name}"
    latched_by = sorted(s.service for s in seen.values() if code in s.faults)
    if stack is not None and name in stack.pids:
        pid = stack.pids[name]
        cause = f"its process (pid {pid}) runs but its token is gone: frozen, or cut off"
    else:
        cause = "no process of it known here (compose: `docker compose ps`)"
    if latched_by:
        cause += f"; {', '.join(latched_by)} latched {code}"
    return cause

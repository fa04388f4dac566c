"""``comanip reset``: clear latched faults whose cause is gone; say what stays latched.

Sends one query to ``comanip/<robot>/reset``; every running service answers with its
:class:`~comanip.messages.FaultStatus` after the reset. Exit code 0: no service reports a fault;
1: some fault stays latched (its cause is still there, e.g. a service that is not running);
2: no service answered.
"""

from __future__ import annotations

import argparse
import sys
from typing import Final

HELP: Final = "clear latched faults (motion resumes only after this), show what stays latched"

EXIT_STILL_FAULTED: Final = 1
EXIT_NO_ANSWER: Final = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``comanip reset``."""
    from ._connect import add_connect_arguments

    add_connect_arguments(parser)
    parser.add_argument(
        "--timeout", type=float, default=2.0, metavar="S", help="how long to wait for answers"
    )


def run(args: argparse.Namespace) -> int:
    """Query the reset key once and report each service's answer."""
    import zenoh

    from comanip.codec import DecodeError, decode
    from comanip.keys import Keys
    from comanip.messages import FaultStatus

    from ._connect import open_session

    keys = Keys(args.robot)
    answers: dict[str, FaultStatus] = {}
    with open_session(args) as session:
        # Every service replies on the same key: Zenoh's default consolidation keeps one.
        consolidation = zenoh.ConsolidationMode.NONE
        for reply in session.get(keys.reset, timeout=args.timeout, consolidation=consolidation):
            if reply.ok is None:
                continue
            try:
                status = decode(bytes(reply.ok.payload), FaultStatus)
            except DecodeError as exc:
                print(f"comanip reset: a bad answer: {exc}", file=sys.stderr)
                continue
            answers[status.service] = status
    if not answers:
        print("comanip reset: no service answered (is the stack running?)", file=sys.stderr)
        return EXIT_NO_ANSWER
    for name in sorted(answers):
        faults = answers[name].faults
        state = "still latched: " + ", ".join(faults) if faults else "clear"
        print(f"  {name:<10} {state}")
    still = any(status.faults for status in answers.values())
    return EXIT_STILL_FAULTED if still else 0

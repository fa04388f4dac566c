"""``comanip reset``: clear latched faults whose cause is gone; say what stays latched.

Sends one query to ``comanip/<robot>/reset``; every running service answers with its
:class:`~comanip.messages.FaultStatus` after the reset. The same reset arms a stack that waits
for its sensor parameters: sensor_io loads its ``params_file`` if it has appeared since
(docs/running.md, "Arming"); the controller then arms as soon as its inputs flow, which this
command waits for (at most ``--timeout``) and reports. Exit code 0: no service reports a fault;
1: some fault stays latched (its cause is still there, e.g. a service that is not running);
2: no service answered.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Final

if TYPE_CHECKING:
    import zenoh

    from comanip.keys import Keys
    from comanip.messages import FaultStatus

    from ..runtime import StatusWatch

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


def send_reset(session: zenoh.Session, keys: Keys, timeout: float) -> dict[str, FaultStatus]:
    """Query the reset key once; each service's status after its reset, by name."""
    import zenoh

    from comanip.codec import DecodeError
    from comanip.messages import FaultStatus

    from ..runtime.decoding import decoded_replies

    def bad_answer(exc: DecodeError) -> None:
        print(f"comanip reset: a bad answer: {exc}", file=sys.stderr)

    # Every service replies on the same key: Zenoh's default consolidation would keep one.
    replies = session.get(keys.reset, timeout=timeout, consolidation=zenoh.ConsolidationMode.NONE)
    return {s.service: s for s in decoded_replies(replies, FaultStatus, bad_answer)}


def describe(status: FaultStatus) -> str:
    """One service's state after a reset: its faults, and its arming if it arms."""
    text = "still latched: " + ", ".join(status.faults) if status.faults else "clear"
    if status.armed is True:
        text += ", armed"
    elif status.armed is False:
        text += f", not armed: {status.unarmed_reason}"
    return text


def reset_and_follow(
    session: zenoh.Session, keys: Keys, statuses: StatusWatch, timeout: float
) -> dict[str, FaultStatus]:
    """Reset; when sensor_io answers armed, wait (at most ``timeout`` [s]) for safety and the
    controller to arm too, as they do once its wrenches flow. Each service's status after it.
    """
    from comanip.keys import Service

    answers = send_reset(session, keys, timeout)
    sensor_io = answers.get(Service.SENSOR_IO.value)
    following: list[str] = [
        name
        for name in (Service.SAFETY.value, Service.CONTROLLER.value)
        if name in answers and answers[name].armed is False
    ]
    if sensor_io is not None and sensor_io.armed is True and following:
        statuses.wait_for(
            lambda newest: all(n in newest and newest[n].armed is True for n in following),
            timeout,
        )
        newest = statuses.newest()
        for name in following:
            if name in newest and newest[name].faults == answers[name].faults:
                answers[name] = newest[name]
    return answers


def run(args: argparse.Namespace) -> int:
    """Query the reset key once, report each service's answer and its arming."""
    from comanip.keys import Keys

    from ..runtime import StatusWatch
    from ._connect import open_session

    keys = Keys(args.robot)
    with open_session(args) as session, StatusWatch(session, keys) as statuses:
        answers = reset_and_follow(session, keys, statuses, args.timeout)
    if not answers:
        print("comanip reset: no service answered (is the stack running?)", file=sys.stderr)
        return EXIT_NO_ANSWER
    for service in sorted(answers):
        print(f"  {service:<10} {describe(answers[service])}")
    still = any(status.faults for status in answers.values())
    return EXIT_STILL_FAULTED if still else 0

"""``comanip replay``: republish a recording on its keys with its original timing.

The file is read and checked whole first (:func:`~comanip.services.recorder.mcap_reader.
read_recording`): a truncated or corrupted file is refused with the byte offset and the reason
and nothing is published (``--salvage`` replays what precedes the damage); a ``--keys``
pattern that matches no key of the recording is refused too. Then the messages go out on the
router (``--connect``) with their recorded spacing divided by ``--speed``; Ctrl-C stops.
"""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path
from typing import Final

HELP: Final = "republish an MCAP recording on its keys with its original timing"

EXIT_REFUSED: Final = 1
"""The file is not a valid recording, or a pattern matches nothing: nothing published."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``comanip replay``."""
    from ._connect import add_connect_arguments

    parser.add_argument("file", type=Path, metavar="FILE.mcap", help="the recording")
    parser.add_argument(
        "--speed", type=float, default=1.0, metavar="X", help="time scale: 2 is twice as fast"
    )
    parser.add_argument(
        "--keys",
        nargs="+",
        default=None,
        metavar="PATTERN",
        help="replay only the keys matching these Zenoh key expressions (default: all)",
    )
    parser.add_argument(
        "--salvage",
        action="store_true",
        help="replay what precedes a truncation or corruption instead of refusing the file",
    )
    add_connect_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Check the file, then publish its messages on schedule and report the timing."""
    import numpy as np

    from ..recorder.mcap_reader import RecordingError, read_recording, select, unmatched
    from ..recorder.replay import replay
    from ..runtime import stop_on_signal
    from ._connect import join_router

    if not args.speed > 0:
        print(f"comanip replay: --speed must be > 0, got {args.speed}", file=sys.stderr)
        return EXIT_REFUSED
    try:
        recording = read_recording(args.file, salvage=args.salvage)
    except RecordingError as exc:
        print(f"comanip replay: refused, nothing published: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    if not recording.complete:
        print(f"comanip replay: salvaged, reading stopped {recording.stopped}", file=sys.stderr)
    patterns: list[str] = args.keys or []
    try:
        missing = unmatched(recording, patterns)
    except Exception as exc:  # zenoh's error for a bad key expression
        print(f"comanip replay: bad --keys: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    if missing:
        keys = ", ".join(recording.topics()) or "none"
        print(
            f"comanip replay: {', '.join(map(repr, missing))} matched no key of {args.file} "
            f"(its keys: {keys}); nothing published",
            file=sys.stderr,
        )
        return EXIT_REFUSED
    messages = select(recording, patterns)
    if not messages:
        print(f"comanip replay: {args.file} holds no message; nothing published", file=sys.stderr)
        return EXIT_REFUSED
    span = (messages[-1].log_time - messages[0].log_time) * 1e-9
    print(
        f"comanip replay: {len(messages)} messages over {span:.1f} s at speed {args.speed:g}",
        flush=True,
    )
    stop = threading.Event()
    with stop_on_signal(stop):
        session = join_router(args, "replay", args.connect or "the local router")
        if session is None:
            return EXIT_REFUSED
        with session:
            stats = replay(session, messages, speed=args.speed, stop=stop)
    for key in sorted(stats.sent):
        print(f"  {stats.sent[key]:>8}  {key}")
    late = np.array(stats.lateness_s) * 1e3
    if late.size:
        p50, p99 = np.percentile(late, [50, 99])
        print(
            f"comanip replay: {late.size} sent; late against schedule p50 {p50:.2f} ms, "
            f"p99 {p99:.2f} ms"
        )
    return 0

"""``comanip record``: every key of a running stack to an MCAP file, until Ctrl-C or SIGTERM.

Joins the stack's router as a client (as ``comanip status`` does) and records with
:class:`~comanip.services.recorder.mcap_writer.McapRecorder`: one channel per key, the msgpack
payload as sent, the JSON schema of the key's message. On Ctrl-C, SIGTERM or the end of
``--duration`` it writes the summary and closes the file; then it prints the count of each key
and names the patterns that matched nothing (exit 1 if nothing at all was recorded).
"""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path
from typing import Final

HELP: Final = "record every key of a running stack to an MCAP file (Ctrl-C stops)"

EXIT_NOTHING: Final = 1
"""Nothing was recorded (the file is still a valid, empty recording)."""

EXIT_USAGE: Final = 2
"""Bad options, or the output exists without --force."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``comanip record``."""
    from ._connect import add_connect_arguments

    parser.add_argument("--out", type=Path, required=True, metavar="FILE.mcap", help="the file")
    parser.add_argument(
        "--keys",
        nargs="+",
        default=None,
        metavar="PATTERN",
        help="Zenoh key expressions to record (default: comanip/<robot>/**, every key)",
    )
    parser.add_argument(
        "--duration", type=float, default=None, metavar="S", help="stop after S seconds"
    )
    parser.add_argument("--force", action="store_true", help="overwrite an existing --out")
    add_connect_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Record until a signal (or ``--duration``), then close the file and report."""
    import zenoh

    from comanip.keys import Keys

    from ..recorder.mcap_writer import McapRecorder
    from ..runtime import stop_on_signal
    from ._connect import join_router, router_label

    out: Path = args.out
    if out.exists() and not args.force:
        print(f"comanip record: {out} exists (--force overwrites it)", file=sys.stderr)
        return EXIT_USAGE
    patterns: list[str] = args.keys or [f"{Keys(args.robot).prefix}/**"]
    for pattern in patterns:
        try:
            zenoh.KeyExpr(pattern)
        except Exception as exc:
            print(f"comanip record: {pattern!r} is not a key expression: {exc}", file=sys.stderr)
            return EXIT_USAGE
    out.parent.mkdir(parents=True, exist_ok=True)
    stop = threading.Event()
    where = router_label(args)
    metadata = {"robot": args.robot, "patterns": " ".join(patterns), "router": where}
    with stop_on_signal(stop):
        session = join_router(args, "record", where)
        if session is None:
            return EXIT_NOTHING
        with session, McapRecorder(out, metadata) as rec:
            rec.subscribe(session, patterns)
            listening = " ".join(patterns)
            print(f"comanip record: recording {listening} from {where} to {out}", flush=True)
            stop.wait(args.duration)
    return _report(out, rec.counts(), rec.pattern_counts())


def _report(out: Path, counts: dict[str, int], per_pattern: dict[str, int]) -> int:
    for key in sorted(counts):
        print(f"  {counts[key]:>8}  {key}")
    total = sum(counts.values())
    print(f"comanip record: {total} messages on {len(counts)} keys written to {out}")
    for pattern, count in per_pattern.items():
        if count == 0:
            print(f"comanip record: {pattern!r} matched no key", file=sys.stderr)
    return 0 if total else EXIT_NOTHING

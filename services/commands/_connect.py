"""Options and the Zenoh session of the operator's commands (status, reset)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import zenoh

from comanip.keys import DEFAULT_ROBOT


def add_connect_arguments(parser: argparse.ArgumentParser) -> None:
    """``--connect``, ``--robot``, ``--zenoh-config``: how a command joins a running stack."""
    parser.add_argument(
        "--connect",
        default=None,
        metavar="ENDPOINT",
        help="the router to join (default tcp/127.0.0.1:7447, the one comanip up starts)",
    )
    parser.add_argument("--robot", default=DEFAULT_ROBOT, help="robot name in the keys")
    parser.add_argument(
        "--zenoh-config",
        type=Path,
        default=None,
        metavar="FILE",
        help="a Zenoh JSON5 file as the base (the secure profile's operator config)",
    )


def open_session(args: argparse.Namespace) -> zenoh.Session:
    """A client session of the router named by the options."""
    from ..runtime import DEFAULT_ROUTER_ENDPOINT, ZenohSettings, make_config

    settings = ZenohSettings(
        mode="client",
        connect=(args.connect or DEFAULT_ROUTER_ENDPOINT,),
        config_file=args.zenoh_config,
    )
    return zenoh.open(make_config(settings))


def router_label(args: argparse.Namespace) -> str:
    """The router the options name, as the commands' messages say it."""
    return args.connect or "tcp/127.0.0.1:7447 (the local router)"


def join_router(args: argparse.Namespace, command: str, where: str) -> zenoh.Session | None:
    """:func:`open_session`, or None after ``comanip <command>: cannot join the router at
    <where>: <why>`` on stderr."""
    try:
        return open_session(args)
    except zenoh.ZError as exc:
        print(f"comanip {command}: cannot join the router at {where}: {exc}", file=sys.stderr)
        return None

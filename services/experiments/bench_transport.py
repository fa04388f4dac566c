"""The transport's floor: one Zenoh hop between two Python processes doing nothing else.

:func:`transport_floor` starts the stack's router (as :class:`~..runtime.Launcher` does) and an
echo process, which republishes every payload it gets on ``bench/ping`` on ``bench/pong``,
raw, without decoding it. The bench's own session sends one ping at a time at ``rate_hz`` and
takes the time to its pong. Half a round trip is one hop: publisher → (router →) subscriber's
Python callback. The echo process's CPU time over the pings, per ping, is what one message
costs a process that receives it and publishes one in answer, with no work in between.

These are the lower bounds of the stack's figures: a tick crosses four such hops from the
state to the command (sim → sensor_io → safety → controller → the command's subscribers),
and each service receives three or four messages a tick.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
import zenoh

from ..runtime import Launcher, ZenohSettings, make_config
from .bench_stack import cpu_s
from .stacks import free_endpoint

PING_KEY = "comanip/bench/ping"
PONG_KEY = "comanip/bench/pong"

PAYLOAD_BYTES = 216
"""The size of an encoded RobotState, the largest message every tick carries to three services."""


def _session(endpoint: str, zenoh_mode: str) -> zenoh.Session:
    return zenoh.open(make_config(ZenohSettings(mode=zenoh_mode, connect=(endpoint,))))


def _declare_publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    # As the services' joint-velocity command: express, real-time priority.
    return session.declare_publisher(key, priority=zenoh.Priority.REAL_TIME, express=True)


def transport_floor(
    workdir: Path,
    zenoh_mode: Literal["client", "peer"] = "client",
    rate_hz: float = 500.0,
    count: int = 1000,
) -> dict[str, Any]:
    """Measure one hop and one echoed message (see the module docstring).

    Returns:
        ``hop_ms`` {p50, p99, max} (half the round trip), ``echo_cpu_us_per_message``, the
        pings ``sent`` and the ones ``lost`` (no pong within 1 s), ``zenoh_mode``, ``rate_hz``.
    """
    endpoint = free_endpoint()
    workdir.mkdir(parents=True, exist_ok=True)
    with Launcher([], workdir=workdir, listen=endpoint, zenoh_mode=zenoh_mode):
        echo = subprocess.Popen(
            [sys.executable, "-m", __name__, "--echo", endpoint, "--zenoh-mode", zenoh_mode],
            stdout=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
        )
        try:
            assert echo.stdout is not None
            if echo.stdout.readline().strip() != b"ready":
                raise RuntimeError(f"the echo process did not start (exit code {echo.poll()})")
            return _ping(endpoint, zenoh_mode, rate_hz, count, echo.pid)
        finally:
            echo.send_signal(signal.SIGTERM)
            try:
                echo.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                echo.kill()
                echo.wait()


def _ping(endpoint: str, zenoh_mode: str, rate_hz: float, count: int, pid: int) -> dict[str, Any]:
    answered = threading.Event()
    t_pong = [0.0]

    def on_pong(sample: zenoh.Sample) -> None:
        t_pong[0] = time.perf_counter()
        answered.set()

    payload = bytearray(PAYLOAD_BYTES)
    with _session(endpoint, zenoh_mode) as session:
        subscriber: Any = session.declare_subscriber(PONG_KEY, on_pong)
        publisher = _declare_publisher(session, PING_KEY)
        deadline = time.monotonic() + 30.0
        while not answered.is_set():  # until the echo's subscription has reached us
            if time.monotonic() > deadline:
                raise RuntimeError("the echo process never answered")
            publisher.put(bytes(payload))
            answered.wait(0.05)
        time.sleep(0.2)
        rtts: list[float] = []
        lost = 0
        period = 1.0 / rate_hz
        cpu0 = cpu_s(pid)
        next_t = time.perf_counter()
        for i in range(count):
            payload[:8] = i.to_bytes(8, "little")
            answered.clear()
            t0 = time.perf_counter()
            publisher.put(bytes(payload))
            if answered.wait(1.0):
                rtts.append(t_pong[0] - t0)
            else:
                lost += 1
            next_t += period
            time.sleep(max(0.0, next_t - time.perf_counter()))
        cpu1 = cpu_s(pid)
        subscriber.undeclare()
        publisher.undeclare()  # type: ignore[no-untyped-call]
    hops = 0.5e3 * np.asarray(rtts)
    cpu = None if cpu0 is None or cpu1 is None else 1e6 * (cpu1 - cpu0) / count
    return {
        "hop_ms": {
            "p50": float(np.percentile(hops, 50)),
            "p99": float(np.percentile(hops, 99)),
            "max": float(hops.max()),
        },
        "echo_cpu_us_per_message": cpu,
        "sent": count,
        "lost": lost,
        "zenoh_mode": zenoh_mode,
        "rate_hz": rate_hz,
    }


def _echo(endpoint: str, zenoh_mode: str) -> None:
    """Republish every ping as a pong, raw, until SIGTERM."""
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with _session(endpoint, zenoh_mode) as session:
        publisher = _declare_publisher(session, PONG_KEY)

        def on_ping(sample: zenoh.Sample) -> None:
            publisher.put(sample.payload.to_bytes())

        subscriber: Any = session.declare_subscriber(PING_KEY, on_ping)
        os.write(sys.stdout.fileno(), b"ready\n")
        stop.wait()
        subscriber.undeclare()
        publisher.undeclare()  # type: ignore[no-untyped-call]


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="the bench's echo process")
    parser.add_argument("--echo", required=True, metavar="ENDPOINT")
    parser.add_argument("--zenoh-mode", choices=("client", "peer"), default="client")
    cli = parser.parse_args()
    _echo(cli.echo, cli.zenoh_mode)

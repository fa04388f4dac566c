"""Helpers of tests/test_security.py (test-only): TLS clients of one identity, an inbox."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import zenoh
from comanip.services.runtime import ZenohSettings, make_config

from comanip.codec import encode
from comanip.messages import JointVelocityCommand

FAST_RETRY = {"period_init_ms": 50, "period_max_ms": 200}
"""Connect retry of a test client while its router starts."""


def tls_endpoint(port: int) -> str:
    """``tls/localhost:<port>``: ``localhost`` is a name in the router's certificate."""
    return f"tls/localhost:{port}"


def identity_settings(cert_dir: Path, identity: str, port: int, timeout: float) -> ZenohSettings:
    """A client of the secure router on ``port`` with the certificate of ``identity``."""
    return ZenohSettings(
        config_file=cert_dir / "zenoh" / f"{identity}.json5",
        connect=(tls_endpoint(port),),
        connect_timeout=timeout,
        extra={"connect/retry": FAST_RETRY},
    )


def open_identity(cert_dir: Path, identity: str, port: int, timeout: float) -> zenoh.Session:
    """Open a client session as ``identity``; raises ``zenoh.ZError`` if the router refuses."""
    return zenoh.open(make_config(identity_settings(cert_dir, identity, port, timeout)))


def command(seq: int, qd0: float, state_stamp: float = 0.0) -> bytes:
    """An encoded joint velocity command: ``qd0`` [rad/s] on the shoulder pan joint, answering
    the state stamped ``state_stamp`` (the robot side applies only answers to recent states)."""
    msg = JointVelocityCommand(
        stamp=time.monotonic(), seq=seq, qd=[qd0, 0.0, 0.0, 0.0, 0.0, 0.0],
        state_stamp=state_stamp, state_seq=0,
    )  # fmt: skip
    return encode(msg)


class Inbox:
    """Payloads received by a subscriber, waited on with a condition (no sleeps)."""

    def __init__(self) -> None:
        self.payloads: list[bytes] = []
        self._changed = threading.Condition()

    def on_sample(self, sample: zenoh.Sample) -> None:
        with self._changed:
            self.payloads.append(sample.payload.to_bytes())
            self._changed.notify_all()

    def wait_for(self, predicate: Callable[[list[bytes]], bool], timeout: float) -> bool:
        with self._changed:
            return self._changed.wait_for(lambda: predicate(self.payloads), timeout)


def wait_matching(publisher: zenoh.Publisher, timeout: float) -> bool:
    """Wait until ``publisher`` knows a matching subscriber, at most ``timeout`` [s]."""
    matched = threading.Event()
    listener = publisher.declare_matching_listener(
        lambda status: matched.set() if status.matching else None
    )
    try:
        # zenoh's stub says bool; at run time it is a MatchingStatus (zenoh-python 1.10).
        status: Any = publisher.matching_status
        return bool(status.matching) or matched.wait(timeout)
    finally:
        listener.undeclare()


@contextmanager
def router_process(config: Path, port: int, timeout: float) -> Iterator[subprocess.Popen[bytes]]:
    """``python -m comanip.services.runtime.router --config FILE`` on ``tls/127.0.0.1:port``."""
    process = subprocess.Popen(
        [
            sys.executable, "-m", "comanip.services.runtime.router",
            "--listen", f"tls/127.0.0.1:{port}", "--config", str(config),
        ],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        yield process
    finally:
        process.terminate()
        try:
            process.wait(timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout)

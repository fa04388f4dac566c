"""One-hop latency of a ~200-byte message, peer to peer and through the router.

The control loop makes four hops a tick (state -> sensor_io -> safety -> controller -> sim) at
125-1000 Hz, so a hop must cost well under a quarter of 1 ms. The test sends messages one at a
time (the next when the previous has arrived: no queueing, no sleeps), checks that every one
arrives once and in order, and prints the median and 99th percentile (``pytest -s``). Run the
file as a script for more samples and the cross-process round trip::

    python tests/test_runtime_latency.py [samples]
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import zenoh
from comanip.services.runtime import Launcher, Node, ServiceSettings, ServiceSpec, make_config
from runtime_support import client_of, connecting_peer, endpoint, free_tcp_port, listening_peer

from comanip.codec import encode
from comanip.keys import Keys, Service
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import JointVelocityCommand, RobotState

TIMEOUT = 5.0
"""Longest wait for one message, [s]."""

SAMPLES = 200
"""Messages a measurement sends in the test."""

KEYS = Keys("latencybot")
FAKE = Path(__file__).with_name("fake_service.py")


@dataclass(frozen=True)
class Latency:
    """Statistics of one measurement, in [µs]."""

    name: str
    count: int
    median_us: float
    p99_us: float
    max_us: float

    def line(self) -> str:
        return (
            f"{self.name:<44} n={self.count:<5} median {self.median_us:7.1f} µs   "
            f"p99 {self.p99_us:7.1f} µs   max {self.max_us:8.1f} µs"
        )


def summarise(name: str, seconds: list[float]) -> Latency:
    micro = sorted(1e6 * s for s in seconds)
    p99 = micro[min(len(micro) - 1, round(0.99 * (len(micro) - 1)))]
    return Latency(name, len(micro), statistics.median(micro), p99, micro[-1])


def state(seq: int) -> RobotState:
    return RobotState(
        stamp=1e-3 * seq,
        seq=seq,
        q=[0.123456789 * (k + 1) for k in range(6)],
        qd=[-0.01 * k for k in range(6)],
        robot_mode=RobotMode.RUNNING,
        safety_mode=SafetyMode.NORMAL,
        period=0.002,
    )


PAYLOAD_BYTES = len(encode(state(12345)))


def measure_raw(
    publisher_session: zenoh.Session, subscriber_session: zenoh.Session, n: int
) -> list[float]:
    """Bare Zenoh: bytes in, bytes out, no codec."""
    payload = encode(state(12345))
    arrived = threading.Semaphore(0)
    received_at: list[float] = []

    def on_sample(sample: zenoh.Sample) -> None:
        received_at.append(time.perf_counter())
        arrived.release()

    subscriber = subscriber_session.declare_subscriber(KEYS.robot_state, on_sample)
    publisher = publisher_session.declare_publisher(
        KEYS.robot_state,
        express=True,
        priority=zenoh.Priority.INTERACTIVE_HIGH,
        congestion_control=zenoh.CongestionControl.DROP,
    )
    _wait_matched(publisher)
    sent_at: list[float] = []
    try:
        for _ in range(n):
            sent_at.append(time.perf_counter())
            publisher.put(payload)
            if not arrived.acquire(timeout=TIMEOUT):
                raise AssertionError(f"message {len(sent_at) - 1} lost")
    finally:
        publisher.undeclare()
        subscriber.undeclare()
    return [r - s for s, r in zip(sent_at, received_at, strict=True)]


def measure_node(
    publisher_session: zenoh.Session, subscriber_session: zenoh.Session, n: int
) -> list[float]:
    """Through Node: encode, put, decode + validate, seq check, callback under the lock."""
    arrived = threading.Semaphore(0)
    received: list[tuple[int, float]] = []

    def on_state(msg: RobotState, t_receive: float) -> None:
        received.append((msg.seq, time.perf_counter()))
        arrived.release()

    settings = ServiceSettings(robot=KEYS.robot)
    with (
        Node(publisher_session, KEYS, Service.SIM, settings) as sim,
        Node(subscriber_session, KEYS, Service.CONTROLLER, settings) as controller,
    ):
        controller.subscribe(KEYS.robot_state, RobotState, on_state)
        publisher = sim.publisher(KEYS.robot_state)
        _wait_matched(publisher._publisher)
        sent_at: list[float] = []
        for _ in range(n):
            msg = state(publisher.seq)  # built before the clock starts, as a service would
            sent_at.append(time.perf_counter())
            publisher.put(msg)
            if not arrived.acquire(timeout=TIMEOUT):
                raise AssertionError(f"message {publisher.seq - 1} lost")
        stats = controller.stats[KEYS.robot_state]
    if [seq for seq, _ in received] != list(range(n)) or stats.dropped or stats.gaps:
        raise AssertionError(f"not every message arrived once and in order: {stats}")
    return [r - s for s, (_, r) in zip(sent_at, received, strict=True)]


def _wait_matched(publisher: zenoh.Publisher) -> None:
    matched = threading.Event()
    listener = publisher.declare_matching_listener(lambda s: s.matching and matched.set())
    try:
        if not matched.wait(TIMEOUT):
            raise AssertionError("no matching subscriber")
    finally:
        listener.undeclare()


@contextmanager
def peers() -> Iterator[tuple[zenoh.Session, zenoh.Session]]:
    port = free_tcp_port()
    with (
        zenoh.open(make_config(listening_peer(port))) as a,
        zenoh.open(make_config(connecting_peer(port))) as b,
    ):
        yield a, b


@contextmanager
def router_clients() -> Iterator[tuple[zenoh.Session, zenoh.Session]]:
    port = free_tcp_port()
    router = subprocess.Popen(
        [sys.executable, "-m", "comanip.services.runtime.router", "--listen", endpoint(port)],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        settings = client_of(port).model_copy(
            update={"extra": {"connect/retry": {"period_init_ms": 50, "period_max_ms": 200}}}
        )
        with zenoh.open(make_config(settings)) as a, zenoh.open(make_config(settings)) as b:
            yield a, b
    finally:
        router.terminate()
        router.wait(TIMEOUT)


def measure_round_trip(workdir: Path, n: int) -> list[float]:
    """Half the round trip to a fake service process and back, through the router."""
    arrived = threading.Semaphore(0)
    received_at: list[float] = []

    def on_state(msg: RobotState, t_receive: float) -> None:
        received_at.append(time.perf_counter())
        arrived.release()

    spec = ServiceSpec("sim", command=(sys.executable, str(FAKE), "--name", "sim", "--echo"))
    listen = endpoint(free_tcp_port())
    with (
        Launcher([spec], workdir=workdir, robot=KEYS.robot, router="python", listen=listen),
        zenoh.open(make_config(client_of(int(listen.rsplit(":", 1)[1])))) as session,
        Node(session, KEYS, Service.CONTROLLER, ServiceSettings()) as controller,
    ):
        controller.subscribe(KEYS.robot_state, RobotState, on_state)
        command = controller.publisher(KEYS.joint_velocity_cmd)
        _wait_matched(command._publisher)
        sent_at: list[float] = []
        for _ in range(n):
            msg = JointVelocityCommand(
                stamp=0.0, seq=command.seq, qd=[0.0] * 6, state_stamp=0.0, state_seq=0
            )
            sent_at.append(time.perf_counter())
            command.put(msg)
            if not arrived.acquire(timeout=TIMEOUT):
                raise AssertionError(f"echo {command.seq - 1} lost")
    return [(r - s) / 2 for s, r in zip(sent_at, received_at, strict=True)]


def test_every_message_arrives_once_in_order_and_latency_is_reported() -> None:
    results = []
    with peers() as (a, b):
        results.append(
            summarise(f"peer to peer, raw {PAYLOAD_BYTES} B", measure_raw(a, b, SAMPLES))
        )
        results.append(summarise("peer to peer, Node + codec", measure_node(a, b, SAMPLES)))
    with router_clients() as (a, b):
        results.append(summarise("via router process, raw", measure_raw(a, b, SAMPLES)))
        results.append(summarise("via router process, Node + codec", measure_node(a, b, SAMPLES)))
    print()
    for result in results:
        print(result.line())
    assert all(result.count == SAMPLES for result in results)


if __name__ == "__main__":
    import tempfile

    samples = int(sys.argv[1]) if len(sys.argv) > 1 else 5000
    with peers() as (a, b):
        print(summarise(f"peer to peer, raw {PAYLOAD_BYTES} B", measure_raw(a, b, samples)).line())
        print(summarise("peer to peer, Node + codec", measure_node(a, b, samples)).line())
    with router_clients() as (a, b):
        print(summarise("via router process, raw", measure_raw(a, b, samples)).line())
        print(summarise("via router process, Node + codec", measure_node(a, b, samples)).line())
    with tempfile.TemporaryDirectory() as workdir:
        half_trips = measure_round_trip(Path(workdir), samples)
    print(summarise("via router to a service process, RTT/2", half_trips).line())

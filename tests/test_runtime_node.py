"""Node over real Zenoh: two in-process peers on loopback, multicast off.

Every wait is on an event with a timeout, never a sleep: a test that times out fails.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import msgpack
import pytest
import zenoh
from comanip.services.runtime import (
    AliveWatcher,
    Node,
    NodeClosedError,
    ServiceSettings,
    make_config,
    wait_for_alive,
)
from comanip.services.runtime.subscription import REORDER_WINDOW
from runtime_support import connecting_peer, free_tcp_port, listening_peer

from comanip.codec import encode
from comanip.errors import ParameterError
from comanip.keys import Keys, Service
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import JointVelocityCommand, RobotState

TIMEOUT = 5.0
"""Longest wait for anything over loopback, [s]; far above the ~1 ms it takes."""

KEYS = Keys("testbot")

BLOCK = zenoh.CongestionControl.BLOCK
"""Tests publish bursts; with DROP (the realtime default) a burst may overflow the link's
small express queue, which is right for a control loop and wrong for a test that counts."""


@dataclass
class Pair:
    """Two connected peer sessions: ``a`` listens, ``b`` connects."""

    a: zenoh.Session
    b: zenoh.Session


@pytest.fixture
def pair() -> Iterator[Pair]:
    port = free_tcp_port()
    with (
        zenoh.open(make_config(listening_peer(port))) as a,
        zenoh.open(make_config(connecting_peer(port))) as b,
    ):
        yield Pair(a, b)


def state(seq: int, stamp: float = 1.0) -> RobotState:
    return RobotState(
        stamp=stamp,
        seq=seq,
        q=[0.1 * seq] * 6,
        qd=[0.0] * 6,
        robot_mode=RobotMode.RUNNING,
        safety_mode=SafetyMode.NORMAL,
        period=0.008,
    )


@dataclass
class Inbox:
    """Collects delivered messages; ``wait(n)`` blocks until n have arrived."""

    messages: list[RobotState] = field(default_factory=list)
    receipt_times: list[float] = field(default_factory=list)
    arrived: threading.Condition = field(default_factory=threading.Condition)

    def __call__(self, msg: RobotState, t_receive: float) -> None:
        with self.arrived:
            self.messages.append(msg)
            self.receipt_times.append(t_receive)
            self.arrived.notify_all()

    def wait(self, count: int) -> list[RobotState]:
        with self.arrived:
            ok = self.arrived.wait_for(lambda: len(self.messages) >= count, TIMEOUT)
        assert ok, f"only {len(self.messages)} of {count} messages arrived"
        return list(self.messages)


def matched(publisher: zenoh.Publisher) -> None:
    """Wait until the publisher sees a matching subscriber (declarations propagated)."""
    event = threading.Event()
    listener = publisher.declare_matching_listener(lambda status: status.matching and event.set())
    try:
        assert event.wait(TIMEOUT), "no matching subscriber"
    finally:
        listener.undeclare()


def test_typed_publisher_delivers_decoded_messages_with_seq(pair: Pair) -> None:
    settings = ServiceSettings(robot=KEYS.robot)
    inbox = Inbox()
    with (
        Node(pair.a, KEYS, Service.SIM, settings) as sim,
        Node(pair.b, KEYS, Service.CONTROLLER, settings) as controller,
    ):
        controller.subscribe(KEYS.robot_state, RobotState, inbox)
        pub = sim.publisher(KEYS.robot_state, congestion_control=BLOCK)
        matched(pub._publisher)
        before = time.monotonic()
        sent = []
        for k in range(20):
            msg = state(seq=pub.seq, stamp=0.008 * k)
            sent.append(msg)
            pub.put(msg)
        got = inbox.wait(20)
        stats = controller.stats[KEYS.robot_state]
    assert got == sent
    assert [m.seq for m in got] == list(range(20))
    assert pub.seq == 20
    assert all(before <= t <= time.monotonic() for t in inbox.receipt_times)
    assert inbox.receipt_times == sorted(inbox.receipt_times)
    assert stats.received == stats.delivered == 20
    assert stats.dropped == stats.gaps == stats.callback_errors == 0


def test_put_rejects_a_seq_other_than_the_next(pair: Pair) -> None:
    with Node(pair.a, KEYS, Service.SIM, ServiceSettings()) as sim:
        pub = sim.publisher(KEYS.robot_state)
        pub.put(state(seq=0))
        with pytest.raises(ParameterError, match="next seq of this publisher is 1"):
            pub.put(state(seq=5))
        assert pub.seq == 1
    with pytest.raises(NodeClosedError):
        pub.put(state(seq=1))


def test_bad_payloads_are_counted_and_dropped_and_the_subscriber_keeps_working(
    pair: Pair, caplog: pytest.LogCaptureFixture
) -> None:
    inbox = Inbox()
    garbage = [
        b"\xc1",  # a reserved msgpack byte
        b"not msgpack at all \xff\xfe",
        msgpack.packb([1, 2, 3]),  # valid msgpack, not a map
        encode(state(seq=0))[:-3],  # truncated
        msgpack.packb({**state(seq=0).__dict__, "q": [float("nan")] * 6}),  # NaN joint
        encode(JointVelocityCommand(stamp=0, seq=0, qd=[0] * 6, state_stamp=0, state_seq=0)),
    ]
    with Node(pair.b, KEYS, Service.CONTROLLER, ServiceSettings()) as controller:
        controller.subscribe(KEYS.robot_state, RobotState, inbox)
        raw = pair.a.declare_publisher(KEYS.robot_state, congestion_control=BLOCK)
        matched(raw)
        for payload in garbage:
            raw.put(payload)
        raw.put(encode(state(seq=0)))  # then a good one: it must still get through
        got = inbox.wait(1)
        stats = controller.stats[KEYS.robot_state]
    assert [m.seq for m in got] == [0]
    assert stats.received == len(garbage) + 1
    assert stats.decode_errors == len(garbage)
    assert stats.delivered == 1
    drops = [r for r in caplog.records if "bad payload" in r.getMessage()]
    # Rate-limited: six bad payloads within a second give one record, naming key and field.
    assert len(drops) == 1
    assert KEYS.robot_state in drops[0].getMessage()


def test_duplicates_and_out_of_order_are_dropped_gaps_and_restarts_counted(pair: Pair) -> None:
    inbox = Inbox()
    far_back = 40 + REORDER_WINDOW + 1
    sequence = [0, 1, 2, 2, 1, 5, 3, 6, far_back, 0, 1]
    with Node(pair.b, KEYS, Service.CONTROLLER, ServiceSettings()) as controller:
        controller.subscribe(KEYS.robot_state, RobotState, inbox)
        raw = pair.a.declare_publisher(KEYS.robot_state, congestion_control=BLOCK)
        matched(raw)
        for seq in sequence:
            raw.put(encode(state(seq=seq)))
        got = inbox.wait(8)
        stats = controller.stats[KEYS.robot_state]
    assert [m.seq for m in got] == [0, 1, 2, 5, 6, far_back, 0, 1]
    assert stats.duplicates == 1  # the second 2
    assert stats.out_of_order == 2  # 1 after 2, 3 after 5
    assert stats.gaps == 2  # 2 -> 5 and 6 -> far_back
    assert stats.missed == 2 + (far_back - 7)
    assert stats.restarts == 1  # back to 0
    assert stats.received == len(sequence)


def test_a_publisher_restarting_far_behind_is_accepted(pair: Pair) -> None:
    inbox = Inbox()
    with Node(pair.b, KEYS, Service.CONTROLLER, ServiceSettings()) as controller:
        controller.subscribe(KEYS.robot_state, RobotState, inbox)
        raw = pair.a.declare_publisher(KEYS.robot_state, congestion_control=BLOCK)
        matched(raw)
        newest = 1000
        for seq in (newest, newest - REORDER_WINDOW, newest - REORDER_WINDOW - 1):
            raw.put(encode(state(seq=seq)))
        got = inbox.wait(2)
        stats = controller.stats[KEYS.robot_state]
    # REORDER_WINDOW behind is a late message; one further is a restarted publisher whose
    # first message (seq 0) was lost.
    assert [m.seq for m in got] == [newest, newest - REORDER_WINDOW - 1]
    assert stats.out_of_order == 1
    assert stats.restarts == 1


def test_callback_exceptions_are_caught_counted_and_later_messages_delivered(
    pair: Pair, caplog: pytest.LogCaptureFixture
) -> None:
    inbox = Inbox()

    def flaky(msg: RobotState, t_receive: float) -> None:
        if msg.seq % 2 == 0:
            raise RuntimeError(f"boom {msg.seq}")
        inbox(msg, t_receive)

    with Node(pair.b, KEYS, Service.CONTROLLER, ServiceSettings()) as controller:
        controller.subscribe(KEYS.robot_state, RobotState, flaky)
        raw = pair.a.declare_publisher(KEYS.robot_state, congestion_control=BLOCK)
        matched(raw)
        for seq in range(6):
            raw.put(encode(state(seq=seq)))
        got = inbox.wait(3)
        stats = controller.stats[KEYS.robot_state]
    assert [m.seq for m in got] == [1, 3, 5]
    assert stats.callback_errors == 3
    assert stats.delivered == 3
    assert any("RuntimeError: boom 0" in r.getMessage() for r in caplog.records)


def test_callbacks_of_one_node_never_run_concurrently(pair: Pair) -> None:
    """Two keys, published from two threads: the callbacks must never overlap in time."""
    inside = 0
    overlaps = 0
    count = 0
    done = threading.Event()
    per_key = 50
    guard = threading.Lock()

    def on_message(msg: RobotState | JointVelocityCommand, t_receive: float) -> None:
        nonlocal inside, overlaps, count
        with guard:
            inside += 1
            overlaps += inside > 1
        # Hold the callback long enough for the other thread's callback to try to enter.
        deadline = time.perf_counter() + 2e-4
        while time.perf_counter() < deadline:
            pass
        with guard:
            inside -= 1
            count += 1
            if count == 2 * per_key:
                done.set()

    with (
        Node(pair.a, KEYS, Service.SIM, ServiceSettings()) as sim,
        Node(pair.b, KEYS, Service.CONTROLLER, ServiceSettings()) as controller,
    ):
        controller.subscribe(KEYS.robot_state, RobotState, on_message)
        controller.subscribe(KEYS.joint_velocity_cmd, JointVelocityCommand, on_message)
        states = sim.publisher(KEYS.robot_state, congestion_control=BLOCK)
        commands = sim.publisher(KEYS.joint_velocity_cmd, congestion_control=BLOCK)
        matched(states._publisher)
        matched(commands._publisher)

        def publish_states() -> None:
            for _ in range(per_key):
                states.put(state(seq=states.seq))

        def publish_commands() -> None:
            for _ in range(per_key):
                commands.put(
                    JointVelocityCommand(
                        stamp=0.0, seq=commands.seq, qd=[0.0] * 6, state_stamp=0.0, state_seq=0
                    )
                )

        threads = [
            threading.Thread(target=publish_states),
            threading.Thread(target=publish_commands),
        ]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(TIMEOUT)
        assert done.wait(TIMEOUT), f"{count} of {2 * per_key} delivered"
    assert overlaps == 0


def test_config_queryable_answers_the_settings_in_force(pair: Pair) -> None:
    settings = ServiceSettings(robot=KEYS.robot, mode="lockstep", robot_rate_hz=125.0)
    with (
        Node(pair.a, KEYS, Service.SAFETY, settings) as safety,
        AliveWatcher(pair.b, KEYS) as watcher,
    ):
        safety.announce()
        # The queryable is declared before the token: once the token is seen, it answers.
        assert watcher.wait_alive({"safety"}, TIMEOUT) == {"safety"}
        replies = list(pair.b.get(KEYS.config(Service.SAFETY), timeout=TIMEOUT))
    assert len(replies) == 1
    sample = replies[0].ok
    assert sample is not None
    assert str(sample.key_expr) == KEYS.config(Service.SAFETY)
    answered = msgpack.unpackb(sample.payload.to_bytes())
    assert answered == settings.model_dump(mode="json")
    assert answered["mode"] == "lockstep"
    assert answered["robot_rate_hz"] == 125.0
    assert answered["zenoh"]["mode"] == "client"


def test_liveliness_appears_on_announce_and_disappears_on_close(pair: Pair) -> None:
    changes: list[tuple[str, bool]] = []
    with AliveWatcher(pair.b, KEYS, on_change=lambda s, a: changes.append((s, a))) as watcher:
        node = Node(pair.a, KEYS, Service.SENSOR_IO, ServiceSettings())
        # Declared but not announced: not alive (not ready for its inputs yet).
        assert wait_for_alive(pair.b, KEYS, {"sensor_io"}, timeout=0.2) == set()
        node.announce()
        assert wait_for_alive(pair.b, KEYS, {Service.SENSOR_IO}, TIMEOUT) == {"sensor_io"}
        assert watcher.wait_alive({"sensor_io"}, TIMEOUT) == {"sensor_io"}
        node.close()
        assert watcher.wait_gone({"sensor_io"}, TIMEOUT) == frozenset()
        assert watcher.alive == frozenset()
        node.close()  # idempotent
    assert changes == [("sensor_io", True), ("sensor_io", False)]
    with pytest.raises(NodeClosedError):
        node.announce()


def test_liveliness_of_a_closed_session_disappears(pair: Pair) -> None:
    port = free_tcp_port()
    with (
        zenoh.open(make_config(listening_peer(port))) as watcher_session,
        AliveWatcher(watcher_session, KEYS) as watcher,
    ):
        session = zenoh.open(make_config(connecting_peer(port)))
        node = Node(session, KEYS, Service.SIM, ServiceSettings())
        node.announce()
        assert watcher.wait_alive({"sim"}, TIMEOUT) == {"sim"}
        session.close()  # the process "dies" without closing its node
        assert watcher.wait_gone({"sim"}, TIMEOUT) == frozenset()


def test_subscribing_twice_to_one_key_is_rejected(pair: Pair) -> None:
    with Node(pair.a, KEYS, Service.SIM, ServiceSettings()) as node:
        node.subscribe(KEYS.robot_state, RobotState, Inbox())
        with pytest.raises(ParameterError, match="already subscribes"):
            node.subscribe(KEYS.robot_state, RobotState, Inbox())


def test_unknown_service_is_rejected(pair: Pair) -> None:
    with pytest.raises(ParameterError, match="not one of"):
        Node(pair.a, KEYS, "planner", ServiceSettings())

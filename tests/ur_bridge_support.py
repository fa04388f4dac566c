"""Helpers of the ur_bridge tests (test-only): the bridge's main() in a thread with a FakeRobot,
and a controller double that answers its states over real Zenoh."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import zenoh
from comanip.services.runtime import make_config
from comanip.services.ur_bridge.__main__ import UrBridgeSettings, main
from comanip.services.ur_bridge.fake import Call, FakeRobot
from runtime_support import connecting_peer, free_tcp_port, listening_peer

from comanip.codec import decode, encode
from comanip.keys import Keys
from comanip.messages import JointVelocityCommand, RobotState

WAIT = 20.0
"""Longest wait for anything the bridge should do within milliseconds [s]: a bound that only a
hung bridge misses, on a loaded 2-core machine."""

START_TIMEOUT = 30.0
"""Longest wait for the bridge's first state [s] (a Zenoh session opens in well under 1 s)."""


def calls_after(calls: list[Call], t: float, name: str | None = None) -> list[Call]:
    """The calls after ``t`` [s], only those named ``name`` if given."""
    return [c for c in calls if c.t > t and (name is None or c.name == name)]


def wait_speedj(fake: FakeRobot, after: float, count: int = 1) -> None:
    """Wait for ``count`` speedJ calls after ``after`` [s] (at most :data:`WAIT`)."""
    ok = fake.wait_for(lambda calls: len(calls_after(calls, after, "speedJ")) >= count, WAIT)
    assert ok, f"no {count} speedJ after t={after:.3f}"


def wait_stop(fake: FakeRobot, after: float) -> None:
    """Wait for a speedStop call after ``after`` [s] (at most :data:`WAIT`)."""
    ok = fake.wait_for(lambda calls: bool(calls_after(calls, after, "speedStop")), WAIT)
    assert ok, f"no speedStop after t={after:.3f}"


@dataclass(frozen=True)
class Stamped:
    """A message and ``time.monotonic()`` when the test got (or put) it."""

    msg: Any
    t: float


class ControllerDouble:
    """Answers every RobotState with a command (``mode = "answer"``), says nothing
    (``"silent"``), or, from a timer at the robot's rate, repeats a command answering one old
    state (``"old"``: fresh by receive time, computed before a stop)."""

    def __init__(
        self, session: zenoh.Session, keys: Keys, qd: tuple[float, ...], rate_hz: float
    ) -> None:
        self.qd = qd
        self.mode = "answer"
        self.old_stamp = 0.0
        self.period = 1.0 / rate_hz
        self.changed = threading.Condition()
        self.states: list[Stamped] = []
        self.sent_by_bridge: list[Stamped] = []
        self.published: list[Stamped] = []
        self._seq = 0
        self._publisher = session.declare_publisher(
            keys.joint_velocity_cmd, priority=zenoh.Priority.REAL_TIME, express=True
        )
        self._subscribers = [
            session.declare_subscriber(keys.robot_state, self._on_state),
            session.declare_subscriber(keys.joint_velocity_sent, self._on_sent),
        ]
        self._closed = threading.Event()
        self._pump = threading.Thread(target=self._pump_old, daemon=True)
        self._pump.start()

    def _on_state(self, sample: zenoh.Sample) -> None:
        t = time.monotonic()
        state = decode(sample.payload.to_bytes(), RobotState)
        with self.changed:
            self.states.append(Stamped(state, t))
            if self.mode == "answer":
                self._put(state.stamp, state.seq)
            self.changed.notify_all()

    def _on_sent(self, sample: zenoh.Sample) -> None:
        t = time.monotonic()
        sent = decode(sample.payload.to_bytes(), JointVelocityCommand)
        with self.changed:
            self.sent_by_bridge.append(Stamped(sent, t))
            self.changed.notify_all()

    def _pump_old(self) -> None:
        while not self._closed.wait(self.period):
            with self.changed:
                if self.mode == "old":
                    self._put(self.old_stamp, 0)

    def _put(self, state_stamp: float, state_seq: int) -> None:
        command = JointVelocityCommand(
            stamp=state_stamp, seq=self._seq, qd=self.qd, state_stamp=state_stamp,
            state_seq=state_seq,
        )  # fmt: skip
        self._publisher.put(encode(command))
        self._seq += 1
        self.published.append(Stamped(command, time.monotonic()))

    def set_mode(self, mode: str, old_stamp: float | None = None) -> float:
        """Switch mode; returns the publish time of the last command put before it [s]."""
        with self.changed:
            if old_stamp is not None:
                self.old_stamp = old_stamp
            self.mode = mode
            return self.published[-1].t if self.published else float("-inf")

    def wait_for(self, predicate: Callable[[ControllerDouble], bool], timeout: float) -> bool:
        with self.changed:
            return self.changed.wait_for(lambda: predicate(self), timeout)

    def close(self) -> None:
        self._closed.set()
        self._pump.join()
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self._publisher.undeclare()


@dataclass
class RunningBridge:
    fake: FakeRobot
    controller: ControllerDouble
    settings: UrBridgeSettings
    errors: list[BaseException]
    session: zenoh.Session
    """The test's own session, a peer of the bridge's (the controller double's)."""


@contextmanager
def running_bridge(
    robot: str, rate_hz: float, qd: tuple[float, ...], **settings: Any
) -> Iterator[RunningBridge]:
    """The bridge's main() in a thread with a FakeRobot, and a ControllerDouble connected to
    it; on exit the bridge is stopped and joined (the test checks ``errors``)."""
    port = free_tcp_port()
    bridge_settings = UrBridgeSettings(
        robot=robot,
        zenoh=listening_peer(port),
        robot_rate_hz=rate_hz,
        backend="fake",
        **settings,
    )
    fake = FakeRobot(rate_hz)
    stop = threading.Event()
    errors: list[BaseException] = []

    def target() -> None:
        try:
            main(make_config(bridge_settings.zenoh), bridge_settings, stop, robot=fake)
        except BaseException as exc:  # reported by the test
            errors.append(exc)

    thread = threading.Thread(target=target, name="ur_bridge", daemon=True)
    thread.start()
    with zenoh.open(make_config(connecting_peer(port))) as session:
        controller = ControllerDouble(session, Keys(robot), qd, rate_hz)
        try:
            assert controller.wait_for(lambda c: len(c.states) > 0, START_TIMEOUT), errors
            yield RunningBridge(fake, controller, bridge_settings, errors, session)
        finally:
            stop.set()
            thread.join(START_TIMEOUT)
            controller.close()
    assert not thread.is_alive(), "the bridge did not return after stop"

"""ur_bridge follows latched faults, over real Zenoh with the FakeRobot double: it latches
``command_lost`` (kept across a restart through its fault file), holds the arm while a live
peer reports a fault, latches ``peer_lost_<service>`` for a watched service, and moves again
only after a reset, for commands answering states published after it."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import zenoh
from comanip.services.runtime.faults import read_fault_file
from ur_bridge_support import (
    WAIT,
    RunningBridge,
    calls_after,
    running_bridge,
    wait_speedj,
    wait_stop,
)

from comanip.codec import decode, encode
from comanip.keys import Keys
from comanip.messages import FaultStatus

HELD_STATES = 60
"""States the bridge must publish, answered by motion commands, without a speedJ, to count as
holding the arm (0.5 s at 125 Hz)."""

QD = (0.05,) * 6


def _assert_holds(bridge: RunningBridge, since: float) -> None:
    """The controller double answers HELD_STATES states after ``since`` and no speedJ goes
    out (the first period may still race one that ur_rtde refuses)."""
    controller = bridge.controller
    assert controller.mode == "answer"
    assert controller.wait_for(
        lambda c: sum(1 for s in c.states if s.t > since) >= HELD_STATES, WAIT
    )
    moved = [c for c in calls_after(bridge.fake.calls(), since, "speedJ") if c.result]
    assert not moved, moved[:3]


class StatusWatch:
    """Every FaultStatus the bridge publishes on ``fault/ur_bridge``."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.changed = threading.Condition()
        self.statuses: list[FaultStatus] = []
        self._sub = session.declare_subscriber(keys.fault("ur_bridge"), self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        status = decode(sample.payload.to_bytes(), FaultStatus)
        with self.changed:
            self.statuses.append(status)
            self.changed.notify_all()

    def wait_code(self, code: str) -> FaultStatus:
        with self.changed:
            ok = self.changed.wait_for(
                lambda: bool(self.statuses) and code in self.statuses[-1].faults, WAIT
            )
            assert ok, self.statuses[-1:] or "no status"
            return self.statuses[-1]


def _reset(session: zenoh.Session, keys: Keys) -> FaultStatus:
    """Send the reset query; the bridge's answer (its status after the reset)."""
    for reply in session.get(keys.reset, timeout=5.0):
        assert reply.ok is not None, reply.err
        status = decode(reply.ok.payload.to_bytes(), FaultStatus)
        if status.service == "ur_bridge":
            return status
    raise AssertionError("the bridge did not answer the reset")


def _resumes_after(bridge: RunningBridge, t_reset: float) -> None:
    """Motion again after the reset, only for commands answering states stamped after it
    (the stamps are this process's monotonic clock: the bridge runs in a thread here)."""
    wait_speedj(bridge.fake, t_reset, count=5)
    controller = bridge.controller
    assert controller.wait_for(lambda c: any(s.t > t_reset for s in c.sent_by_bridge), WAIT)
    resumed = [s.msg for s in controller.sent_by_bridge if s.t > t_reset]
    assert resumed and all(m.state_stamp > t_reset for m in resumed)


def _lose_commands(bridge: RunningBridge, watch: StatusWatch) -> FaultStatus:
    """Silence the controller double until the bridge latches command_lost."""
    t_last = bridge.controller.set_mode("silent")
    status = watch.wait_code("command_lost")
    stops = calls_after(bridge.fake.calls(), t_last, "speedStop")
    assert stops, "latched without stopping the arm"
    assert status.stamp - t_last > 0.1  # command_loss_fault_s: a short gap only stops
    return status


def test_lost_commands_latch_hold_through_a_restart_and_clear_on_reset(tmp_path: Path) -> None:
    fault_file = tmp_path / "ur_bridge.faults.json"
    with running_bridge("urb-lost", 125.0, QD, fault_file=fault_file) as bridge:
        keys = Keys("urb-lost")
        watch = StatusWatch(bridge.session, keys)
        wait_speedj(bridge.fake, 0.0, count=10)
        _lose_commands(bridge, watch)
        assert "command_lost" in read_fault_file(fault_file)
        # The controller answers again: the arm stays at rest, the bridge reports why.
        bridge.controller.set_mode("answer")
        t_back = time.monotonic()
        _assert_holds(bridge, t_back)
        assert watch.statuses[-1].faults == ("command_lost",)
        assert 0.0 <= watch.statuses[-1].input_ages["command"] < 0.1  # flowing again
        assert not bridge.errors
    # A new bridge (a restart) reads the fault back and holds from its first period.
    with running_bridge("urb-lost", 125.0, QD, fault_file=fault_file) as bridge:
        watch = StatusWatch(bridge.session, keys)
        _assert_holds(bridge, 0.0)
        watch.wait_code("command_lost")
        t_reset = time.monotonic()
        assert _reset(bridge.session, keys).faults == ()
        _resumes_after(bridge, t_reset)
        assert read_fault_file(fault_file) == {}
        assert not bridge.errors


def test_a_reset_while_no_command_comes_clears_and_waits_for_fresh_commands() -> None:
    """The `comanip calibrate` case: the controller was stopped, the bridge latched
    command_lost, a person resets before anything commands the arm again. The old commands are
    forgotten: nothing is lost again until commands flow anew, and then only fresh ones move."""
    with running_bridge("urb-keep", 125.0, QD) as bridge:
        keys = Keys("urb-keep")
        watch = StatusWatch(bridge.session, keys)
        wait_speedj(bridge.fake, 0.0, count=10)
        _lose_commands(bridge, watch)
        t_reset = time.monotonic()
        assert _reset(bridge.session, keys).faults == ()
        # Still silent, well past command_loss_fault_s: no new latch, no motion.
        assert bridge.controller.wait_for(
            lambda c: sum(1 for s in c.states if s.t > t_reset) >= HELD_STATES, WAIT
        )
        assert not calls_after(bridge.fake.calls(), t_reset, "speedJ")
        with watch.changed:
            assert watch.changed.wait_for(
                lambda: any(st.stamp > t_reset + 0.3 for st in watch.statuses), WAIT
            )
            assert all(not st.faults for st in watch.statuses if st.stamp > t_reset)
        bridge.controller.set_mode("answer")
        _resumes_after(bridge, t_reset)
        assert not bridge.errors


@contextmanager
def _peer(session: zenoh.Session, keys: Keys, service: str, alive: bool) -> Iterator[PeerDouble]:
    peer = PeerDouble(session, keys, service, alive)
    try:
        yield peer
    finally:
        peer.close()


class PeerDouble:
    """Another service: its liveliness token (if ``alive``) and its FaultStatus, republished
    at 10 Hz like a service's heartbeat (faster than the 2 Hz one, to keep the test short)."""

    def __init__(self, session: zenoh.Session, keys: Keys, service: str, alive: bool) -> None:
        self.service = service
        self.faults: tuple[str, ...] = ()
        self._pub = session.declare_publisher(keys.fault(service))
        self._token = session.liveliness().declare_token(keys.alive(service)) if alive else None
        self._lock = threading.Lock()
        self._seq = 0
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._beat, daemon=True)
        self._thread.start()

    def report(self, faults: tuple[str, ...]) -> None:
        with self._lock:
            self.faults = faults
        self._put()

    def die(self) -> None:
        if self._token is not None:
            self._token.undeclare()
            self._token = None

    def _put(self) -> None:
        with self._lock:
            self._seq += 1
            status = FaultStatus(
                stamp=time.monotonic(), seq=self._seq, service=self.service, faults=self.faults
            )
            self._pub.put(encode(status))

    def _beat(self) -> None:
        while not self._closed.wait(0.1):
            self._put()

    def close(self) -> None:
        self._closed.set()
        self._thread.join()
        self.die()
        self._pub.undeclare()


def test_a_live_peers_fault_holds_the_arm_until_it_clears() -> None:
    with running_bridge("urb-peer", 125.0, QD) as bridge:
        keys = Keys("urb-peer")
        wait_speedj(bridge.fake, 0.0, count=10)
        # A report from a service with no liveliness token is a stale leftover: ignored.
        with _peer(bridge.session, keys, "safety", alive=False) as ghost:
            ghost.report(("ft_saturated_tool",))
            t_ghost = time.monotonic()
            wait_speedj(bridge.fake, t_ghost + 0.3, count=10)
        with _peer(bridge.session, keys, "sensor_io", alive=True) as sensor_io:
            time.sleep(0.3)  # the token reaches the bridge's watcher
            sensor_io.report(("ft_saturated_tool",))
            t_fault = time.monotonic()
            wait_stop(bridge.fake, t_fault)
            _assert_holds(bridge, t_fault + 0.1)
            # The peer's fault is reset (its report clears): motion for fresh commands only.
            sensor_io.report(())
            t_clear = time.monotonic()
            _resumes_after(bridge, t_clear)
        assert not bridge.errors


def test_a_watched_peer_that_dies_latches_peer_lost_until_it_is_back_and_reset() -> None:
    with running_bridge("urb-watch", 125.0, QD, watch=("controller",)) as bridge:
        keys = Keys("urb-watch")
        watch = StatusWatch(bridge.session, keys)
        wait_speedj(bridge.fake, 0.0, count=10)
        with _peer(bridge.session, keys, "controller", alive=True) as controller:
            time.sleep(0.3)  # seen alive
            t_dead = time.monotonic()
            controller.die()
            watch.wait_code("peer_lost_controller")
            wait_stop(bridge.fake, t_dead)
            _assert_holds(bridge, t_dead + 0.1)
            assert _reset(bridge.session, keys).faults == ("peer_lost_controller",)
        with _peer(bridge.session, keys, "controller", alive=True):
            time.sleep(0.3)  # back
            _assert_holds(bridge, time.monotonic())
            t_reset = time.monotonic()
            assert _reset(bridge.session, keys).faults == ()
            _resumes_after(bridge, t_reset)
        assert not bridge.errors

"""A delay or a drop of one key's messages, by a proxy between the peers, holds the arm.

sensor_io runs under another robot name, so nothing reaches it, or comes back from it, except
through a proxy in the test session: robot state and raw readings are relayed at once from the
stack to sensor_io; its compensated wrenches are relayed back, either at once, or delayed by
``DELAY_S`` (more than 3 robot periods), or dropped. The stack runs in realtime (the hand drags
the arm in free space); the services' ``main()`` run in threads, Zenoh peers on loopback.

Checked: with the wrenches relayed at once the arm moves; delayed or dropped, the controller
holds (zero commands) and the arm comes to rest; a drop latches ``input_lost_tool``, so the arm
stays at rest when the relay is healthy again, until a reset; after the reset it moves. (A late
tool wrench also starves safety, which matches inputs by stamp, so a delay may latch
``input_lost_safety`` too: both end with a reset.)
"""

from __future__ import annotations

import heapq
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import zenoh
from comanip.services.lab.scenario_io import default_scenario
from comanip.services.runtime import AliveWatcher, make_config
from comanip.services.sim.control import SimRun
from integration_support import (
    SERVICES,
    TEST_SESSION,
    Recorder,
    peer_mesh,
    running_services,
    stack_settings,
)

from comanip.codec import decode, encode
from comanip.keys import Keys, Sensor
from comanip.messages import FaultStatus, JointVelocityCommand, RobotState

DELAY_S = 0.06  # [s]: 7.5 periods at 125 Hz, past the 3-period deadline of every input
MOVING_QD = 0.03  # [rad/s]: the hand drags the arm
REST_QD = 5e-3  # [rad/s]
WAIT_S = 15.0


class Proxy:
    """Relays keys between two robots' prefixes; wrenches back with a mode: pass, delay, drop."""

    def __init__(self, session: zenoh.Session, stack: Keys, inner: Keys) -> None:
        self.mode = "pass"
        self._session = session
        self._queue: list[tuple[float, int, str, bytes]] = []
        self._n = 0
        self._cv = threading.Condition()
        self._stop = False
        self._subs = [
            session.declare_subscriber(stack.robot_state, self._forward(inner.robot_state)),
            *(
                session.declare_subscriber(stack.ft_raw(s), self._forward(inner.ft_raw(s)))
                for s in Sensor
            ),
            *(
                session.declare_subscriber(inner.ft_wrench(s), self._back(stack.ft_wrench(s)))
                for s in Sensor
            ),
        ]
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _forward(self, key: str):  # type: ignore[no-untyped-def]
        def on_sample(sample: zenoh.Sample) -> None:
            self._session.put(key, bytes(sample.payload))

        return on_sample

    def _back(self, key: str):  # type: ignore[no-untyped-def]
        def on_sample(sample: zenoh.Sample) -> None:
            if self.mode == "drop":
                return
            payload = bytes(sample.payload)
            if self.mode == "pass":
                self._session.put(key, payload)
                return
            with self._cv:
                self._n += 1
                heapq.heappush(self._queue, (time.monotonic() + DELAY_S, self._n, key, payload))
                self._cv.notify()

        return on_sample

    def _run(self) -> None:
        with self._cv:
            while not self._stop:
                if not self._queue:
                    self._cv.wait(0.1)
                    continue
                due, _, key, payload = self._queue[0]
                wait = due - time.monotonic()
                if wait > 0:
                    self._cv.wait(wait)
                    continue
                heapq.heappop(self._queue)
                self._session.put(key, payload)

    def close(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join()
        for sub in self._subs:
            sub.undeclare()  # type: ignore[no-untyped-call]


@contextmanager
def proxied_stack(tmp_path: Path) -> Iterator[tuple[zenoh.Session, Keys, Recorder, Proxy]]:
    keys, inner = Keys("proxy_stack"), Keys("proxy_inner")
    scenario = default_scenario("guiding")
    mesh = peer_mesh([*SERVICES, TEST_SESSION])
    settings = stack_settings(
        scenario,
        tmp_path,
        mode="realtime",
        robot=keys.robot,
        zenoh_settings=mesh,
        overrides={"sim": {"duration_s": 120.0, "wait_for": ("safety", "controller")}},
    )
    settings = {
        **settings,
        "sensor_io": settings["sensor_io"].model_copy(update={"robot": inner.robot}),
    }
    with zenoh.open(make_config(mesh[TEST_SESSION])) as session:
        rec = Recorder()
        rec.subscribe(session, keys.robot_state, RobotState)
        rec.subscribe(session, keys.joint_velocity_cmd, JointVelocityCommand)
        proxy = Proxy(session, keys, inner)
        with AliveWatcher(session, keys) as watcher, running_services(settings) as threads:
            assert watcher.wait_alive(["sim", "safety", "controller"], 20.0) == {
                "sim",
                "safety",
                "controller",
            }, {n: t.error for n, t in threads.items()}
            session.put(keys.sim_run, encode(SimRun(stamp=0.0, seq=0, duration_s=120.0)))
            try:
                yield session, keys, rec, proxy
            finally:
                proxy.close()
        rec.close()


def _moving(rec: Recorder, key: str, after: float) -> bool:
    states = [m for m in rec.received[key] if m.t > after]
    return len(states) > 5 and all(float(np.max(np.abs(m.msg.qd))) > MOVING_QD for m in states[-3:])


def _at_rest(rec: Recorder, key: str, after: float) -> bool:
    states = [m for m in rec.received[key] if m.t > after]
    return len(states) > 10 and all(float(np.max(np.abs(m.msg.qd))) < REST_QD for m in states[-10:])


def _reset(session: zenoh.Session, keys: Keys) -> dict[str, tuple[str, ...]]:
    answers = {}
    for reply in session.get(keys.reset, timeout=2.0):
        if reply.ok is not None:
            status = decode(bytes(reply.ok.payload), FaultStatus)
            answers[status.service] = status.faults
    return answers


@pytest.mark.parametrize("mode", ["delay", "drop"])
def test_a_delayed_or_dropped_wrench_key_holds_the_arm(tmp_path: Path, mode: str) -> None:
    with proxied_stack(tmp_path) as (session, keys, rec, proxy):
        state_key, cmd_key = keys.robot_state, keys.joint_velocity_cmd
        assert rec.wait_for(lambda r: _moving(r, state_key, 0.0), WAIT_S), (
            "the hand did not move it"
        )
        t_cut = time.monotonic()
        proxy.mode = mode
        assert rec.wait_for(lambda r: _at_rest(r, state_key, t_cut), WAIT_S), "did not come to rest"
        assert rec.wait_for(
            lambda r: sum(c.t > t_cut + 0.2 for c in r.received[cmd_key]) > 10, WAIT_S
        )
        commands = [c for c in rec.received[cmd_key] if c.t > t_cut + 0.2]
        assert commands and all(not any(c.msg.qd) for c in commands), "the controller did not hold"
        time.sleep(0.3)
        proxy.mode = "pass"  # the relay is healthy again
        t_back = time.monotonic()
        time.sleep(1.0)
        if mode == "drop":
            # Lost for longer than 0.1 s: latched, at rest until a reset.
            assert _at_rest(rec, state_key, t_back), "moved again before a reset"
        answers = _reset(session, keys)
        assert answers and not any(answers.values()), answers
        t_reset = time.monotonic()
        assert rec.wait_for(lambda r: _moving(r, state_key, t_reset), WAIT_S), (
            "no motion after reset"
        )

"""Helpers of the recorder tests (test-only): messages with known stamps, a publisher thread."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import zenoh

from comanip.codec import encode
from comanip.keys import Keys, Sensor
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import CompensatedWrench, FaultStatus, Message, RawWrench, RobotState

KEYS = Keys()


def state(i: int) -> RobotState:
    """The ``i``-th robot state: stamp 8 ms a tick, values that differ each message."""
    q = [0.01 * i + j for j in range(6)]
    return RobotState(
        stamp=0.008 * i,
        seq=i,
        q=q,
        qd=[-v for v in q],
        robot_mode=RobotMode.RUNNING,
        safety_mode=SafetyMode.NORMAL,
        period=0.008,
    )


def raw(i: int) -> RawWrench:
    return RawWrench(stamp=0.005 * i, seq=i, sensor=Sensor.TOOL, wrench=[i, 1, 2, 3, 4, 0.5 * i])


def wrench(i: int) -> CompensatedWrench:
    return CompensatedWrench(
        stamp=0.005 * i,
        seq=i,
        sensor=Sensor.TOOL,
        wrench_sensor=[0, 0, -i, 0, 0, 0],
        wrench_world=[0, 0, i, 0, 0, 0],
        wrench_world_rate=[0.0] * 6,
        in_contact=i % 2 == 1,
        normal=(0.0, 0.0, 1.0) if i % 2 == 1 else None,
        force_peak=float(i) if i % 3 else None,
        state_stamp=0.008 * i,
    )


def fault(i: int) -> FaultStatus:
    return FaultStatus(stamp=0.5 * i, seq=i, service="safety", input_ages={"state": 0.001 * i})


MAKERS: dict[str, Callable[[int], Message]] = {
    KEYS.robot_state: state,
    KEYS.ft_raw(Sensor.TOOL): raw,
    KEYS.ft_wrench(Sensor.TOOL): wrench,
    KEYS.fault("safety"): fault,
}
"""What :class:`Publisher` sends on each key: message ``i`` of each key in turn."""

FOREIGN_KEY = "comanip/ur5/lab/note"
"""A key comanip does not define: recorded with no schema; payload ``b"note <i>"``."""


class Publisher:
    """Publishes message ``i`` of every key of :data:`MAKERS` (and the foreign key) every
    ``period_s`` in a thread, until stopped; remembers when each round went out."""

    def __init__(self, session: zenoh.Session, period_s: float) -> None:
        self.session = session
        self.period_s = period_s
        self.sent_at: list[float] = []
        self.stop = threading.Event()
        self.publishers = {key: session.declare_publisher(key) for key in MAKERS}
        self.publishers[FOREIGN_KEY] = session.declare_publisher(FOREIGN_KEY)
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        i = 0
        start = time.monotonic()
        while not self.stop.is_set():
            for key, make in MAKERS.items():
                self.publishers[key].put(encode(make(i)))
            self.publishers[FOREIGN_KEY].put(f"note {i}".encode())
            self.sent_at.append(time.monotonic())
            i += 1
            self.stop.wait(max(0.0, start + i * self.period_s - time.monotonic()))

    def __enter__(self) -> Publisher:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(5.0)
        for publisher in self.publishers.values():
            publisher.undeclare()

    @property
    def rounds(self) -> int:
        return len(self.sent_at)

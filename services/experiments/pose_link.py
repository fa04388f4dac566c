"""A :class:`~.pose_driver.PoseDriver` on a Zenoh session: a thread answers the newest state (in
realtime one answer a period, late states skipped; in lockstep every state, as the sim waits),
and the raw readings go to the driver."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import zenoh

from comanip.codec import encode
from comanip.keys import Keys, Sensor
from comanip.messages import RawWrench, RobotState

from ..runtime.closing import Closing
from ..runtime.decoding import decoding
from .pose_driver import PoseDriver


class DriverLink(Closing):
    """A :class:`PoseDriver` on a Zenoh session: states and raw readings in, commands out.

    Args:
        session: An open session.
        keys: The robot's keys.
        driver: The driver.
        extra: More (key, callback) subscriptions held as long as the link (e.g. sensor_io's).
    """

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        driver: PoseDriver,
        extra: list[tuple[str, Callable[[zenoh.Sample], None]]] | None = None,
    ) -> None:
        self.driver = driver
        # As the controller's: the last hop before the robot moves, sent at once, not batched.
        self._publisher = session.declare_publisher(
            keys.joint_velocity_cmd, priority=zenoh.Priority.REAL_TIME, express=True
        )
        self._changed = threading.Condition()
        self._newest: RobotState | None = None
        self._closing = False
        subscriptions = [
            (keys.robot_state, decoding(RobotState, self._on_state)),
            *((keys.ft_raw(s), decoding(RawWrench, driver.on_raw)) for s in Sensor),
            *(extra or []),
        ]
        self._subscribers: list[Any] = [session.declare_subscriber(k, f) for k, f in subscriptions]
        self._thread = threading.Thread(target=self._answer, name="pose-driver", daemon=True)
        self._thread.start()

    def _on_state(self, state: RobotState) -> None:
        with self._changed:
            self._newest = state
            self._changed.notify_all()

    def _answer(self) -> None:
        while True:
            with self._changed:
                self._changed.wait_for(lambda: self._newest is not None or self._closing)
                if self._closing:
                    return
                state, self._newest = self._newest, None
            command = self.driver.on_state(state) if state is not None else None
            if command is not None:
                self._publisher.put(encode(command))

    def stop_motion(self) -> None:
        """Publish a zero command answering the newest state (if the driver ever commanded):
        after it, the robot's command watchdog keeps the arm stopped."""
        command = self.driver.stop_command()
        if command is not None:
            self._publisher.put(encode(command))

    def close(self) -> None:
        with self._changed:
            self._closing = True
            self._changed.notify_all()
        self._thread.join(timeout=5.0)
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self._publisher.undeclare()  # type: ignore[no-untyped-call]

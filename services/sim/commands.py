"""The sim's inbox of joint-velocity commands: the newest by what it answers, and an event per
lockstep answer. The sim's own process fills it from the command key, the composed deployment
from its in-process controller as well.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from comanip.messages import JointVelocityCommand


class CommandInbox:
    """The newest joint-velocity command, and an event per lockstep answer.

    Newest by what it answers, not by arrival: a command answering an older state than the
    one kept (reordered on the way), or the same command again (duplicated), is dropped.
    """

    def __init__(self) -> None:
        self.latest: JointVelocityCommand | None = None
        self.t_receive = -np.inf
        self.t_fresh = -np.inf  # last time a command was fresh by its stamp (or first came)
        self.answered = threading.Condition()
        self.dropped = 0

    def on_command(self, msg: JointVelocityCommand, t_receive: float) -> None:
        with self.answered:
            kept = self.latest
            if kept is not None and (msg.state_stamp, msg.seq) <= (kept.state_stamp, kept.seq):
                self.dropped += 1
                return
            if kept is None:
                self.t_fresh = t_receive
            self.latest, self.t_receive = msg, t_receive
            self.answered.notify_all()

    def forget(self) -> None:
        """As before the first command (a reset cleared command_lost; under the node lock)."""
        with self.answered:
            self.latest, self.t_receive, self.t_fresh = None, -np.inf, -np.inf

    def mark_fresh(self, t: float) -> None:
        """The newest command was fresh by its stamp at ``t`` (monotonic) [s]."""
        with self.answered:
            if self.latest is not None:
                self.t_fresh = t

    def newest(self) -> tuple[JointVelocityCommand | None, float]:
        """The newest command and its receive time, read together (a reset may forget both)."""
        with self.answered:
            return self.latest, self.t_receive

    def stopped(self, timeout: float) -> bool:
        """Commands had come, and the newest is older than ``timeout`` [s]."""
        with self.answered:
            return self.latest is not None and time.monotonic() - self.t_receive > timeout

    def wait_for(
        self, stamp: float, timeout: float, stop: threading.Event
    ) -> JointVelocityCommand | None:
        """The command answering the state stamped ``stamp``; None after ``timeout`` [s]."""
        deadline = time.monotonic() + timeout
        with self.answered:
            while not (self.latest is not None and self.latest.state_stamp == stamp):
                remaining = deadline - time.monotonic()
                if remaining <= 0.0 or stop.is_set():
                    return None
                self.answered.wait(min(remaining, 0.1))
            return self.latest

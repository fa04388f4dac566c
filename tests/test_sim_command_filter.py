"""The sim applies only fresh commands: never a reordered, duplicated or late one.

What a network between lab PCs can do to the controller's commands that TCP does not hide from
Zenoh (a link that heals delivers a burst of old commands; a second path, a replay or a
restarted publisher may duplicate or reorder them) is played here straight into the realtime
loop (``run_realtime``, a real :class:`SimCore`, publishers and fault monitor stubbed):

* a command answering an older state than the one kept, or the same command again, is dropped;
* a command that answers a state older than 3 periods is not applied, whenever it arrives, and
  commands that stay that stale for longer than 0.1 s latch ``command_lost``.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np
from comanip.services.sim.__main__ import SimSettings
from comanip.services.sim.commands import CommandInbox
from comanip.services.sim.core import SimCore, TickOutput
from comanip.services.sim.loops import run_realtime

from comanip.messages import JointVelocityCommand
from comanip.scenario import Scenario

QD = (0.2, 0.0, 0.0, 0.0, 0.0, 0.0)


def command(state_stamp: float, seq: int, qd: tuple[float, ...] = QD) -> JointVelocityCommand:
    return JointVelocityCommand(
        stamp=state_stamp, seq=seq, qd=qd, state_stamp=state_stamp, state_seq=seq
    )


def test_a_reordered_or_duplicated_command_is_dropped() -> None:
    commands = CommandInbox()
    commands.on_command(command(1.0, 10), 0.0)
    commands.on_command(command(0.5, 9), 0.1)  # older state, arrived later
    commands.on_command(command(1.0, 10), 0.2)  # the same again
    latest, t_receive = commands.newest()
    assert latest is not None and (latest.state_stamp, t_receive) == (1.0, 0.0)
    assert commands.dropped == 2
    commands.on_command(command(1.008, 11), 0.3)
    assert commands.newest()[0] == command(1.008, 11)


class _Faults:
    def __init__(self) -> None:
        self.codes: list[tuple[str, str]] = []
        self.resets = 0

    @property
    def blocked(self) -> str | None:
        return ",".join(c for c, _ in self.codes) or None

    def latch(self, code: str, detail: str, *, since_reset: int | None = None) -> None:
        self.codes.append((code, detail))

    def count_output(self) -> None:
        pass

    def set_input_ages(self, ages: Any) -> None:
        pass


class _Pubs:
    """Answers every state with a command, as a controller would, ``lag_s`` late in stamp."""

    def __init__(self, commands: CommandInbox, lag_s: float) -> None:
        self.commands, self.lag_s = commands, lag_s
        self.qd: list[float] = []

    def tick(self, out: TickOutput, deadline: float | None = None) -> None:
        del deadline
        stamp = out.state.stamp - self.lag_s
        if stamp >= 0.0:  # the answer to the state lag_s ago, arriving now
            self.commands.on_command(command(stamp, len(self.qd)), time.monotonic())
        self.qd.append(float(np.max(np.abs(out.state.qd))))


def _run(lag_s: float, seconds: float) -> tuple[_Pubs, _Faults]:
    core = SimCore(Scenario(robot_rate_hz=125.0))
    commands = CommandInbox()
    pubs, faults = _Pubs(commands, lag_s), _Faults()
    settings = SimSettings()
    run_realtime(core, pubs, commands, seconds, settings, threading.Event(), faults)  # type: ignore[arg-type]
    return pubs, faults


def test_commands_answering_states_up_to_2_periods_old_move_the_arm() -> None:
    """A round trip of 16 ms (5 ms of latency each way between the PCs, and then some) is
    ridden out at 125 Hz: no hold, no latch."""
    pubs, faults = _run(lag_s=2 / 125.0, seconds=0.5)
    assert not faults.codes and max(pubs.qd) > 0.1


def test_commands_answering_states_older_than_3_periods_never_move_it_and_latch() -> None:
    pubs, faults = _run(lag_s=4 / 125.0, seconds=0.5)  # 4 periods: arrives at once, but stale
    assert max(pubs.qd) < 1e-6, "a stale command was applied"
    assert [c for c, _ in faults.codes][:1] == ["command_lost"], faults.codes
    assert "answer states" in faults.codes[0][1]

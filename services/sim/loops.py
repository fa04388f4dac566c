"""The sim's two loops over :class:`.core.SimCore`, whatever carries its ticks.

:func:`run_lockstep` publishes tick k, then steps only when the command answering tick k is
in the :class:`.commands.CommandInbox`. :func:`run_realtime` paces the ticks by the wall clock
and steps on the newest command that is fresh (at most ``command_timeout_periods`` old, by
receipt and by the state it answers), else on zero velocity, as the UR's ``speedStop``; it
latches ``command_lost`` when commands stop. Each tick goes to a :class:`TickSink`: the sim's
own publishers (``__main__``) or the composed deployment's pipeline
(:mod:`comanip.services.composed`).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Final, Protocol

import numpy as np

from comanip.messages import JointVelocityCommand

from ..runtime.component import Faults
from .commands import CommandInbox
from .core import SimCore, TickOutput

log = logging.getLogger("comanip.sim")


class TickSink(Protocol):
    """Where the sim's ticks go."""

    def tick(self, out: TickOutput, deadline: float | None = None) -> None:
        """A new tick: its raw samples, truth and state; ``deadline``: realtime, the
        ``time.monotonic()`` at which the next step takes the newest command [s]."""
        ...

    def resend_state(self, out: TickOutput) -> None:
        """The tick's state again (lockstep: its answer is late)."""
        ...


class LoopSettings(Protocol):
    """The sim's settings the loops read (``SimSettings``)."""

    @property
    def lockstep_timeout_s(self) -> float: ...
    @property
    def lockstep_resend_s(self) -> float: ...
    @property
    def command_timeout_periods(self) -> float: ...
    @property
    def command_loss_fault_s(self) -> float: ...


def run_lockstep(
    core: SimCore,
    pubs: TickSink,
    commands: CommandInbox,
    duration: float,
    settings: LoopSettings,
    stop: threading.Event,
) -> None:
    out = core.initial_output()
    pubs.tick(out)
    end_tick = round(duration / core.period)
    while core.tick < end_tick and not stop.is_set():
        command = _await_answer(out, pubs, commands, settings, stop)
        if command is None:
            return
        out = core.step_tick(np.asarray(command.qd))
        pubs.tick(out)


def _await_answer(
    out: TickOutput,
    pubs: TickSink,
    commands: CommandInbox,
    settings: LoopSettings,
    stop: threading.Event,
) -> JointVelocityCommand | None:
    """The command for this tick. A state (or what it caused) lost on the way, as at start-up
    while the peers' subscriptions are still propagating, is answered by sending the state
    again every ``lockstep_resend_s``; the services answer a stamp once."""
    deadline = time.monotonic() + settings.lockstep_timeout_s
    while not stop.is_set():
        command = commands.wait_for(out.state.stamp, settings.lockstep_resend_s, stop)
        if command is not None:
            return command
        if time.monotonic() > deadline:
            raise TimeoutError(
                f"no command answered tick {out.state.seq} within {settings.lockstep_timeout_s} s"
            )
        log.warning("no answer to tick %d yet: sending its state again", out.state.seq)
        pubs.resend_state(out)
    return None


def run_realtime(
    core: SimCore,
    pubs: TickSink,
    commands: CommandInbox,
    duration: float | None,
    settings: LoopSettings,
    stop: threading.Event,
    faults: Faults,
) -> None:
    out = core.initial_output()
    pubs.tick(out)
    timeout = settings.command_timeout_periods * core.period
    next_tick = time.monotonic() + core.period
    while not stop.is_set() and (duration is None or core.time < duration):
        # Pacing by the wall clock is what realtime mode means: wait for the tick's instant.
        if stop.wait(max(0.0, next_tick - time.monotonic())):
            break
        next_tick += core.period
        # A reset between this read and the latch forgets these commands: the latch then
        # does nothing (since_reset), or it would stand again right after the reset.
        resets = faults.resets
        latest, t_receive = commands.newest()
        now = time.monotonic()
        age = now - t_receive
        # Fresh by its stamp too: the state it answers, on this sim's own clock, at most
        # `timeout` old. A command held up on the way (latency, a stall, a burst after a link
        # heals) answers an old state and is never applied, whenever it arrives.
        stamp_age = core.time - latest.state_stamp if latest is not None else np.inf
        if latest is not None and stamp_age <= timeout:
            commands.mark_fresh(now)
        unfresh = now - commands.t_fresh
        if latest is not None and unfresh > max(settings.command_loss_fault_s, timeout):
            why = f"no joint-velocity command for {age:.3f} s"
            if age <= timeout:
                why = f"joint-velocity commands answer states {stamp_age:.3f} s old"
            faults.latch("command_lost", why, since_reset=resets)
        fresh = latest is not None and age <= timeout and stamp_age <= timeout
        fresh = fresh and faults.blocked is None
        qd = np.asarray(latest.qd) if fresh and latest is not None else np.zeros(6)
        out = core.step_tick(qd)
        pubs.tick(out, next_tick)
        faults.count_output()
        faults.set_input_ages({"command": age} if latest is not None else {})
    if stop.is_set():
        _come_to_rest(core, pubs, out, next_tick)


STOP_REST_QD: Final = 1e-3
"""[rad/s]: at rest, for the stop on the way out (as ur_bridge's speedStop waits)."""

STOP_MAX_S: Final = 1.0
"""Longest the sim spends bringing its arm to rest on the way out, [s] (0.5 s at 2 rad/s² from
the 1 rad/s the operator's pull never reaches, plus the servo's lag)."""


def _come_to_rest(core: SimCore, pubs: TickSink, out: TickOutput, next_tick: float) -> None:
    """Asked to stop while running: zero commands, paced as in realtime, until the arm is at
    rest, publishing the states (as ur_bridge's ``speedStop`` at exit decelerates the arm)."""
    end_tick = core.tick + math.ceil(STOP_MAX_S / core.period)
    while float(np.max(np.abs(out.state.qd))) > STOP_REST_QD and core.tick < end_tick:
        time.sleep(max(0.0, next_tick - time.monotonic()))
        next_tick += core.period
        out = core.step_tick(np.zeros(6))
        pubs.tick(out)
    log.info("stopping: the arm at rest at t = %.3f s", core.time)

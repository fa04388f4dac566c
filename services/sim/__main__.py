"""sim as a Zenoh service: the MuJoCo UR5 speaking the same keys as ur_bridge.

Realtime: ticks paced by the wall clock; a command older than ``command_timeout_periods``
robot periods (receiver clock) is replaced by zero velocity, as the UR's ``speedStop``.
Lockstep: publishes tick k, then steps only when the command answering tick k arrives.

Run: ``python -m comanip.services.sim --config sim.toml``.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Final

import numpy as np
import zenoh
from pydantic import Field

from comanip.experiments.scenario_io import load_scenario
from comanip.keys import Keys, Sensor, Service
from comanip.messages import JointVelocityCommand
from comanip.scenario import Scenario

from ..runtime import (
    AliveWatcher,
    FaultMonitor,
    Node,
    ServiceSettings,
    TypedPublisher,
    run_service,
    service_settings_config,
)
from .control import RunState, SimRun, SimStatus
from .core import SimCore, TickOutput

log = logging.getLogger("comanip.sim")


class SimSettings(ServiceSettings):
    """Settings of the sim service (environment prefix ``COMANIP_SIM_``)."""

    model_config = service_settings_config(Service.SIM)

    autostart: bool = Field(
        True, description="Start at once (else wait for a SimRun message on …/sim/run)."
    )
    duration_s: float | None = Field(
        None,
        gt=0.0,
        description="Run length [s]; None: the scenario's in lockstep, forever in realtime.",
    )
    wait_for: tuple[str, ...] = Field(
        ("sensor_io", "safety", "controller"),
        description="Services whose liveliness the sim waits for before its first tick.",
    )
    start_timeout_s: float = Field(30.0, gt=0.0, description="How long to wait for them [s].")
    lockstep_timeout_s: float = Field(
        10.0, gt=0.0, description="Lockstep: wall time to wait for a tick's command [s]."
    )
    lockstep_resend_s: float = Field(
        0.5, gt=0.0, description="Lockstep: send a tick's state again after this wall time [s]."
    )
    command_timeout_periods: float = Field(
        3.0, gt=0.0, description="Realtime: a command older than this many periods is zero."
    )
    publish_truth: bool = Field(True, description="Publish ground truth on …/sim/truth.")
    clock_start_s: float = Field(
        0.0,
        ge=0.0,
        description="The world's clock at sim time 0 [s]: the sensors' drift goes on from there "
        "(the experiments set it to where their calibration ended).",
    )
    command_loss_fault_s: float = Field(
        0.1,
        ge=0.0,
        description="Realtime: commands that had been arriving and then stop for longer than "
        "this [s] (and than command_timeout_periods, when the arm already stops) latch "
        "command_lost.",
    )


class _Publishers:
    def __init__(self, node: Node, keys: Keys, truth: bool) -> None:
        self.raw = {s: node.publisher(keys.ft_raw(s)) for s in Sensor}
        self.state = node.publisher(keys.robot_state)
        self.truth: TypedPublisher | None = node.publisher(keys.sim_truth) if truth else None
        self.status = node.publisher(keys.sim_status)
        self._raw_seq = (-1, -1)

    def tick(self, out: TickOutput) -> None:
        # Raw samples and truth before the state: sensor_io publishes on the state and must have
        # the tick's samples by then (one session, one priority: delivered in this order).
        for raw in out.raw:
            pub = self.raw[Sensor(raw.sensor)]
            pub.put(raw.model_copy(update={"seq": pub.seq}))
        if self.truth is not None:
            self.truth.put(out.truth)
        # The state names the samples published before it: in lockstep sensor_io waits for
        # them, so it answers every run's tick k with the same samples (deterministic).
        self._raw_seq = (self.raw[Sensor.HANDLE].seq - 1, self.raw[Sensor.TOOL].seq - 1)
        self.resend_state(out)

    def resend_state(self, out: TickOutput) -> None:
        """Publish the tick's state (again): a new message seq, the same stamp and content."""
        update = {"seq": self.state.seq, "raw_seq": self._raw_seq}
        self.state.put(out.state.model_copy(update=update))

    def report(self, state: RunState, core: SimCore, detail: str = "") -> None:
        self.status.put(
            SimStatus(
                stamp=core.time,
                seq=self.status.seq,
                state=state,
                ticks=core.tick,
                sim_time=core.time,
                detail=detail,
            )
        )


class _Commands:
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


def run_lockstep(
    core: SimCore,
    pubs: _Publishers,
    commands: _Commands,
    duration: float,
    settings: SimSettings,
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
    pubs: _Publishers,
    commands: _Commands,
    settings: SimSettings,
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
    pubs: _Publishers,
    commands: _Commands,
    duration: float | None,
    settings: SimSettings,
    stop: threading.Event,
    faults: FaultMonitor,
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
        pubs.tick(out)
        faults.count_output()
        faults.set_input_ages({"command": age} if latest is not None else {})
    if stop.is_set():
        _come_to_rest(core, pubs, out, next_tick)


STOP_REST_QD: Final = 1e-3
"""[rad/s]: at rest, for the stop on the way out (as ur_bridge's speedStop waits)."""

STOP_MAX_S: Final = 1.0
"""Longest the sim spends bringing its arm to rest on the way out, [s] (0.5 s at 2 rad/s² from
the 1 rad/s the operator's pull never reaches, plus the servo's lag)."""


def _come_to_rest(core: SimCore, pubs: _Publishers, out: TickOutput, next_tick: float) -> None:
    """Asked to stop while running: zero commands, paced as in realtime, until the arm is at
    rest, publishing the states (as ur_bridge's ``speedStop`` at exit decelerates the arm)."""
    end_tick = core.tick + math.ceil(STOP_MAX_S / core.period)
    while float(np.max(np.abs(out.state.qd))) > STOP_REST_QD and core.tick < end_tick:
        time.sleep(max(0.0, next_tick - time.monotonic()))
        next_tick += core.period
        out = core.step_tick(np.zeros(6))
        pubs.tick(out)
    log.info("stopping: the arm at rest at t = %.3f s", core.time)


def main(conf: zenoh.Config, settings: SimSettings, stop: threading.Event) -> None:
    keys = Keys(settings.robot)
    scenario = load_scenario(settings.scenario) if settings.scenario else Scenario()
    if settings.robot_rate_hz is not None:
        scenario = scenario.model_copy(update={"robot_rate_hz": settings.robot_rate_hz})
        scenario = Scenario.model_validate(scenario.model_dump())
    core = SimCore(scenario, clock_start_s=settings.clock_start_s)
    commands = _Commands()

    def on_reset(cleared: tuple[str, ...]) -> None:
        # The commands before a reset of command_lost are history (as in ur_bridge): nothing
        # is lost again until commands flow anew, e.g. from a controller that arms after
        # `comanip calibrate --connect` drove the arm and stopped. So are commands that had
        # stopped before a reset that came ahead of the latch (comanip up resets right after
        # its own calibration): otherwise they would latch command_lost just after it.
        stale = settings.command_timeout_periods * core.period
        if "command_lost" in cleared or commands.stopped(stale):
            commands.forget()

    with (
        zenoh.open(conf) as session,
        Node(session, keys, Service.SIM, settings) as node,
        FaultMonitor(
            session,
            node,
            Service.SIM,
            settings.fault_file,
            watch=settings.wait_for,
            on_reset=on_reset,
        ) as faults,
    ):
        pubs = _Publishers(node, keys, settings.publish_truth)
        start = threading.Event()
        run_request: list[float] = []

        def on_run(msg: SimRun, t_receive: float) -> None:
            del t_receive
            run_request.append(msg.duration_s)
            start.set()

        node.subscribe(keys.joint_velocity_cmd, JointVelocityCommand, commands.on_command)
        node.subscribe(keys.sim_run, SimRun, on_run)
        with AliveWatcher(session, keys) as watcher:
            node.announce()
            missing = set(settings.wait_for) - watcher.wait_alive(
                settings.wait_for, settings.start_timeout_s, stop
            )
            if stop.is_set():
                return
            if missing:
                raise TimeoutError(f"services not alive after start_timeout_s: {sorted(missing)}")
        # Lockstep: a first state lost before the subscriptions arrive would never be answered.
        # Realtime publishes a state every tick, and may run with nobody listening yet.
        unmatched = [
            pub.key
            for pub in (pubs.state, *pubs.raw.values())
            if settings.mode == "lockstep" and not pub.wait_matching(settings.start_timeout_s, stop)
        ]
        if stop.is_set():
            return
        if unmatched:
            raise TimeoutError(f"no subscriber known for {unmatched} after start_timeout_s")
        if settings.autostart:
            start.set()
        pubs.report("waiting", core)
        while not (start.is_set() or stop.is_set()):
            start.wait(0.1)  # an event wait, woken early by a SimRun; 0.1 s to notice a stop
        if stop.is_set():
            return
        duration = run_request[-1] if run_request else settings.duration_s
        pubs.report("running", core)
        try:
            if settings.mode == "lockstep":
                run_lockstep(core, pubs, commands, duration or scenario.duration_s, settings, stop)
            else:
                run_realtime(core, pubs, commands, duration, settings, stop, faults)
        except Exception as exc:
            pubs.report("failed", core, f"{type(exc).__name__}: {exc}"[:500])
            raise
        pubs.report("done", core)
        stop.wait()


if __name__ == "__main__":
    run_service(SimSettings, Service.SIM, main)

"""sim as a Zenoh service: the MuJoCo UR5 speaking the same keys as ur_bridge.

Realtime: ticks paced by the wall clock; a command older than ``command_timeout_periods``
robot periods (receiver clock) is replaced by zero velocity, as the UR's ``speedStop``.
Lockstep: publishes tick k, then steps only when the command answering tick k arrives.

Run: ``python -m comanip.services.sim --config sim.toml``.
"""

from __future__ import annotations

import logging
import threading
from typing import Protocol

import zenoh
from pydantic import Field

from comanip.keys import Keys, Sensor, Service
from comanip.messages import JointVelocityCommand, RawWrench, RobotState
from comanip.scenario import Scenario
from comanip.scenario_toml import load_scenario

from ..runtime import (
    AliveWatcher,
    FaultMonitor,
    Node,
    ServiceSettings,
    TypedPublisher,
    run_service,
    service_settings_config,
)
from .commands import CommandInbox
from .control import RunState, SimRun, SimStatus
from .core import SimCore, TickOutput
from .loops import TickSink, run_lockstep, run_realtime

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


class SimPublishers:
    """The sim's keys: raw samples, truth, state (numbered as published), status."""

    def __init__(self, node: Node, keys: Keys, truth: bool, *, observers: bool = False) -> None:
        # observers: published for whoever listens, skipped when nobody does (composed).
        def publisher(key: str) -> TypedPublisher:
            return node.publisher(key, observers=observers)

        self.raw = {s: publisher(keys.ft_raw(s)) for s in Sensor}
        self.state = publisher(keys.robot_state)
        self.truth: TypedPublisher | None = publisher(keys.sim_truth) if truth else None
        self.status = node.publisher(keys.sim_status)
        self._raw_seq = (-1, -1)

    def _numbered_state(self, out: TickOutput) -> RobotState:
        """The tick's state with the next ``seq`` and the samples published before it."""
        return out.state.model_copy(update={"seq": self.state.seq, "raw_seq": self._raw_seq})

    def numbered(self, out: TickOutput) -> tuple[list[RawWrench], RobotState]:
        """The tick's raw samples and state with the ``seq`` each is published with."""
        counts = {s: pub.seq for s, pub in self.raw.items()}
        raws = []
        for raw in out.raw:
            sensor = Sensor(raw.sensor)
            raws.append(raw.model_copy(update={"seq": counts[sensor]}))
            counts[sensor] += 1
        # The state names the samples published before it: in lockstep sensor_io waits for
        # them, so it answers every run's tick k with the same samples (deterministic).
        self._raw_seq = (counts[Sensor.HANDLE] - 1, counts[Sensor.TOOL] - 1)
        return raws, self._numbered_state(out)

    def send(self, raws: list[RawWrench], state: RobotState, out: TickOutput) -> None:
        """Publish what :meth:`numbered` gave: raw samples and truth before the state (sensor_io
        publishes on the state and must have the tick's samples by then; one session, one
        priority: delivered in this order)."""
        for raw in raws:
            self.raw[Sensor(raw.sensor)].put(raw)
        if self.truth is not None:
            self.truth.put(out.truth)
        self.state.put(state)

    def tick(self, out: TickOutput, deadline: float | None = None) -> None:
        del deadline  # the services answer in their own time
        self.send(*self.numbered(out), out)

    def resend_state(self, out: TickOutput) -> None:
        """Publish the tick's state (again): a new message seq, the same stamp and content."""
        self.state.put(self._numbered_state(out))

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


class SimHost(Protocol):
    """What runs the sim with other services in its process (the composed deployment)."""

    @property
    def hosted(self) -> frozenset[str]:
        """The services it runs in process: alive with the sim, not waited for."""
        ...

    @property
    def lock(self) -> threading.RLock:
        """The one lock of every node in the process."""
        ...

    def sink(self, pubs: SimPublishers, commands: CommandInbox) -> TickSink:
        """Where each tick goes: through the hosted services, then out to the observers."""
        ...


def main(conf: zenoh.Config, settings: SimSettings, stop: threading.Event) -> None:
    with zenoh.open(conf) as session:
        serve(session, settings, stop)


def serve(
    session: zenoh.Session,
    settings: SimSettings,
    stop: threading.Event,
    host: SimHost | None = None,
) -> None:
    """Run the sim on ``session`` until ``stop``: alone, or hosting services (``host``)."""
    keys = Keys(settings.robot)
    scenario = load_scenario(settings.scenario) if settings.scenario else Scenario()
    if settings.robot_rate_hz is not None:
        scenario = scenario.model_copy(update={"robot_rate_hz": settings.robot_rate_hz})
        scenario = Scenario.model_validate(scenario.model_dump())
    core = SimCore(scenario, clock_start_s=settings.clock_start_s)
    commands = CommandInbox()
    hosted = host.hosted if host is not None else frozenset()
    wait_for = tuple(s for s in settings.wait_for if s not in hosted)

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
        Node(session, keys, Service.SIM, settings, lock=host.lock if host else None) as node,
        FaultMonitor(
            session,
            node,
            Service.SIM,
            settings.fault_file,
            watch=settings.wait_for,
            on_reset=on_reset,
        ) as faults,
    ):
        pubs = SimPublishers(node, keys, settings.publish_truth, observers=host is not None)
        sink: TickSink = pubs if host is None else host.sink(pubs, commands)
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
            missing = set(wait_for) - watcher.wait_alive(wait_for, settings.start_timeout_s, stop)
            if stop.is_set():
                return
            if missing:
                raise TimeoutError(f"services not alive after start_timeout_s: {sorted(missing)}")
        # Lockstep: a first state lost before the subscriptions arrive would never be answered.
        # Realtime publishes a state every tick, and may run with nobody listening yet.
        unmatched = [
            pub.key
            for pub in (pubs.state, *pubs.raw.values())
            if settings.mode == "lockstep"
            and host is None
            and not pub.wait_matching(settings.start_timeout_s, stop)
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
                run_lockstep(core, sink, commands, duration or scenario.duration_s, settings, stop)
            else:
                run_realtime(core, sink, commands, duration, settings, stop, faults)
        except Exception as exc:
            pubs.report("failed", core, f"{type(exc).__name__}: {exc}"[:500])
            raise
        pubs.report("done", core)
        stop.wait()


if __name__ == "__main__":
    run_service(SimSettings, Service.SIM, main)

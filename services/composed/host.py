"""The composed host: sensor_io → safety → controller called in order on each robot state,
in the robot side's process, and every key published for observers after the command is out.

:class:`ComposedHost` gives each hosted component what its own process would have — a
:class:`~comanip.services.runtime.node.Node` (config queryable, liveliness token) and a
:class:`~comanip.services.runtime.faults.FaultMonitor` (latch, status, peers, reset) — all on
one Zenoh session and under one lock, so ``comanip status``, ``comanip reset`` and the
fault plane see the same services as in the process deployment. The tick's data never touch
Zenoh on the way to the command: :class:`ComposedTick` hands each message to the next
component directly, in the order the process deployment's messages arrive in lockstep:

1. the raw samples to sensor_io, then the state to sensor_io (its wrenches come out), safety
   and the controller;
2. each wrench to safety, then to the controller, and the safety command, once out, to the
   controller;
3. the command to the robot side's inbox;

then publishes the tick's raw samples, truth, state, wrenches, safety command and command, on
publishers that reach other sessions only (express; in realtime dropped under congestion, in
lockstep blocking, so a recorder misses nothing) and that skip a key nobody subscribes to.
"""

from __future__ import annotations

import logging
import threading
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import zenoh

from comanip.keys import Keys, Service
from comanip.messages import (
    CompensatedWrench,
    JointVelocityCommand,
    Message,
    RawWrench,
    RobotState,
    SafetyCommand,
)

from ..controller.__main__ import ControllerSettings
from ..controller.component import ControllerComponent
from ..controller.foreign_commands import ForeignCommands
from ..runtime.closing import Closing
from ..runtime.component_process import Component, component_monitor
from ..runtime.faults import FaultMonitor
from ..runtime.log_throttle import LOG_INTERVAL, LogThrottle
from ..runtime.node import Node, TypedPublisher
from ..runtime.settings import ServiceSettings
from ..safety.__main__ import SafetySettings
from ..safety.component import SafetyComponent
from ..sensor_io.__main__ import SensorIOSettings
from ..sensor_io.component import SensorIOComponent
from ..sensor_io.sources import make_source
from ..sim.commands import CommandInbox
from ..sim.core import TickOutput
from ..ur_bridge.loop import LatestCommand
from .realtime import GcInLoop, enter_realtime, lock_all_memory
from .timing import LoopTiming

log = logging.getLogger("comanip.composed")


class ComposedHost(Closing):
    """sensor_io, safety and the controller in process, with their nodes and fault monitors.

    Args:
        session: The process's one Zenoh session.
        sensor_io, safety, controller: Each component's settings (its own file, as in the
            process deployment).
        priority: SCHED_FIFO priority of the loop thread in realtime (0: none).
        lock_memory: mlockall in realtime, done here, before any state flows.
        timing_file: Where the loop's own timing goes at exit (realtime), or None.
    """

    def __init__(
        self,
        session: zenoh.Session,
        sensor_io: SensorIOSettings,
        safety: SafetySettings,
        controller: ControllerSettings,
        *,
        priority: int,
        lock_memory: bool,
        timing_file: Path | None,
    ) -> None:
        self._session = session
        self._sensor_io_settings = sensor_io
        self._lock = threading.RLock()
        self._keys = Keys(controller.robot)
        self.priority, self.timing_file = priority, timing_file
        if lock_memory and controller.mode == "realtime":
            lock_all_memory()
        connect = sensor_io.zenoh.connect
        self.sensor_io = SensorIOComponent(
            sensor_io.sensors.model_copy(update={"clock": sensor_io.mode}),
            sensor_io.params_file,
            connect[0] if connect else "ENDPOINT",
        )
        self.safety = SafetyComponent(safety.safety)
        self.controller = ControllerComponent(
            controller.control.model_copy(update={"clock": controller.mode}),
            controller.input_loss_fault_s,
            controller.arm_quiet_s,
        )
        self._sink: ComposedTick | BridgeTick | None = None
        self._stack = ExitStack()
        self._nodes: list[Node] = []
        self._publishers: dict[str, TypedPublisher] = {}
        try:
            self.faults_io = self._host(self.sensor_io, sensor_io)
            self.faults_safety = self._host(self.safety, safety)
            self.faults_controller = self._host(self.controller, controller)
            # Before arming, a command on the key is another publisher's (comanip calibrate
            # --connect): the gate waits for quiet. Ours go to other sessions only. Nothing
            # polls here, so the listener stays for the run (ours never reach it).
            self._foreign = ForeignCommands(session, self._nodes[-1], self.controller)
            self._foreign.start()
            self.pipeline = Pipeline(self)
            for node in self._nodes:
                node.announce()
        except BaseException:
            self._stack.close()
            raise

    def publisher(self, msg: Message, component: Component) -> TypedPublisher:
        """The observers' publisher of ``component``'s output ``msg``."""
        return self._publishers[component.output_key(self._keys, msg)]

    @property
    def hosted(self) -> frozenset[str]:
        """The services this process runs as components (the sim does not wait for them)."""
        return frozenset(c.service.value for c in (self.sensor_io, self.safety, self.controller))

    @property
    def lock(self) -> threading.RLock:
        return self._lock

    def sink(self, pubs: Any, commands: CommandInbox) -> ComposedTick:
        """The sim's tick sink (the sim is the robot side)."""
        self._sink = ComposedTick(self, pubs, commands)
        return self._sink

    def bridge_hooks(self, commands: LatestCommand) -> BridgeTick:
        """The bridge's period hooks (ur_bridge is the robot side)."""
        self._sink = BridgeTick(self, commands)
        return self._sink

    def start_sources(self) -> None:
        """Start sensor_io's raw-reading sources (a Net F/T, the UR's wrist sensor, the raw
        keys), delivering into the pipeline under the host lock: with ur_bridge, whose
        readings do not come with its ticks as the sim's do."""
        settings, node = self._sensor_io_settings, self._nodes[0]
        source = make_source(settings.sources, node, self._keys, settings.sensors.sensor_rate_hz)

        def deliver(raw: RawWrench, t_receive: float) -> None:
            with self._lock:
                self.pipeline.raw(raw, t_receive)

        self._stack.callback(source.close)  # closed before the nodes (the stack unwinds)
        source.start(deliver)

    def _host(self, component: Component, settings: ServiceSettings) -> FaultMonitor:
        """What ``component``'s own process would declare: its node, fault monitor and output
        publishers (observers only)."""
        node = Node(self._session, self._keys, component.service, settings, lock=self._lock)
        self._stack.enter_context(node)
        self._nodes.append(node)
        faults = self._stack.enter_context(
            component_monitor(self._session, node, component, settings)
        )
        for key in component.output_keys(self._keys):
            self._publishers[key] = node.publisher(key, observers=True)
        return faults

    def close(self) -> None:
        if self._sink is not None:
            self._sink.loop.close()
        self._foreign.close()
        self._stack.close()


class Pipeline:
    """One tick through the hosted components, in the process deployment's lockstep order (the
    module docstring); what they put out is kept for the observers, sent by :meth:`publish`."""

    def __init__(self, host: ComposedHost) -> None:
        self._host = host
        self._errors = LogThrottle(LOG_INTERVAL)
        self._sent: list[tuple[TypedPublisher, Message]] = []

    def raw(self, raw: RawWrench, t: float) -> None:
        """A raw sample to sensor_io (the sim's, or a device thread's: under the host lock)."""
        io = self._host.sensor_io
        self._guard(io.service, io.step, raw, t, self._host.faults_io)

    def tick(self, state: RobotState, t: float) -> JointVelocityCommand | None:
        """The state through sensor_io, safety and the controller; the controller's command."""
        host = self._host
        io, safety, controller = host.sensor_io, host.safety, host.controller
        f_io, f_safety, f_ctl = host.faults_io, host.faults_safety, host.faults_controller
        sent = self._sent
        command: JointVelocityCommand | None = None
        wrenches: list[CompensatedWrench] = self._guard(io.service, io.step, state, t, f_io) or []
        self._guard(safety.service, safety.step, state, t, f_safety)
        command = self._guard(controller.service, controller.step, state, t, f_ctl) or command
        for wrench in wrenches:
            sent.append((host.publisher(wrench, io), wrench))
            out: SafetyCommand | None = self._guard(
                safety.service, safety.step, wrench, t, f_safety
            )
            command = self._guard(controller.service, controller.step, wrench, t, f_ctl) or command
            if out is not None:
                sent.append((host.publisher(out, safety), out))
                command = self._guard(controller.service, controller.step, out, t, f_ctl) or command
        if command is not None:
            sent.append((host.publisher(command, controller), command))
        return command

    def publish(self) -> None:
        """Send what the components put out since the last call, for the observers."""
        sent, self._sent = self._sent, []
        for pub, msg in sent:
            pub.put(msg)

    def _guard(self, service: Service, step: Any, msg: Any, t: float, faults: Any) -> Any:
        """``step(msg, t, faults)``; an exception is logged (at most once a second) and the
        step gives nothing, as a callback's exception in the service's own process."""
        try:
            return step(msg, t, faults)
        except Exception:
            more = self._errors.allow((service.value, type(msg).__name__))
            if more is not None:
                log.exception(
                    "%s: failed to handle a %s%s", service.value, type(msg).__name__, more
                )
            return None


class LoopThread:
    """What the loop's thread does around its ticks in realtime: enter real time before the
    first one (:mod:`.realtime`), time each (:mod:`.timing`), collect garbage at quiet ends."""

    def __init__(self, host: ComposedHost) -> None:
        self._host = host
        self._timing = LoopTiming()
        self._gc: GcInLoop | None = None

    def before_tick(self) -> None:
        if self._gc is None:
            enter_realtime(self._host.priority)
            self._gc = GcInLoop()

    def after_tick(
        self, t_state: float, t_command: float | None, deadline: float, period: float
    ) -> None:
        self._timing.record(t_state, t_command, deadline)
        if self._gc is not None:
            self._gc.tick_done(deadline - time.monotonic(), period)

    def close(self) -> None:
        """The loop ended: the collector back, the timing to its file."""
        if self._gc is not None:
            self._gc.close()
            if self._host.timing_file is not None:
                self._timing.write(self._host.timing_file)


class ComposedTick:
    """The sim's :class:`~comanip.services.sim.loops.TickSink` in the composed deployment."""

    def __init__(self, host: ComposedHost, pubs: Any, commands: CommandInbox) -> None:
        self._host = host
        self._pubs = pubs
        self._commands = commands
        self._pipeline = host.pipeline
        self.loop = LoopThread(host)

    def tick(self, out: TickOutput, deadline: float | None = None) -> None:
        host = self._host
        if deadline is not None:
            self.loop.before_tick()
        t_state = time.monotonic()
        with host.lock:
            raws, state = self._pubs.numbered(out)
            for raw in raws:
                self._pipeline.raw(raw, t_state)
            command = self._pipeline.tick(state, t_state)
            t_command: float | None = None
            if command is not None:
                self._commands.on_command(command, t_state)
                t_command = time.monotonic()
            # The command is out: now the observers.
            self._pubs.send(raws, state, out)
            self._pipeline.publish()
        if deadline is not None:
            self.loop.after_tick(t_state, t_command, deadline, out.state.period)

    def resend_state(self, out: TickOutput) -> None:
        self._pubs.resend_state(out)


class BridgeTick:
    """ur_bridge's :class:`~comanip.services.ur_bridge.loop.PeriodHooks` in the composed
    deployment: each period's state through the components, so the period sends the command
    that answers its own state; their messages out once it is sent."""

    def __init__(self, host: ComposedHost, commands: LatestCommand) -> None:
        self._host = host
        self._commands = commands
        self.loop = LoopThread(host)
        self._t_state: float | None = None
        self._t_command: float | None = None

    def on_state(self, state: RobotState, now: float) -> None:
        self.loop.before_tick()
        self._t_state = time.monotonic()
        with self._host.lock:
            command = self._host.pipeline.tick(state, now)
            self._t_command = None
            if command is not None:
                self._commands.on_command(command, now)
                self._t_command = time.monotonic()

    def after_period(self, t_start: float, period: float) -> None:
        with self._host.lock:
            self._host.pipeline.publish()
        if self._t_state is None:
            return  # no state this period (the link is down): nothing was asked of the loop
        # The command must go out within its period: the deadline is the period's end.
        self.loop.after_tick(self._t_state, self._t_command, t_start + period, period)
        self._t_state = None

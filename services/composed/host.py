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
from comanip.messages import CompensatedWrench, JointVelocityCommand, Message, SafetyCommand

from ..controller.__main__ import ControllerSettings
from ..controller.component import ControllerComponent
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
from ..sim.commands import CommandInbox
from ..sim.core import TickOutput
from .realtime import GcInLoop, enter_realtime
from .timing import LoopTiming

log = logging.getLogger("comanip.composed")


class ComposedHost(Closing):
    """sensor_io, safety and the controller in process, with their nodes and fault monitors.

    Args:
        session: The process's one Zenoh session.
        sensor_io, safety, controller: Each component's settings (its own file, as in the
            process deployment).
        priority: SCHED_FIFO priority of the loop thread in realtime (0: none).
        lock_memory: mlockall in realtime.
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
        self._lock = threading.RLock()
        self._keys = keys = Keys(controller.robot)
        self.mode = controller.mode
        self.priority, self.lock_memory, self.timing_file = priority, lock_memory, timing_file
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
        self._sink: ComposedTick | None = None
        self._stack = ExitStack()
        self._nodes: list[Node] = []
        self._publishers: dict[str, TypedPublisher] = {}
        try:
            self.faults_io = self._host(self.sensor_io, sensor_io)
            self.faults_safety = self._host(self.safety, safety)
            self.faults_controller = self._host(self.controller, controller)
            # Before arming, a command on the key is another publisher's (comanip calibrate
            # --connect): the gate waits for quiet. Ours go to other sessions only.
            self._foreign = session.declare_subscriber(
                keys.joint_velocity_cmd, self._on_foreign_command
            )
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
        return frozenset({Service.SENSOR_IO.value, Service.SAFETY.value, Service.CONTROLLER.value})

    @property
    def lock(self) -> threading.RLock:
        return self._lock

    def sink(self, session: zenoh.Session, pubs: Any, commands: CommandInbox) -> ComposedTick:
        del session
        self._sink = ComposedTick(self, pubs, commands)
        return self._sink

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

    def _on_foreign_command(self, sample: zenoh.Sample) -> None:
        t_receive = time.monotonic()
        del sample  # not decoded: see the controller's own process
        if not self.controller.armed:
            with self._lock:
                self.controller.foreign_command(t_receive)

    def close(self) -> None:
        if self._sink is not None:
            self._sink.close()
        self._foreign.undeclare()  # type: ignore[no-untyped-call]
        self._stack.close()


class ComposedTick:
    """The sim's :class:`~comanip.services.sim.loops.TickSink` in the composed deployment."""

    def __init__(self, host: ComposedHost, pubs: Any, commands: CommandInbox) -> None:
        self._host = host
        self._pubs = pubs
        self._commands = commands
        self._errors = LogThrottle(LOG_INTERVAL)
        self._timing = LoopTiming()
        self._gc: GcInLoop | None = None
        self._realtime_entered = False

    def tick(self, out: TickOutput, deadline: float | None = None) -> None:
        host = self._host
        if deadline is not None and not self._realtime_entered:
            self._realtime_entered = True
            enter_realtime(host.priority, host.lock_memory)
            self._gc = GcInLoop()
        t_state = time.monotonic()
        sent: list[tuple[TypedPublisher, Message]] = []
        with host.lock:
            raws, state = self._pubs.numbered(out)
            command = self._pipeline(raws, state, t_state, sent)
            t_command: float | None = None
            if command is not None:
                self._commands.on_command(command, t_state)
                t_command = time.monotonic()
            # The command is out: now the observers.
            self._pubs.send(raws, state, out)
            for pub, msg in sent:
                pub.put(msg)
        if deadline is not None:
            self._timing.record(t_state, t_command, deadline)
            if self._gc is not None:
                self._gc.tick_done(deadline - time.monotonic(), out.state.period)

    def resend_state(self, out: TickOutput) -> None:
        self._pubs.resend_state(out)

    def close(self) -> None:
        """The loop ended: the collector back, the timing to its file."""
        if self._gc is not None:
            self._gc.close()
        if self._host.timing_file is not None and self._realtime_entered:
            self._timing.write(self._host.timing_file)

    def _pipeline(
        self,
        raws: list[Any],
        state: Any,
        t: float,
        sent: list[tuple[TypedPublisher, Message]],
    ) -> JointVelocityCommand | None:
        host = self._host
        io, safety, controller = host.sensor_io, host.safety, host.controller
        f_io, f_safety, f_ctl = host.faults_io, host.faults_safety, host.faults_controller
        command: JointVelocityCommand | None = None
        for raw in raws:
            self._guard(io.service, io.step, raw, t, f_io)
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

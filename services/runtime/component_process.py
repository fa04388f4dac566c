"""The process deployment's one adapter: any component as its own process over Zenoh.

:func:`run_component` is the ``main()`` of sensor_io, safety and the controller: it opens the
session, declares the service's :class:`~.node.Node` and
:class:`~.faults.FaultMonitor` (with the component's arming, reset and still-faulty hooks),
subscribes to the component's input keys, hands every decoded input to its ``step`` under the
node lock and publishes what comes out on the key the component names, then announces the
service and waits for the stop. A service with inputs that are not plain keys (sensor_io's
devices, the controller's listening for another publisher's commands) adds them through
``extras``. The robot side (sim, ur_bridge) is the tick's clock, not a step, and keeps its own
loop (``services/sim/loops.py``, ``services/ur_bridge/loop.py``).

The composed deployment (:mod:`comanip.services.composed`) runs the same components without
this adapter.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import zenoh

from comanip.keys import Keys, Service
from comanip.messages import Message

from .component import Faults
from .faults import Arming, FaultMonitor
from .node import Node, TypedPublisher
from .settings import ServiceSettings

Deliver = Callable[[Any, float], None]
"""``deliver(msg, t_receive)``: hand one input to the component (under the node lock)."""


class Component(Protocol):
    """What :func:`run_component` needs of a component."""

    @property
    def service(self) -> Service: ...

    def inputs(self, keys: Keys) -> Sequence[tuple[str, type[Message]]]:
        """The keys it takes, each with its message class."""
        ...

    def output_keys(self, keys: Keys) -> Sequence[str]:
        """The keys it publishes on."""
        ...

    def output_key(self, keys: Keys, msg: Message) -> str:
        """Which of them ``msg`` goes to."""
        ...

    def step(self, msg: Any, t_receive: float, faults: Faults) -> Any:
        """One input; a message, a list of them or None to publish."""
        ...

    def arming(self, faults: Faults) -> Arming:
        """Whether armed and why not."""
        ...

    def on_reset(self, cleared: tuple[str, ...]) -> None:
        """After a reset, with the codes it cleared."""
        ...

    def still_faulty(self, code: str) -> bool:
        """Keep ``code`` through a reset (its cause is still there)."""
        ...


class Extras(Protocol):
    """A service's inputs that are not plain keys; started once the subscriptions are."""

    def start(self, deliver: Deliver) -> None: ...

    def poll(self) -> None:
        """Called every 0.1 s from the main thread while the service runs."""
        ...

    def close(self) -> None: ...


ExtrasFactory = Callable[[zenoh.Session, Node], Extras]


def outputs_of(out: Any) -> Sequence[Message]:
    """A step's result as a list of messages."""
    if out is None:
        return ()
    if isinstance(out, list | tuple):
        return out
    return (out,)


def component_monitor(
    session: zenoh.Session, node: Node, component: Component, settings: ServiceSettings
) -> FaultMonitor:
    """``component``'s fault monitor on ``node``, with its arming, reset and still-faulty hooks."""
    faults = FaultMonitor(
        session,
        node,
        component.service,
        settings.fault_file,
        still_faulty=component.still_faulty,
        on_reset=component.on_reset,
        arming=lambda: component.arming(faults),
    )
    return faults


def run_component(
    conf: zenoh.Config,
    settings: ServiceSettings,
    component: Component,
    stop: threading.Event,
    extras: ExtrasFactory | None = None,
) -> None:
    """Run ``component`` as its own process's service until ``stop`` (see the module)."""
    keys = Keys(settings.robot)
    with (
        zenoh.open(conf) as session,
        Node(session, keys, component.service, settings) as node,
        component_monitor(session, node, component, settings) as faults,
    ):
        publishers: dict[str, TypedPublisher] = {
            key: node.publisher(key) for key in component.output_keys(keys)
        }

        def on_message(msg: Any, t_receive: float) -> None:
            for out in outputs_of(component.step(msg, t_receive, faults)):
                publishers[component.output_key(keys, out)].put(out)

        for key, model in component.inputs(keys):
            node.subscribe(key, model, on_message)
        extra = extras(session, node) if extras is not None else None
        try:
            if extra is not None:
                extra.start(on_message)
            node.announce()
            while not stop.wait(0.1):
                if extra is not None:
                    extra.poll()
        finally:
            if extra is not None:
                extra.close()  # before the node: a device thread must not outlive it

"""Helpers of the integration tests (test-only): the four services' ``main()`` in threads of this
process, each a Zenoh peer of a full loopback mesh, and a recorder of what they publish.

Topology: every session (the services and the test's own) listens on its own loopback port and
connects to every other one, multicast off. Each pair of peers is then linked as soon as the
second of the two opens, in a few milliseconds (a star, where the peers find each other by
gossip through the hub, takes a Zenoh connect retry, about a second), and every message goes
peer to peer in one hop, as with ``comanip up --zenoh-mode peer``.
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, TypeVar

import msgpack
import zenoh
from comanip.services.composed.__main__ import run as composed_run
from comanip.services.controller.__main__ import ControllerSettings
from comanip.services.controller.__main__ import main as controller_main
from comanip.services.experiments.runner import service_settings
from comanip.services.lab.json_files import write_json
from comanip.services.runtime import ServiceSettings, ZenohSettings, make_config
from comanip.services.safety.__main__ import SafetySettings
from comanip.services.safety.__main__ import main as safety_main
from comanip.services.sensor_io.__main__ import SensorIOSettings
from comanip.services.sensor_io.__main__ import main as sensor_io_main
from comanip.services.sim.__main__ import SimSettings
from comanip.services.sim.__main__ import main as sim_main
from comanip.services.sim.sensors import true_handle_params, true_tool_params
from runtime_support import endpoint, free_tcp_port

from comanip.codec import DecodeError, decode
from comanip.keys import Keys, Sensor
from comanip.messages import Message
from comanip.scenario import Scenario, true_tool
from comanip.scenario_toml import save_scenario

SERVICES = ("sim", "sensor_io", "safety", "controller")
"""The four services of a simulated stack; the sim is started last (it waits for the others)."""

TEST_SESSION = "test"
"""Name of the test's own session in the mesh."""

MainFunction = Callable[[zenoh.Config, Any, threading.Event], None]

MAINS: Mapping[str, tuple[type[ServiceSettings], MainFunction]] = {
    "sim": (SimSettings, sim_main),
    "sensor_io": (SensorIOSettings, sensor_io_main),
    "safety": (SafetySettings, safety_main),
    "controller": (ControllerSettings, controller_main),
}

M = TypeVar("M", bound=Message)


def perfect_calibration(scenario: Scenario) -> dict[str, Any]:
    """The parameter file a perfect calibration at t = 0 would write: the world's own loads
    and offsets. For tests of transport and faults, which need compensated wrenches but not a
    calibration run; only a test may read the world (the services never do)."""
    world_tool = true_tool(scenario.tool, scenario.rig)
    tool = true_tool_params(world_tool, scenario.tool_sensor, 0.0)
    handle = true_handle_params(world_tool, scenario.handle_sensor, 0.0)
    return {Sensor.TOOL.value: tool.to_dict(), Sensor.HANDLE.value: handle.to_dict()}


def peer_mesh(names: Sequence[str]) -> dict[str, ZenohSettings]:
    """One peer configuration per name: each listens on a free loopback port of its own and
    connects to every other one (multicast scouting off)."""
    endpoints = {name: endpoint(free_tcp_port()) for name in names}
    return {
        name: ZenohSettings(
            mode="peer",
            listen=(own,),
            connect=tuple(other for peer, other in endpoints.items() if peer != name),
        )
        for name, own in endpoints.items()
    }


def stack_settings(
    scenario: Scenario,
    workdir: Path,
    *,
    mode: str,
    robot: str,
    zenoh_settings: Mapping[str, ZenohSettings],
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, ServiceSettings]:
    """The settings of the four services for ``scenario``, as the experiment runner derives
    them (:func:`service_settings`, calibrated sensor parameters), built with keyword arguments.
    """
    scenario_path = save_scenario(scenario, workdir / "scenario.toml")
    params_file = workdir / "sensor_params.json"
    write_json(params_file, perfect_calibration(scenario))
    own = service_settings(scenario, params_file)
    built: dict[str, ServiceSettings] = {}
    for name in SERVICES:
        settings_class, _ = MAINS[name]
        values = {**own[name], **(overrides or {}).get(name, {})}
        built[name] = settings_class(
            robot=robot,
            mode=mode,
            zenoh=zenoh_settings[name],
            robot_rate_hz=scenario.robot_rate_hz,
            scenario=scenario_path,
            **values,
        )
    return built


class ServiceThread:
    """One service's ``main(conf, settings, stop)`` in a daemon thread, with its own stop event.

    An exception escaping ``main`` is kept in :attr:`error` (the test asserts there is none).
    """

    def __init__(self, name: str, settings: ServiceSettings) -> None:
        self.name = name
        self.settings = settings
        self.stop = threading.Event()
        self.error: BaseException | None = None
        _, self._main = MAINS[name]
        self.thread = threading.Thread(target=self._run, name=f"service-{name}", daemon=True)

    def _run(self) -> None:
        try:
            self._main(make_config(self.settings.zenoh), self.settings, self.stop)
        except BaseException as exc:  # reported by the test, not swallowed
            self.error = exc

    def start(self) -> None:
        self.thread.start()

    def is_alive(self) -> bool:
        return self.thread.is_alive()


class ComposedThread(ServiceThread):
    """The composed deployment (sim with sensor_io, safety and the controller) in one thread,
    on the sim's Zenoh settings; normal priority and no memory locking (this is pytest's
    process)."""

    def __init__(self, settings: Mapping[str, ServiceSettings]) -> None:
        super().__init__("sim", settings["sim"])
        self.all_settings = settings

    def _run(self) -> None:
        s = self.all_settings
        try:
            composed_run(
                s["sim"],  # type: ignore[arg-type]
                s["sensor_io"],  # type: ignore[arg-type]
                s["safety"],  # type: ignore[arg-type]
                s["controller"],  # type: ignore[arg-type]
                self.stop,
                priority=0,
                lock_memory=False,
            )
        except BaseException as exc:  # reported by the test, not swallowed
            self.error = exc


@contextmanager
def running_services(
    settings: Mapping[str, ServiceSettings], deployment: str = "processes"
) -> Iterator[dict[str, ServiceThread]]:
    """Start every service in its thread (the sim last); on exit, stop and join all of them.
    ``deployment="composed"``: the four in one thread (:class:`ComposedThread`), as ``"sim"``.

    The exit does not assert: a test checks :func:`stop_and_join` itself; this is the safety
    net that ends the threads when a test fails half-way.
    """
    if deployment == "composed":
        composed = ComposedThread(settings)
        composed.start()
        try:
            yield {"sim": composed}
        finally:
            stop_and_join([composed], timeout=10.0)
        return
    threads = {name: ServiceThread(name, settings[name]) for name in SERVICES if name in settings}
    for name in (*[n for n in threads if n != "sim"], "sim"):
        if name in threads:
            threads[name].start()
    try:
        yield threads
    finally:
        stop_and_join(threads.values(), timeout=10.0)


def stop_and_join(threads: Iterable[ServiceThread], timeout: float) -> list[str]:
    """Set every stop event, then join each thread within a common deadline.

    Returns:
        The names of the threads still alive at the deadline (empty on a clean shutdown).
    """
    services = list(threads)
    for service in services:
        service.stop.set()
    deadline = time.monotonic() + timeout
    for service in services:
        service.thread.join(max(0.0, deadline - time.monotonic()))
    return [service.name for service in services if service.is_alive()]


@dataclass(frozen=True)
class Received(Generic[M]):
    """One message as the test session got it: ``t`` is ``time.monotonic()`` in the callback."""

    msg: M
    t: float


@dataclass
class Recorder:
    """Records every message of some keys, decoded, with its receive time; event-driven waits.

    Attributes:
        received: The messages of each key, in arrival order.
        bad: Payloads that did not decode, by key.
    """

    received: dict[str, list[Received[Any]]] = field(default_factory=lambda: defaultdict(list))
    bad: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    changed: threading.Condition = field(default_factory=threading.Condition)
    subscribers: list[Any] = field(default_factory=list)

    def subscribe(self, session: zenoh.Session, key: str, model: type[Message]) -> None:
        def on_sample(sample: zenoh.Sample) -> None:
            t = time.monotonic()
            try:
                msg = decode(sample.payload.to_bytes(), model)
            except DecodeError:
                with self.changed:
                    self.bad[key] += 1
                return
            with self.changed:
                self.received[key].append(Received(msg, t))
                self.changed.notify_all()

        self.subscribers.append(session.declare_subscriber(key, on_sample))

    def messages(self, key: str) -> list[Received[Any]]:
        """A copy of what was received on ``key`` so far."""
        with self.changed:
            return list(self.received[key])

    def wait_for(self, predicate: Callable[[Recorder], bool], timeout: float) -> bool:
        """Wait until ``predicate(self)`` holds (checked on every message), at most ``timeout``.

        The predicate runs with the recorder's lock held and reads :attr:`received` directly.
        """
        with self.changed:
            return self.changed.wait_for(lambda: predicate(self), timeout)

    def close(self) -> None:
        for subscriber in self.subscribers:
            subscriber.undeclare()
        self.subscribers.clear()


def query_config(session: zenoh.Session, keys: Keys, service: str, timeout: float) -> Any:
    """The settings a running service answers on ``config/<service>`` (msgpack map), or None."""
    for reply in session.get(keys.config(service), timeout=timeout):
        if reply.ok is not None:
            return msgpack.unpackb(reply.ok.payload.to_bytes())
    return None

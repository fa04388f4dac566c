"""runtime: what every comanip service plugs into.

* :mod:`.zenoh_config` — :class:`ZenohSettings` and :func:`make_config`, the one way to build a
  ``zenoh.Config`` (client of the local router by default, multicast scouting off);
* :mod:`.settings` — :class:`ServiceSettings`, the base of each service's settings, and
  :func:`load_settings` (environment over the ``--config`` file over defaults);
* :mod:`.node` — :class:`Node`, the thin adapter around a session (config queryable,
  liveliness token, typed publishers, validated and serialised subscriptions);
  :mod:`.publisher` (:class:`TypedPublisher`) and :mod:`.subscription` (:class:`KeyStats`,
  the ``seq`` bookkeeping) are its parts;
* :mod:`.liveliness` — :class:`AliveWatcher`, :func:`wait_for_alive`;
* :mod:`.faults` — :class:`FaultMonitor`, latched faults, the reset, fault status, arming;
* :mod:`.status_watch` — :class:`StatusWatch`, every service's newest fault status;
* :mod:`.decoding` — :func:`decoding`, :func:`decoded_replies`: samples and replies as messages;
* :mod:`.closing` — :class:`Closing`, the `with` block (close on exit) of the objects above;
* :mod:`.component` — :class:`~.component.Faults`, what a component reports its faults to;
* :mod:`.component_process` — :func:`~.component_process.run_component`, the one adapter that
  runs a component (sensor_io, safety, controller) as its own process over Zenoh;
* :mod:`.entry` — :func:`run_service`, the ``if __name__ == "__main__"`` of every service;
* :mod:`.process` — :func:`stop_on_signal`, :func:`run_until_signal`, :class:`SignalWatcher`,
  :func:`configure_logging`, for a service's ``__main__``;
* :mod:`.launcher` — :class:`Launcher`, the router and services as one stack of processes;
* :mod:`.router` — ``python -m comanip.services.runtime.router``, a Zenoh router in Python
  (not imported here, so that ``-m`` runs it cleanly).

See ``docs/running.md``.
"""

from .entry import run_service
from .faults import Arming, FaultLatch, FaultMonitor
from .launch_types import LaunchError, ProcessExit, ServiceSpec
from .launcher import Launcher
from .liveliness import AliveWatcher, wait_for_alive
from .node import KeyStats, Node, NodeClosedError, TypedPublisher
from .process import SignalWatcher, configure_logging, run_until_signal, stop_on_signal
from .settings import (
    ServiceSettings,
    env_prefix,
    load_settings,
    parse_service_args,
    service_settings_config,
)
from .status_watch import StatusWatch
from .zenoh_config import DEFAULT_ROUTER_ENDPOINT, ZenohSettings, client_config, make_config

__all__ = [
    "DEFAULT_ROUTER_ENDPOINT",
    "AliveWatcher",
    "Arming",
    "FaultLatch",
    "FaultMonitor",
    "KeyStats",
    "LaunchError",
    "Launcher",
    "Node",
    "NodeClosedError",
    "ProcessExit",
    "ServiceSettings",
    "ServiceSpec",
    "SignalWatcher",
    "StatusWatch",
    "TypedPublisher",
    "ZenohSettings",
    "client_config",
    "configure_logging",
    "env_prefix",
    "load_settings",
    "make_config",
    "parse_service_args",
    "run_service",
    "run_until_signal",
    "service_settings_config",
    "stop_on_signal",
    "wait_for_alive",
]

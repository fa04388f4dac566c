"""Latched faults: any service can raise a stop; it holds until an explicit reset.

Each service owns one :class:`FaultMonitor`. It

* keeps the service's latched fault codes in a :class:`FaultLatch`, written to
  ``settings.fault_file`` (when set) at every change, so a service that is killed and restarted
  comes back with its faults still latched;
* publishes a :class:`~comanip.messages.FaultStatus` on ``…/fault/<service>`` twice a second
  and at once on every change, with the age of the service's inputs and its output rate, for
  ``comanip status`` and for the other services;
* follows every other service's ``FaultStatus`` and the liveliness of the services it depends
  on (``watch``): a watched service whose token disappears latches ``peer_lost_<service>``;
* answers ``…/reset`` (``comanip reset`` sends the query): codes whose cause is gone are
  cleared, the others stay, the service's ``on_reset`` runs (sensor_io loads a parameter file
  that has appeared meanwhile there), and the reply is the status after the reset;
* says in its status whether the service is armed, and why not (``arming``): the services that
  take part in moving the arm (sensor_io, safety, controller) report it, the robot side not.

:attr:`FaultMonitor.blocked` is what the services act on: the controller commands zero and the
robot side (sim, ur_bridge) stops while it is not None. It covers the service's own latched
faults and the faults that a live peer reports.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, Final, NamedTuple

import zenoh

from comanip.codec import DecodeError, decode, encode
from comanip.keys import Keys, Service
from comanip.messages import FaultStatus

from .closing import Closing
from .liveliness import AliveWatcher
from .node import Node
from .publisher import undeclare

_log = logging.getLogger(__name__)

STATUS_INTERVAL_S: Final = 0.5
"""How often a service publishes its FaultStatus when nothing changes, in [s]."""

PEER_STATUS_MAX_AGE_S: Final = 3.0 * STATUS_INTERVAL_S
"""A peer's fault report counts for this long after it arrived (it is refreshed twice a
second while the peer lives), in [s]."""


class Arming(NamedTuple):
    """Whether a service is armed (does its part in moving the arm), and why not.

    Attributes:
        armed: True once armed.
        reason: Why not armed and what arms it, for people; empty when armed.
    """

    armed: bool
    reason: str = ""


class FaultLatch:
    """Latched fault codes, optionally persisted to a JSON file.

    Args:
        path: The file to keep them in (written atomically at every change), or None to keep
            them in memory only.
    """

    def __init__(self, path: Path | None = None) -> None:
        self._path = path
        self._codes: dict[str, str] = {}
        if path is not None and path.exists():
            data = json.loads(path.read_text(encoding="utf-8"))
            codes = data.get("faults", {}) if isinstance(data, dict) else {}
            self._codes = {str(k): str(v) for k, v in dict(codes).items()}
            if self._codes:
                _log.warning("latched faults from before the restart: %s", sorted(self._codes))

    @property
    def codes(self) -> tuple[str, ...]:
        """The latched codes, in the order they were latched."""
        return tuple(self._codes)

    @property
    def detail(self) -> str:
        """What latched the first code, or empty."""
        return next(iter(self._codes.values()), "")

    def latch(self, code: str, detail: str) -> bool:
        """Latch ``code``; returns True if it was not latched yet."""
        if code in self._codes:
            return False
        self._codes[code] = detail[:300]
        self._save()
        return True

    def clear(self, keep: Callable[[str], bool]) -> tuple[str, ...]:
        """Clear every code for which ``keep(code)`` is False; returns the cleared ones."""
        cleared = tuple(code for code in self._codes if not keep(code))
        for code in cleared:
            del self._codes[code]
        if cleared:
            self._save()
        return cleared

    def _save(self) -> None:
        if self._path is None:
            return
        self._path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self._path.parent, prefix=f".{self._path.name}.")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump({"faults": self._codes}, f)
        os.replace(tmp, self._path)


class FaultMonitor(Closing):
    """One service's latch, its published status, its peers' statuses and the reset.

    Args:
        session: The service's open Zenoh session.
        node: The service's node (its lock serialises the callbacks here with the service's).
        service: This service.
        fault_file: Where the latch persists (``ServiceSettings.fault_file``), or None.
        watch: Services whose liveliness loss latches ``peer_lost_<service>``.
        still_faulty: ``still_faulty(code)`` True keeps a code through a reset (its cause is
            still there); the monitor itself keeps ``peer_lost_*`` while the peer is not alive.
        on_reset: Called after every reset with the codes it cleared (maybe none), under the
            node lock, before the reply is built.
        arming: Called under the node lock whenever a status is built: whether the service is
            armed and why not (:class:`Arming`); None: the service does not arm (sim,
            ur_bridge), its status says ``armed = None``.
    """

    def __init__(
        self,
        session: zenoh.Session,
        node: Node,
        service: Service,
        fault_file: Path | None,
        watch: Iterable[Service | str] = (),
        still_faulty: Callable[[str], bool] | None = None,
        on_reset: Callable[[tuple[str, ...]], None] | None = None,
        arming: Callable[[], Arming] | None = None,
    ) -> None:
        self._session = session
        self._node = node
        self._keys: Keys = node.keys
        self._service = Service(service)
        self._latch = FaultLatch(fault_file)
        self._watch = frozenset(Service(s).value for s in watch)
        self._still_faulty = still_faulty or (lambda code: False)
        self._on_reset = on_reset
        self._arming = arming
        self._peers: dict[str, tuple[FaultStatus, float]] = {}
        self._ever_alive: set[str] = set()
        self._input_ages: dict[str, float] = {}
        self._outputs = 0
        self._rate_window: tuple[float, int] = (time.monotonic(), 0)
        self._rate_hz = 0.0
        self._publisher = session.declare_publisher(self._keys.fault(self._service))
        # The publisher is used from the heartbeat thread, Zenoh callback threads (a latch from
        # a liveliness change) and the service's own thread; undeclaring it while another
        # thread puts raises ("Already borrowed"): every use and the close take this lock.
        self._pub_lock = threading.Lock()
        self._closed = False
        self._seq = 0
        self._resets = 0
        self._stop = threading.Event()
        # One subscriber per service's exact key: under the secure profile's ACL a wildcard
        # subscription is not announced to the publishers (docs/security.md).
        self._subscribers = [
            session.declare_subscriber(self._keys.fault(peer), self._on_peer)
            for peer in Service
            if peer != self._service
        ]
        self._queryable = session.declare_queryable(self._keys.reset, self._on_reset_query)
        self._watcher = AliveWatcher(session, self._keys, self._on_alive)
        self._thread = threading.Thread(
            target=self._heartbeat, name=f"faults-{self._service.value}", daemon=True
        )
        self._thread.start()

    # -- what services call ------------------------------------------------------------------

    @property
    def faults(self) -> tuple[str, ...]:
        """This service's latched codes."""
        with self._node.lock:
            return self._latch.codes

    @property
    def blocked(self) -> str | None:
        """Why nothing may move: this service's latched codes or a live peer's, else None."""
        with self._node.lock:
            if self._latch.codes:
                return ",".join(self._latch.codes)
            now = time.monotonic()
            alive = self._watcher.alive
            for name, (status, t_receive) in self._peers.items():
                fresh = now - t_receive <= PEER_STATUS_MAX_AGE_S
                if status.faults and fresh and name in alive:
                    return f"{name}:" + ",".join(status.faults)
            return None

    def peer(self, service: Service | str) -> FaultStatus | None:
        """The newest status of a live ``service`` if it is recent, else None."""
        name = Service(service).value
        with self._node.lock:
            entry = self._peers.get(name)
            if entry is None or name not in self._watcher.alive:
                return None
            status, t_receive = entry
            return status if time.monotonic() - t_receive <= PEER_STATUS_MAX_AGE_S else None

    @property
    def resets(self) -> int:
        """How many resets this service has answered (see :meth:`latch`'s ``since_reset``)."""
        return self._resets

    def latch(self, code: str, detail: str, *, since_reset: int | None = None) -> None:
        """Latch a fault code (snake_case) and publish the new status at once.

        Args:
            code: The fault code.
            detail: What latched it, for people.
            since_reset: :attr:`resets` as the caller read it before it judged its inputs;
                if a reset came since, nothing is latched: the reset may have made those
                inputs history (the caller looks again). None: latch whatever happened.
        """
        with self._node.lock:
            if since_reset is not None and since_reset != self._resets:
                return
            if not self._latch.latch(code, detail):
                return
            _log.error("%s: fault latched: %s (%s)", self._service.value, code, detail)
        self.publish()

    def set_input_ages(self, ages: Mapping[str, float]) -> None:
        """The age of each input's newest message [s], for the status."""
        with self._node.lock:
            self._input_ages = {k: max(0.0, float(v)) for k, v in ages.items()}

    def count_output(self) -> None:
        """Count one published message toward the status's rate."""
        self._outputs += 1

    def status(self) -> FaultStatus:
        """The status this service publishes now."""
        with self._node.lock:
            arming = self._arming() if self._arming is not None else None
            return FaultStatus(
                stamp=time.monotonic(),
                seq=self._seq,
                service=self._service.value,
                faults=self._latch.codes,
                detail=self._latch.detail,
                input_ages=dict(self._input_ages),
                rate_hz=self._rate_hz,
                armed=None if arming is None else arming.armed,
                unarmed_reason="" if arming is None or arming.armed else arming.reason[:300],
            )

    def publish(self) -> None:
        """Publish the status now (and count it)."""
        status = self.status()
        with self._pub_lock:
            if self._closed:
                return
            self._seq += 1
            try:
                self._publisher.put(encode(status))
            except zenoh.ZError as exc:  # the session is closing
                _log.debug("cannot publish the fault status: %s", exc)

    def close(self) -> None:
        """Stop publishing; undeclare everything."""
        self._stop.set()
        self._thread.join()
        self._watcher.close()
        for entity in (self._queryable, *self._subscribers):
            undeclare(entity)
        with self._pub_lock:
            self._closed = True
            undeclare(self._publisher)

    # -- callbacks ---------------------------------------------------------------------------

    def _heartbeat(self) -> None:
        while not self._stop.wait(STATUS_INTERVAL_S):
            now = time.monotonic()
            t0, n0 = self._rate_window
            self._rate_hz = (self._outputs - n0) / max(now - t0, 1e-9)
            self._rate_window = (now, self._outputs)
            self.publish()

    def _on_peer(self, sample: zenoh.Sample) -> None:
        try:
            status = decode(bytes(sample.payload), FaultStatus)
        except DecodeError as exc:
            _log.warning("bad fault status on %s: %s", sample.key_expr, exc)
            return
        if status.service == self._service.value:
            return
        with self._node.lock:
            self._peers[status.service] = (status, time.monotonic())

    def _on_alive(self, service: str, alive: bool) -> None:
        if alive:
            with self._node.lock:
                self._ever_alive.add(service)
            return
        if service in self._watch and service in self._ever_alive:
            self.latch(f"peer_lost_{service}", f"{service}: liveliness token lost")

    def _keep(self, code: str) -> bool:
        if code.startswith("peer_lost_"):
            return code.removeprefix("peer_lost_") not in self._watcher.alive
        return self._still_faulty(code)

    def _on_reset_query(self, query: zenoh.Query) -> None:
        try:
            with self._node.lock:
                cleared = self._latch.clear(self._keep)
                if self._on_reset is not None:
                    self._on_reset(cleared)
                # Peers' old reports may predate their own reset: forget them; their next
                # status (published at once after their reset) tells again.
                self._peers.clear()
                # Counted last: a loop that reads the count without the lock while the reset
                # clears and forgets must read the old one, so that what it judged before the
                # forget cannot latch after it (latch's since_reset).
                self._resets += 1
            if cleared:
                _log.warning("%s: reset cleared %s", self._service.value, ", ".join(cleared))
            self.publish()
            query.reply(self._keys.reset, encode(self.status()))
        except Exception:
            _log.exception("failed to answer a reset")


def fault_file_for(workdir: Path, service: str) -> Path:
    """Where the launcher keeps a service's latched faults: ``<workdir>/<service>.faults.json``."""
    return workdir / f"{service}.faults.json"


def read_fault_file(path: Path) -> dict[str, Any]:
    """The latched faults of a fault file (``{}`` if it does not exist)."""
    if not path.exists():
        return {}
    data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8")).get("faults", {})
    return data

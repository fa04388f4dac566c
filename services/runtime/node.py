"""Node: the thin adapter between a service's pure logic and its Zenoh session.

Every service wraps its session in one :class:`Node`. The node

* answers ``comanip/<robot>/config/<service>`` with the settings in force (a msgpack map of
  ``settings.model_dump(mode="json")``);
* declares the liveliness token ``comanip/<robot>/alive/<service>`` when the service calls
  :meth:`Node.announce`, i.e. once its subscriptions are in place, so "alive" means "ready";
* gives typed publishers (:meth:`Node.publisher`) that stamp nothing and check ``seq``;
* subscribes with decoding, validation, ``seq`` bookkeeping and error isolation
  (:meth:`Node.subscribe`): a bad payload, a duplicate or a stale message is dropped, counted
  in :attr:`Node.stats` and logged at most once a second per key; an exception in the
  service's callback is caught, counted and logged, never lost in a Zenoh thread;
* serialises every callback it runs with one re-entrant lock (:attr:`Node.lock`), so the
  service's logic is single-threaded even though Zenoh calls back from several threads.

Watching other services' tokens is :mod:`.liveliness`; signals and logging of a service's
``__main__`` are :mod:`.process`.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Final

import msgpack
import zenoh
from pydantic import BaseModel

from comanip.codec import DecodeError, decode
from comanip.errors import ParameterError
from comanip.keys import Keys, Service
from comanip.messages import Message

from .closing import Closing
from .log_throttle import LOG_INTERVAL, LogThrottle
from .publisher import NodeClosedError, TypedPublisher, undeclare
from .settings import ServiceSettings
from .subscription import KeyStats, M, MessageCallback, Subscription

_log = logging.getLogger(__name__)


_REAL_TIME_KEYS: Final = ("cmd/joint_velocity", "safety/command")
"""Key suffixes published with ``Priority.REAL_TIME``: the last hops before the robot moves."""


class Node(Closing):
    """A service's presence on the Zenoh network: config queryable, liveliness, pub/sub.

    Args:
        session: An open Zenoh session; the node does not close it.
        keys: The keys of the robot this service works for.
        service: Which service this is; names its ``alive`` and ``config`` keys.
        settings: The settings in force, answered on ``config/<service>``.
        lock: The lock its callbacks run under; None: its own. The composed deployment gives
            every node of its process one lock, so its loop and all their callbacks are
            serialised together.

    Raises:
        ParameterError: If ``service`` is not a :class:`~comanip.keys.Service`.
    """

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        service: Service | str,
        settings: BaseModel,
        lock: threading.RLock | None = None,
    ) -> None:
        self._session = session
        self._keys = keys
        self._config_key = keys.config(service)  # validates the service name
        self._service = Service(service)
        self._settings = settings
        self._lockstep = isinstance(settings, ServiceSettings) and settings.mode == "lockstep"
        self._lock = lock if lock is not None else threading.RLock()
        self._closed = False
        self._subscriptions: dict[str, Subscription[Message]] = {}
        self._publishers: list[TypedPublisher] = []
        self._token: zenoh.LivelinessToken | None = None
        self._logger = logging.getLogger(f"comanip.services.{self._service.value}")
        self._drops = LogThrottle(LOG_INTERVAL)  # one record per (key, kind) and interval
        self._queryable = session.declare_queryable(self._config_key, self._on_config_query)

    # -- lifecycle ---------------------------------------------------------------------------

    @property
    def service(self) -> Service:
        """The service this node belongs to."""
        return self._service

    @property
    def keys(self) -> Keys:
        """The robot's keys."""
        return self._keys

    @property
    def lock(self) -> threading.RLock:
        """The lock every callback of this node runs under.

        Take it (``with node.lock:``) around work the service does outside callbacks, e.g. a
        timer loop in the main thread, to keep the service's logic single-threaded.
        """
        return self._lock

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run."""
        return self._closed

    def announce(self) -> None:
        """Declare the liveliness token ``alive/<service>``: the service is ready.

        Call it once every subscription and publisher is declared: the launcher, the lockstep
        sim and the tests take a visible token to mean the service receives its inputs.
        Calling it again does nothing.

        Raises:
            NodeClosedError: If the node was closed.
        """
        with self._lock:
            self._check_open()
            if self._token is None:
                key = self._keys.alive(self._service)
                self._token = self._session.liveliness().declare_token(key)
                self._logger.info("alive (%s)", key)

    def close(self) -> None:
        """Undeclare the token, subscriptions, queryable and publishers. Idempotent.

        Do not call it from inside a node callback (undeclaring a subscriber from its own
        callback may wait for itself): set the service's stop event instead.
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            token, self._token = self._token, None
            subscriptions = list(self._subscriptions.values())
            publishers = list(self._publishers)
        # Undeclare without holding the lock: a callback waiting for it must be able to run
        # to its end (it sees `closed` and returns) for the undeclaration to complete.
        if token is not None:
            undeclare(token)
        for subscription in subscriptions:
            if subscription.subscriber is not None:
                undeclare(subscription.subscriber)
        undeclare(self._queryable)
        for publisher in publishers:
            publisher.close()

    # -- publishing --------------------------------------------------------------------------

    def publisher(
        self,
        key: str,
        *,
        priority: zenoh.Priority | None = None,
        congestion_control: zenoh.CongestionControl | None = None,
        express: bool = True,
        observers: bool = False,
    ) -> TypedPublisher:
        """Declare a publisher of comanip messages on ``key``.

        Args:
            key: A key of :class:`~comanip.keys.Keys`, e.g. ``keys.robot_state``.
            priority: Zenoh priority; None: ``REAL_TIME`` for the joint velocity command and
                the safety command, ``INTERACTIVE_HIGH`` for everything else.
            congestion_control: None: ``DROP`` in realtime (a slow link must never block the
                loop; the newest sample is the one that matters), ``BLOCK`` in lockstep (a
                lost message would stall the lockstep forever).
            express: Send each message at once instead of batching it (lower latency).
            observers: The key is published for observers only (the composed deployment: the
                services that use it run in this process): to other sessions alone, and a
                message nobody subscribes to is numbered but neither encoded nor sent.

        Returns:
            The publisher; the node closes it on :meth:`close`.

        Raises:
            NodeClosedError: If the node was closed.
        """
        if priority is None:
            real_time = any(key == f"{self._keys.prefix}/{tail}" for tail in _REAL_TIME_KEYS)
            priority = zenoh.Priority.REAL_TIME if real_time else zenoh.Priority.INTERACTIVE_HIGH
        if congestion_control is None:
            congestion_control = (
                zenoh.CongestionControl.BLOCK if self._lockstep else zenoh.CongestionControl.DROP
            )
        with self._lock:
            self._check_open()
            publisher = TypedPublisher(
                self._session.declare_publisher(
                    key,
                    priority=priority,
                    congestion_control=congestion_control,
                    express=express,
                    allowed_destination=zenoh.Locality.REMOTE if observers else None,
                ),
                key,
                observers=observers,
            )
            self._publishers.append(publisher)
        return publisher

    # -- subscribing -------------------------------------------------------------------------

    def subscribe(self, key: str, model: type[M], on_message: MessageCallback[M]) -> None:
        """Subscribe to ``key``, decode each payload as ``model`` and call ``on_message``.

        ``on_message(msg, t_receive)`` runs under :attr:`lock`, with ``t_receive`` the
        ``time.monotonic()`` taken when Zenoh handed the sample to Python, before decoding and
        before waiting for the lock, in [s]. Dropped without a call, counted
        in :attr:`stats` and logged at most once a second: payloads that fail to decode,
        duplicates and messages older than the newest one
        (:data:`.subscription.REORDER_WINDOW`).

        Args:
            key: The key expression, e.g. ``keys.robot_state``.
            model: The message class expected on it, e.g. ``RobotState``.
            on_message: The service's handler.

        Raises:
            ParameterError: If this node already subscribes to ``key``.
            NodeClosedError: If the node was closed.
        """
        subscription = Subscription(key, model, on_message)
        with self._lock:
            self._check_open()
            if key in self._subscriptions:
                raise ParameterError(f"{key}: this node already subscribes to it")
            # Subscription is invariant in M; the dict holds them type-erased.
            self._subscriptions[key] = subscription  # type: ignore[assignment]

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                self._on_sample(subscription, sample)
            except Exception:
                # A bug here must not vanish in a Zenoh thread.
                self._logger.exception("%s: failed to handle a sample", key)

        subscriber = self._session.declare_subscriber(key, on_sample)
        with self._lock:
            subscription.subscriber = subscriber

    @property
    def stats(self) -> dict[str, KeyStats]:
        """A snapshot of the counters of every subscribed key."""
        with self._lock:
            return {key: sub.snapshot() for key, sub in self._subscriptions.items()}

    def _on_sample(self, subscription: Subscription[M], sample: zenoh.Sample) -> None:
        t_receive = time.monotonic()
        if sample.kind != zenoh.SampleKind.PUT:
            return
        key = subscription.key
        try:
            msg = decode(sample.payload.to_bytes(), subscription.model)
        except DecodeError as exc:
            with self._lock:
                if self._closed:
                    return
                subscription.counts["received"] += 1
                subscription.counts["decode_errors"] += 1
                field = f" (field {exc.field})" if exc.field else ""
                self._warn_drop(key, "decode", f"dropped a bad payload{field}: {exc}")
            return
        with self._lock:
            if self._closed:
                return
            counts = subscription.counts
            counts["received"] += 1
            verdict, missed = subscription.seq.classify(msg.seq)
            if verdict in ("duplicate", "out_of_order"):
                counts["duplicates" if verdict == "duplicate" else "out_of_order"] += 1
                self._warn_drop(
                    key,
                    verdict,
                    f"dropped a {verdict.replace('_', '-')} message (seq {msg.seq}, "
                    f"newest {subscription.seq.newest})",
                )
                return
            if verdict == "gap":
                counts["gaps"] += 1
                counts["missed"] += missed
                self._warn_drop(key, "gap", f"{missed} message(s) lost before seq {msg.seq}")
            elif verdict == "restart":
                counts["restarts"] += 1
                self._warn_drop(key, "restart", f"publisher restarted (seq {msg.seq})")
            try:
                subscription.on_message(msg, t_receive)
            except Exception as exc:
                counts["callback_errors"] += 1
                self._warn_drop(
                    key, "callback", f"callback raised {type(exc).__name__}: {exc}", exc_info=True
                )
            else:
                counts["delivered"] += 1

    def _warn_drop(self, key: str, kind: str, text: str, *, exc_info: bool = False) -> None:
        """Log ``text`` about ``key`` unless a record of this (key, kind) was logged lately."""
        suffix = self._drops.allow((key, kind))
        if suffix is not None:
            self._logger.warning("%s: %s%s", key, text, suffix, exc_info=exc_info)

    # -- config queryable --------------------------------------------------------------------

    def _on_config_query(self, query: zenoh.Query) -> None:
        try:
            self._answer_config_query(query)
        except Exception:
            self._logger.exception("%s: failed to answer a query", self._config_key)

    def _answer_config_query(self, query: zenoh.Query) -> None:
        with self._lock:
            if self._closed:
                return
            payload: bytes = msgpack.packb(
                self._settings.model_dump(mode="json"), use_bin_type=True
            )
        try:
            query.reply(self._config_key, payload)
        except zenoh.ZError as exc:
            self._warn_drop(self._config_key, "query", f"cannot answer a query: {exc}")

    def _check_open(self) -> None:
        if self._closed:
            raise NodeClosedError(f"node of {self._service.value} is closed")


__all__ = ["KeyStats", "Node", "NodeClosedError", "TypedPublisher", "undeclare"]

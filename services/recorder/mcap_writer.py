"""A Zenoh subscriber that writes every sample it hears to an MCAP file.

The Zenoh callback only takes the receive time, the key and the payload's bytes and queues them
(a few microseconds, so the recorder never holds up a publisher or a lockstep tick); a thread of
its own decodes the stamp and writes. Every key becomes one channel (topic = the key, message
encoding ``msgpack``, the payload as sent) with the JSON schema of its message class
(:mod:`.catalogue`). ``log_time`` is the receive time in ns since the Unix epoch, taken from
the monotonic clock (so it never steps back) anchored at the wall clock when recording started;
``publish_time`` is the message's ``stamp`` in ns (the sim's time in lockstep, the source's
monotonic time in realtime), or ``log_time`` for a payload without one; ``sequence`` is the
message's ``seq`` modulo 2³² (MCAP's sequence is 32 bits).

The chunk in progress is written out every ``flush_interval_s``, so a recorder killed without
warning (SIGKILL, power kept) loses at most that much and the summary; :meth:`close` writes the
summary and the footer. Overlapping patterns record a key once.
"""

from __future__ import annotations

import contextlib
import math
import queue
import threading
import time
from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import IO, Any, Final

import msgpack
import zenoh
from mcap.writer import CompressionType, Writer

from ..runtime.closing import Closing
from .catalogue import MESSAGE_ENCODING, SCHEMA_ENCODING, model_for_key, schema_bytes

DEFAULT_FLUSH_INTERVAL_S: Final = 0.5
"""How often the chunk in progress goes to the file, in [s]: what a SIGKILL may lose."""

PROFILE: Final = "comanip"
"""The MCAP header's profile."""

_Item = tuple[str, bytes, int]


def stamp_and_seq(payload: bytes) -> tuple[float | None, int | None]:
    """The ``stamp`` [s] and ``seq`` of a msgpack payload, or None for each that it lacks (or
    that is not a finite non-negative float / a non-negative int). Never raises."""
    try:
        document = msgpack.unpackb(payload, raw=False, max_ext_len=0)
    except Exception:
        return None, None
    if not isinstance(document, dict):
        return None, None
    stamp, seq = document.get("stamp"), document.get("seq")
    stamp_out: float | None = None
    if isinstance(stamp, float | int) and not isinstance(stamp, bool):
        value = float(stamp)
        stamp_out = value if math.isfinite(value) and value >= 0 else None
    ok_seq = isinstance(seq, int) and not isinstance(seq, bool) and seq >= 0
    return stamp_out, seq if ok_seq else None


class McapRecorder(Closing):
    """Records Zenoh samples to ``path``; use as a context manager, or call :meth:`close`.

    Args:
        path: The MCAP file to write (overwritten).
        metadata: Written as the file's ``comanip`` metadata record (robot, command line...).
        flush_interval_s: How often the chunk in progress is written out [s].
    """

    def __init__(
        self,
        path: Path,
        metadata: Mapping[str, str] | None = None,
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
    ) -> None:
        self.path = path
        self._flush_interval = flush_interval_s
        self._queue: queue.SimpleQueue[_Item | None] = queue.SimpleQueue()
        self._stream: IO[bytes] = path.open("wb")
        self._writer = Writer(self._stream, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library="comanip")
        self._writer.add_metadata("comanip", dict(metadata or {}))
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._counts: Counter[str] = Counter()
        self._counts_lock = threading.Lock()
        self._subscribers: list[Any] = []
        self._patterns: list[str] = []
        self._owner: dict[str, int] = {}
        self._heard = 0  # samples queued by the callbacks (for settle)
        self._t0_wall = time.time_ns()
        self._t0_mono = time.monotonic_ns()
        self._last_log_time = 0
        self.error: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="mcap-recorder", daemon=True)
        self._thread.start()

    def subscribe(self, session: zenoh.Session, patterns: Iterable[str]) -> None:
        """Declare one subscriber per key pattern on ``session``; a key matched by several
        patterns is recorded once (by the first)."""
        for pattern in patterns:
            index = len(self._patterns)
            self._patterns.append(pattern)
            callback = self._callback(index)
            self._subscribers.append(session.declare_subscriber(pattern, callback))

    def _callback(self, index: int) -> Any:
        put, owner, patterns = self._queue.put, self._owner, self._patterns

        def on_sample(sample: zenoh.Sample) -> None:
            t = time.monotonic_ns()
            key = str(sample.key_expr)
            first = owner.get(key)
            if first is None:
                expr = zenoh.KeyExpr(key)
                first = next(i for i, p in enumerate(patterns) if zenoh.KeyExpr(p).intersects(expr))
                owner[key] = first
            if first == index:
                put((key, sample.payload.to_bytes(), t))
                self._heard += 1

        return on_sample

    def settle(self, quiet_s: float = 0.05, timeout_s: float = 1.0) -> bool:
        """Wait until nothing new has been heard for ``quiet_s`` (what was on its way when the
        run ended is in), at most ``timeout_s`` [s]; True if it went quiet."""
        deadline = time.monotonic() + timeout_s
        heard, since = self._heard, time.monotonic()
        while time.monotonic() < deadline:
            time.sleep(quiet_s / 5.0)
            if self._heard != heard:
                heard, since = self._heard, time.monotonic()
            elif time.monotonic() - since >= quiet_s:
                return True
        return False

    def put(self, key: str, payload: bytes, monotonic_ns: int | None = None) -> None:
        """Queue one message as if heard on ``key`` at ``monotonic_ns`` (default: now)."""
        self._queue.put(
            (key, payload, time.monotonic_ns() if monotonic_ns is None else monotonic_ns)
        )

    def counts(self) -> dict[str, int]:
        """Messages written so far, by key."""
        with self._counts_lock:
            return dict(self._counts)

    def pattern_counts(self) -> dict[str, int]:
        """Messages written so far, by the pattern that recorded them (0: matched nothing)."""
        per = dict.fromkeys(self._patterns, 0)
        for key, count in self.counts().items():
            index = self._owner.get(key)
            if index is not None:
                per[self._patterns[index]] += count
        return per

    def close(self) -> None:
        """Stop listening, write what is queued, the summary and the footer; close the file."""
        if self._closed:
            return
        self._closed = True
        for subscriber in self._subscribers:
            with contextlib.suppress(Exception):  # the session may be closed already
                subscriber.undeclare()
        self._subscribers.clear()
        self._queue.put(None)
        self._thread.join()
        try:
            self._writer.finish()  # type: ignore[no-untyped-call]
        finally:
            self._stream.close()
        if self.error is not None:
            raise RuntimeError(f"the recorder of {self.path} failed: {self.error}") from self.error

    def _run(self) -> None:
        next_flush = time.monotonic() + self._flush_interval
        try:
            while True:
                timeout = max(0.0, next_flush - time.monotonic())
                try:
                    item = self._queue.get(timeout=timeout)
                except queue.Empty:
                    pass
                else:
                    if item is None:
                        return
                    self._write(*item)
                if time.monotonic() >= next_flush:
                    self._writer.flush()  # type: ignore[no-untyped-call]
                    next_flush = time.monotonic() + self._flush_interval
        except BaseException as exc:  # kept and raised by close()
            self.error = exc

    def _channel(self, key: str) -> int:
        channel = self._channels.get(key)
        if channel is not None:
            return channel
        model = model_for_key(key)
        schema_id = 0
        if model is not None:
            name = f"comanip.{model.__name__}"
            schema_id = self._schemas.get(name, 0)
            if not schema_id:
                schema_id = self._writer.register_schema(name, SCHEMA_ENCODING, schema_bytes(model))
                self._schemas[name] = schema_id
        channel = self._writer.register_channel(key, MESSAGE_ENCODING, schema_id)
        self._channels[key] = channel
        return channel

    def _write(self, key: str, payload: bytes, monotonic_ns: int) -> None:
        # Callbacks on two Zenoh threads may queue out of order by a few µs: keep the file's
        # log times non-decreasing.
        log_time = max(self._t0_wall + (monotonic_ns - self._t0_mono), self._last_log_time)
        self._last_log_time = log_time
        stamp, seq = stamp_and_seq(payload)
        publish_time = round(stamp * 1e9) if stamp is not None else log_time
        self._writer.add_message(
            self._channel(key),
            log_time=log_time,
            data=payload,
            publish_time=publish_time,
            sequence=(seq or 0) % 2**32,
        )
        with self._counts_lock:
            self._counts[key] += 1

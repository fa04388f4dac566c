"""The raw-source interface of sensor_io, and what the hardware drivers share.

:class:`RawSource` is the interface (``start(on_raw)`` / ``close()``); ``sources.py`` re-exports
it and chooses a source per sensor from the settings. A hardware driver is one file that
defines a settings model (a :class:`DeviceSettings` with its own ``kind``) and a source,
usually a :class:`ThreadedSource`, which reads the device in a thread of its own.
"""

from __future__ import annotations

import logging
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Final

from pydantic import BaseModel, ConfigDict, Field

from comanip.errors import ComanipError
from comanip.keys import Sensor
from comanip.messages import RawWrench

from ..runtime.log_throttle import LogThrottle

RawCallback = Callable[[RawWrench, float], None]
"""``on_raw(reading, t_receive)``: one raw reading and ``time.monotonic()`` at its receipt [s]."""

JOIN_TIMEOUT: Final = 2.0
"""Longest wait for a driver's reader thread to end on :meth:`ThreadedSource.close` [s]."""


class MissingDependencyError(ComanipError, ImportError):
    """A driver needs a package that is not installed (the message says which extra)."""


class RawSource(ABC):
    """A supplier of raw F/T readings.

    A source calls ``on_raw(reading, t_receive)`` for every raw reading, from whatever thread
    it reads on; ``sources.make_source`` serializes device sources with the node's callbacks.
    """

    @abstractmethod
    def start(self, on_raw: RawCallback) -> None:
        """Begin delivering readings to ``on_raw(reading, t_receive_monotonic)``."""

    def close(self) -> None:  # noqa: B027 - optional hook, most sources need nothing
        """Stop delivering and release the device."""


class DeviceSettings(BaseModel):
    """Settings every hardware source has; a driver subclasses it with ``kind`` and its own.

    Subclasses set ``kind: Literal["<name>"]`` (the discriminator in the settings) and
    implement :meth:`open`.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    publish_raw: bool = Field(
        True,
        description="Also publish the device's readings on ft/<sensor>/raw, so recordings and "
        "`comanip calibrate` see them [-].",
    )

    def check_rate(self, rate_hz: float) -> None:
        """Raise ``ValueError`` if this device cannot deliver at sensor_io's rate ``rate_hz``."""
        del rate_hz

    def open(self, sensor: Sensor, rate_hz: float) -> RawSource:
        """The source of ``sensor``'s readings, delivering at ``rate_hz`` [Hz] (not started)."""
        raise NotImplementedError(f"{type(self).__name__}.open")


class ThreadedSource(RawSource):
    """A source that reads its device in a daemon thread until :meth:`close`.

    Subclasses implement :meth:`_open` (in the caller's thread, so a failure to connect raises
    out of ``start``), :meth:`_run` (the reader loop; it returns when ``stop`` is set) and
    :meth:`_release` (after the thread has ended).

    Args:
        sensor: Which sensor this source reads.
        logger: Where the driver logs.
    """

    def __init__(self, sensor: Sensor, logger: logging.Logger) -> None:
        self.sensor = sensor
        self.log = logger
        self.throttle = LogThrottle()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._seq = 0

    def start(self, on_raw: RawCallback) -> None:
        if self._thread is not None:
            raise RuntimeError(f"{type(self).__name__} of {self.sensor.value}: already started")
        self._open()
        self._thread = threading.Thread(
            target=self._guarded_run,
            args=(on_raw,),
            name=f"{type(self).__name__}-{self.sensor.value}",
            daemon=True,
        )
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is None:
            return
        thread.join(JOIN_TIMEOUT)
        if thread.is_alive():  # pragma: no cover - a driver bug; reported, not hidden
            self.log.error("%s: reader thread did not end within %.1f s", thread.name, JOIN_TIMEOUT)
        self._release()

    def reading(self, wrench: tuple[float, ...], saturated: bool, stamp: float) -> RawWrench:
        """The next :class:`RawWrench` of this sensor (``seq`` +1 a reading)."""
        msg = RawWrench(
            stamp=stamp, seq=self._seq, sensor=self.sensor.value, wrench=wrench, saturated=saturated
        )
        self._seq += 1
        return msg

    def warn(self, kind: str, text: str, *args: object) -> None:
        """Log a warning of ``kind`` at most once per ``LOG_INTERVAL`` (runtime.log_throttle)."""
        suffix = self.throttle.allow(kind)
        if suffix is not None:
            self.log.warning(f"%s: {text}%s", self.sensor.value, *args, suffix)

    def _guarded_run(self, on_raw: RawCallback) -> None:
        try:
            self._run(on_raw, self._stop)
        except Exception:  # a driver bug must be seen, not lost in a thread
            self.log.exception("%s: reader thread failed; no more readings", self.sensor.value)

    @abstractmethod
    def _open(self) -> None:
        """Connect to the device (called by :meth:`start`, in the caller's thread)."""

    @abstractmethod
    def _run(self, on_raw: RawCallback, stop: threading.Event) -> None:
        """Read until ``stop`` is set, calling ``on_raw`` for every reading."""

    @abstractmethod
    def _release(self) -> None:
        """Release the device (after the reader thread has ended)."""

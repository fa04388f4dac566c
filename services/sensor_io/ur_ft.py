"""The UR e-Series built-in wrist F/T sensor, read through RTDE (ur_rtde), as one raw source.

``RTDEReceiveInterface.getFtRawWrench()`` is the RTDE output ``ft_raw_wrench``: the sensor's
reading in its own frame (the tool flange), not compensated for the payload, [N, N·m]. That is
what sensor_io's compensation (Eq. 22–27) wants. ``getActualTCPForce()`` is not: the controller
has already removed the payload it was told about and moved the wrench to the TCP, in base axes.

ur_rtde is imported only when a source starts without an injected receiver, so the services
import, and ``mypy --strict`` passes, without it (``pip install 'comanip[real]'`` brings it).
"""

from __future__ import annotations

import importlib
import logging
import math
import threading
import time
from dataclasses import dataclass, replace
from typing import Any, Final, Literal, Protocol

from pydantic import Field

from comanip.keys import Sensor

from .base import DeviceSettings, MissingDependencyError, RawCallback, ThreadedSource

RTDE_VARIABLES: Final = ("timestamp", "ft_raw_wrench")
"""The RTDE outputs this source subscribes to (the controller's clock and the reading)."""

INSTALL_HINT: Final = "pip install 'comanip[real]'"


class RTDEReceive(Protocol):
    """The part of ``rtde_receive.RTDEReceiveInterface`` this source uses."""

    def getFtRawWrench(self) -> list[float]: ...

    def getTimestamp(self) -> float: ...

    def isConnected(self) -> bool: ...

    def reconnect(self) -> bool: ...

    def disconnect(self) -> None: ...


def connect_rtde(host: str, frequency_hz: float) -> RTDEReceive:
    """An ``RTDEReceiveInterface`` to ``host`` at ``frequency_hz`` [Hz] (imports ur_rtde).

    Raises:
        MissingDependencyError: If ur_rtde is not installed.
    """
    try:
        module: Any = importlib.import_module("rtde_receive")
    except ImportError as exc:
        raise MissingDependencyError(
            f"the ur_ft sensor source needs ur_rtde, which is not installed: {INSTALL_HINT}"
        ) from exc
    receiver: RTDEReceive = module.RTDEReceiveInterface(host, frequency_hz, list(RTDE_VARIABLES))
    return receiver


@dataclass
class URFTStats:
    """Counters of one UR wrist sensor since :meth:`URFTSource.start`.

    Attributes:
        polls: Times the receiver was read.
        readings: Readings delivered.
        repeated: Polls that found no new RTDE sample (same controller timestamp); skipped.
        malformed: Readings not six finite numbers; dropped.
        errors: Polls where the receiver raised; logged.
        disconnects: Times the RTDE connection was found lost (a reconnect is tried).
        silences: Times no new sample came for ``silence_s``.
    """

    polls: int = 0
    readings: int = 0
    repeated: int = 0
    malformed: int = 0
    errors: int = 0
    disconnects: int = 0
    silences: int = 0

    def copy(self) -> URFTStats:
        """A snapshot of the counters (they go on counting in the reader thread)."""
        return replace(self)


class URFTSettings(DeviceSettings):
    """The UR e-Series built-in wrist sensor through RTDE (``docs/sensors.md``)."""

    kind: Literal["ur_ft"] = Field("ur_ft", description="This source: the UR wrist sensor.")
    host: str = Field(description="The UR controller's IP address or host name.")
    silence_s: float = Field(
        0.25, gt=0.0, description="No new RTDE sample for this long is logged as silence [s]."
    )
    reconnect_s: float = Field(
        1.0, gt=0.0, description="Time between reconnection attempts while disconnected [s]."
    )

    def check_rate(self, rate_hz: float) -> None:
        if rate_hz > 500.0:
            raise ValueError(f"ur_ft: RTDE gives at most 500 Hz, sensor_rate_hz is {rate_hz}")

    def open(self, sensor: Sensor, rate_hz: float) -> URFTSource:
        return URFTSource(sensor, self, rate_hz)


class URFTSource(ThreadedSource):
    """Polls ``getFtRawWrench`` at sensor_io's rate in a thread and delivers new samples.

    Args:
        sensor: Which sensor this is (the wrist sensor is normally "tool").
        settings: Host, silence and reconnection times.
        rate_hz: Poll rate and RTDE frequency [Hz] (sensor_io's ``sensor_rate_hz``).
        receiver: An ``RTDEReceiveInterface`` (or a test double); None: connect with ur_rtde
            on :meth:`start`.
    """

    def __init__(
        self,
        sensor: Sensor,
        settings: URFTSettings,
        rate_hz: float,
        receiver: RTDEReceive | None = None,
    ) -> None:
        super().__init__(sensor, logging.getLogger("comanip.sensor_io.ur_ft"))
        self.settings = settings
        self.period = 1.0 / rate_hz
        self.rate_hz = rate_hz
        self._receiver = receiver
        self._stats = URFTStats()
        self._lock = threading.Lock()

    @property
    def stats(self) -> URFTStats:
        """A snapshot of the counters."""
        with self._lock:
            return self._stats.copy()

    def _count(self, name: str) -> None:
        with self._lock:
            setattr(self._stats, name, getattr(self._stats, name) + 1)

    def _open(self) -> None:
        if self._receiver is None:
            self._receiver = connect_rtde(self.settings.host, self.rate_hz)
        self.log.info(
            "%s: UR wrist sensor at %s, %.0f Hz",
            self.sensor.value,
            self.settings.host,
            self.rate_hz,
        )

    def _run(self, on_raw: RawCallback, stop: threading.Event) -> None:
        receiver = self._receiver
        assert receiver is not None
        last_stamp: float | None = None
        last_new = time.monotonic()
        last_reconnect = -math.inf  # the first loss is answered at once
        silent = False
        next_poll = time.monotonic()
        while not stop.wait(max(0.0, next_poll - time.monotonic())):
            now = time.monotonic()
            # Behind by more than a period (a stall): poll now and keep the rhythm from here.
            next_poll = max(next_poll + self.period, now)
            self._count("polls")
            try:
                if not receiver.isConnected():
                    self._count("disconnects")
                    if now - last_reconnect >= self.settings.reconnect_s:
                        last_reconnect = now
                        self.warn("disconnected", "RTDE connection lost; reconnecting")
                        receiver.reconnect()
                    continue
                stamp = receiver.getTimestamp()
                fresh = stamp != last_stamp
                wrench = tuple(float(v) for v in receiver.getFtRawWrench()) if fresh else None
            except Exception as exc:  # ur_rtde raises RuntimeError on a broken link
                self._count("errors")
                self.warn("error", "RTDE read failed: %s", exc)
                continue
            if wrench is None:
                self._count("repeated")
                if not silent and now - last_new >= self.settings.silence_s:
                    silent = True
                    self._count("silences")
                    self.log.warning(
                        "%s: no new RTDE sample for %.2f s", self.sensor.value, now - last_new
                    )
                continue
            last_stamp, last_new = stamp, now
            if silent:
                silent = False
                self.log.info("%s: RTDE samples again", self.sensor.value)
            if len(wrench) != 6 or not all(math.isfinite(v) for v in wrench):
                self._count("malformed")
                self.warn("malformed", "dropped a reading of %d values", len(wrench))
                continue
            self._count("readings")
            on_raw(self.reading(wrench, False, now), now)

    def _release(self) -> None:
        if self._receiver is not None:
            try:
                self._receiver.disconnect()
            except Exception as exc:  # closing must not fail the service's shutdown
                self.log.warning("%s: RTDE disconnect failed: %s", self.sensor.value, exc)
        self.log.info("%s: UR wrist sensor closed: %s", self.sensor.value, self.stats)

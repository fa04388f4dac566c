"""Where sensor_io's raw readings come from: one source per sensor, chosen by the settings.

A source calls ``on_raw(reading, t_receive)`` for every raw reading (:class:`RawSource`,
defined in ``base.py``). The kinds:

* ``zenoh`` — the raw keys ``…/ft/<sensor>/raw`` (the sim, or any process publishing
  ``RawWrench``); the default for both sensors;
* ``netft`` — an ATI Net F/T over RDT (``netft.py``);
* ``ur_ft`` — the UR e-Series built-in wrist sensor through RTDE (``ur_ft.py``).

A device's readings are delivered under the node's lock (so sensor_io's logic stays
single-threaded) and, by default, also published on the sensor's raw key. A new sensor is one
file with a :class:`DeviceSettings` subclass and its source, plus its settings class in
:data:`SourceSettings` below (``docs/sensors.md``).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from comanip.keys import Keys, Sensor
from comanip.messages import RawWrench

from ..runtime import Node, TypedPublisher
from ..runtime.log_throttle import LogThrottle
from .base import DeviceSettings, RawCallback, RawSource
from .netft import NetFTSettings
from .ur_ft import URFTSettings

__all__ = [
    "CombinedSource",
    "DeviceChannel",
    "RawCallback",
    "RawSource",
    "SourceKind",
    "SourceSelection",
    "SourceSettings",
    "ZenohRawSource",
    "ZenohSourceSettings",
    "make_source",
]

SourceKind = Literal["zenoh", "netft", "ur_ft"]
"""The ``kind`` of every source (each settings class below has one)."""

_log = logging.getLogger("comanip.sensor_io.sources")


class ZenohSourceSettings(BaseModel):
    """Readings from the sensor's raw key (the sim publishes them)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: Literal["zenoh"] = Field("zenoh", description="This source: the raw key ft/<s>/raw.")


SourceSettings = Annotated[
    ZenohSourceSettings | NetFTSettings | URFTSettings, Field(discriminator="kind")
]
"""One sensor's source settings; ``kind`` picks the class."""


class SourceSelection(BaseModel):
    """The source of each sensor (default: both from Zenoh, as the sim publishes them)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    handle: SourceSettings = Field(
        default_factory=ZenohSourceSettings, description="Source of the handle sensor S1."
    )
    tool: SourceSettings = Field(
        default_factory=ZenohSourceSettings, description="Source of the tool sensor S2."
    )

    def of(self, sensor: Sensor) -> ZenohSourceSettings | NetFTSettings | URFTSettings:
        """The settings of ``sensor``'s source."""
        return self.handle if sensor == Sensor.HANDLE else self.tool

    def check_rate(self, rate_hz: float) -> None:
        """Raise ``ValueError`` if a device cannot deliver at sensor_io's rate [Hz]."""
        for sensor in Sensor:
            settings = self.of(sensor)
            if isinstance(settings, DeviceSettings):
                settings.check_rate(rate_hz)


class ZenohRawSource(RawSource):
    """Readings from the keys ``…/ft/<sensor>/raw`` of ``sensors`` (default: both)."""

    def __init__(self, node: Node, keys: Keys, sensors: Sequence[Sensor] = tuple(Sensor)) -> None:
        self._node = node
        self._keys = keys
        self._sensors = tuple(sensors)

    def start(self, on_raw: RawCallback) -> None:
        for sensor in self._sensors:
            self._node.subscribe(self._keys.ft_raw(sensor), RawWrench, on_raw)


class DeviceChannel(RawSource):
    """A device source whose readings reach ``on_raw`` under the node's lock, and are
    published on the sensor's raw key when ``publisher`` is given.

    An exception of ``on_raw`` is logged (at most once a second) and the readings go on.
    """

    def __init__(self, device: RawSource, node: Node, publisher: TypedPublisher | None) -> None:
        self.device = device
        self._node = node
        self._publisher = publisher
        self._throttle = LogThrottle()
        self.callback_errors = 0

    def start(self, on_raw: RawCallback) -> None:
        def deliver(reading: RawWrench, t_receive: float) -> None:
            with self._node.lock:
                if self._node.closed:
                    return
                try:
                    if self._publisher is not None:
                        pub = self._publisher
                        out = reading
                        if reading.seq != pub.seq:
                            out = reading.model_copy(update={"seq": pub.seq})
                        pub.put(out)
                    on_raw(reading, t_receive)
                except Exception as exc:
                    self.callback_errors += 1
                    suffix = self._throttle.allow("callback")
                    if suffix is not None:
                        _log.warning(
                            "%s: handling a reading raised %s: %s%s",
                            reading.sensor.value,
                            type(exc).__name__,
                            exc,
                            suffix,
                            exc_info=True,
                        )

        self.device.start(deliver)

    def close(self) -> None:
        self.device.close()


class CombinedSource(RawSource):
    """Several sources as one: started in order, closed in reverse order."""

    def __init__(self, sources: Sequence[RawSource]) -> None:
        self.sources = tuple(sources)
        self._started: list[RawSource] = []

    def start(self, on_raw: RawCallback) -> None:
        try:
            for source in self.sources:
                source.start(on_raw)
                self._started.append(source)
        except BaseException:
            self.close()  # a device that failed to open must not leave the others running
            raise

    def close(self) -> None:
        started, self._started = self._started, []
        for source in reversed(started):
            try:
                source.close()
            except Exception:  # every source gets its close, whatever the others do
                _log.exception("closing a raw source failed")


def make_source(
    selection: SourceSelection | SourceKind, node: Node, keys: Keys, rate_hz: float = 200.0
) -> RawSource:
    """The source of both sensors' readings named by the settings.

    Args:
        selection: Each sensor's source; a bare ``"zenoh"`` means both from Zenoh.
        node: The service's node (subscriptions, the lock, the raw-key publishers).
        keys: The robot's keys.
        rate_hz: sensor_io's raw sample rate (``sensors.sensor_rate_hz``) [Hz].

    Raises:
        ValueError: If a kind is unknown or a device cannot deliver at ``rate_hz``.
    """
    if isinstance(selection, str):
        if selection != "zenoh":
            raise ValueError(f"a bare source kind must be 'zenoh', got {selection!r}")
        selection = SourceSelection()
    from_zenoh = [s for s in Sensor if isinstance(selection.of(s), ZenohSourceSettings)]
    sources: list[RawSource] = []
    if from_zenoh:
        sources.append(ZenohRawSource(node, keys, from_zenoh))
    for sensor in Sensor:
        settings = selection.of(sensor)
        if isinstance(settings, DeviceSettings):
            publisher = node.publisher(keys.ft_raw(sensor)) if settings.publish_raw else None
            sources.append(DeviceChannel(settings.open(sensor, rate_hz), node, publisher))
    return sources[0] if len(sources) == 1 else CombinedSource(sources)

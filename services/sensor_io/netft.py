"""The ATI Net F/T over its RDT (Raw Data Transfer) UDP protocol, as one raw source.

Wire format (ATI Net F/T manual, §10 "UDP Interface Using RDT"; every field big-endian):

* request, to UDP port 49152: ``uint16 header = 0x1234, uint16 command, uint32 sample_count``
  (8 bytes); command 0x0002 starts high-speed real-time streaming (one record a packet),
  0x0000 stops it; ``sample_count`` 0 streams until stopped;
* record, one a packet: ``uint32 rdt_sequence, uint32 ft_sequence, uint32 status,
  int32 Fx, Fy, Fz, Tx, Ty, Tz`` (36 bytes). Force = counts / counts per force, torque =
  counts / counts per torque (the configuration's ``cfgcpf``/``cfgcpt``). ``rdt_sequence``
  starts at 1 with each request and wraps from 2³²−1 to 0.

:class:`RdtStream` is the pure part (parse, sequence, status, averaging); :class:`NetFTSource`
owns the socket and its thread. What is done on loss, reordering, errors and silence, and why,
is ``docs/sensors.md``.
"""

from __future__ import annotations

import logging
import math
import socket
import struct
import threading
import time
from dataclasses import dataclass, replace
from typing import Final, Literal

from pydantic import Field

from comanip.keys import Sensor

from .base import DeviceSettings, RawCallback, ThreadedSource

RDT_PORT: Final = 49152
RDT_HEADER: Final = 0x1234
CMD_STOP: Final = 0x0000
CMD_START_REALTIME: Final = 0x0002
CMD_SET_BIAS: Final = 0x0042
"""Software bias: not sent; the identified offsets f₀, τ₀ (Eq. 22–27) would no longer hold."""

REQUEST: Final = struct.Struct(">HHI")
RECORD: Final = struct.Struct(">III6i")
"""One 36-byte record: rdt_sequence, ft_sequence, status, Fx, Fy, Fz, Tx, Ty, Tz (counts)."""

STATUS_ERROR_BIT: Final = 0x8000_0000
"""Bit 31 of the status word: ATI's summary "error" bit, set with every error condition."""

RESTART_WINDOW: Final = 1000
"""A record more than this far behind the newest is a new stream (the box restarted it),
not a late packet; one at most this far behind is dropped."""

_HALF: Final = 2**31
"""Half the rdt_sequence range: differences wrap into [−2³¹, 2³¹)."""


def rdt_request(command: int, sample_count: int = 0) -> bytes:
    """The 8-byte RDT request for ``command`` (``sample_count`` 0: until stopped)."""
    return REQUEST.pack(RDT_HEADER, command, sample_count)


@dataclass
class RdtStats:
    """Counters of one Net F/T since :meth:`NetFTSource.start`.

    Attributes:
        packets: Datagrams received.
        malformed: Datagrams not 36 bytes long; dropped.
        records: Records accepted (in order, new).
        lost: Records missing from gaps in ``rdt_sequence``, in total.
        gaps: Times ``rdt_sequence`` jumped forward by more than one.
        duplicates: Records with the newest ``rdt_sequence`` again; dropped.
        late: Records behind the newest (reordered); dropped.
        restarts: Streams that began again (far behind, or after our own re-request).
        status_errors: Accepted records whose status word had an error bit; marked saturated.
        readings: Readings delivered (one per block of records).
        silences: Times the box fell silent for ``silence_s``.
        start_requests: Start requests sent (the first one and the re-requests on silence).
    """

    packets: int = 0
    malformed: int = 0
    records: int = 0
    lost: int = 0
    gaps: int = 0
    duplicates: int = 0
    late: int = 0
    restarts: int = 0
    status_errors: int = 0
    readings: int = 0
    silences: int = 0
    start_requests: int = 0

    def copy(self) -> RdtStats:
        """A snapshot of the counters (they go on counting in the reader thread)."""
        return replace(self)


@dataclass(frozen=True)
class Reading:
    """One reading in SI units: ``wrench`` [N, N·m], sensor frame; ``status`` OR-ed over the
    block's records."""

    wrench: tuple[float, float, float, float, float, float]
    saturated: bool
    status: int


class RdtStream:
    """RDT records in, readings out: sequence bookkeeping, error bits, block averaging.

    Args:
        counts_per_force: Counts per newton [1/N].
        counts_per_torque: Counts per newton-metre [1/(N·m)].
        block: Records averaged into one reading (1: every record is a reading).
        error_mask: Status bits that mark a record's reading saturated.
    """

    def __init__(
        self,
        counts_per_force: float,
        counts_per_torque: float,
        block: int = 1,
        error_mask: int = STATUS_ERROR_BIT,
    ) -> None:
        if block < 1:
            raise ValueError(f"block must be >= 1, got {block}")
        self.counts_per_force = counts_per_force
        self.counts_per_torque = counts_per_torque
        self.block = block
        self.error_mask = error_mask
        self.stats = RdtStats()
        self._last: int | None = None  # newest accepted rdt_sequence (wire value)
        self._index = 0  # its unwrapped index, for block alignment
        self._sums = [0] * 6
        self._count = 0
        self._status = 0
        self._slot: int | None = None  # index // block of the block being summed

    def reset(self) -> None:
        """A new stream follows (we re-sent the start request): its first record is accepted
        whatever its sequence number."""
        self._last = None

    def push(self, data: bytes) -> list[Reading]:
        """Take one datagram; return the readings it completes (0, 1, or 2 on a jump)."""
        self.stats.packets += 1
        if len(data) != RECORD.size:
            self.stats.malformed += 1
            return []
        seq, _ft_seq, status, *counts = RECORD.unpack(data)
        out: list[Reading] = []
        diff = None if self._last is None else (seq - self._last + _HALF) % (2 * _HALF) - _HALF
        if diff == 0:
            self.stats.duplicates += 1
            return []
        if diff is not None and -RESTART_WINDOW <= diff < 0:
            self.stats.late += 1
            return []
        if diff is None or diff < 0:  # a new stream: the first, after a re-request, or a restart
            if self.stats.records:
                self.stats.restarts += 1
                out = self._flush()
            self._index = seq
        else:
            if diff > 1:
                self.stats.gaps += 1
                self.stats.lost += diff - 1
            self._index += diff
        self._last = seq
        self.stats.records += 1
        if status & self.error_mask:
            self.stats.status_errors += 1
        slot = self._index // self.block
        if self._slot is not None and slot != self._slot:
            out.extend(self._flush())
        self._slot = slot
        for axis, value in enumerate(counts):
            self._sums[axis] += value
        self._count += 1
        self._status |= status
        if self._index % self.block == self.block - 1:
            out.extend(self._flush())
        return out

    def _flush(self) -> list[Reading]:
        if self._count == 0:
            return []
        n, sums = self._count, self._sums
        force = [sums[i] / n / self.counts_per_force for i in range(3)]
        torque = [sums[i] / n / self.counts_per_torque for i in range(3, 6)]
        reading = Reading(
            wrench=(force[0], force[1], force[2], torque[0], torque[1], torque[2]),
            saturated=bool(self._status & self.error_mask),
            status=self._status,
        )
        self._sums, self._count, self._status, self._slot = [0] * 6, 0, 0, None
        self.stats.readings += 1
        return [reading]


class NetFTSettings(DeviceSettings):
    """One ATI Net F/T, read over RDT (``docs/sensors.md``)."""

    kind: Literal["netft"] = Field("netft", description="This source: an ATI Net F/T over RDT.")
    host: str = Field(description="The Net F/T's IP address or host name.")
    port: int = Field(RDT_PORT, ge=1, le=65535, description="Its RDT UDP port [-].")
    counts_per_force: float = Field(
        1_000_000.0,
        gt=0.0,
        description="Counts per newton [1/N]: the active configuration's cfgcpf, with its "
        "force unit set to N (netftapi2.xml).",
    )
    counts_per_torque: float = Field(
        1_000_000.0,
        gt=0.0,
        description="Counts per newton-metre [1/(N·m)]: cfgcpt, torque unit N·m.",
    )
    rate_hz: float | None = Field(
        None,
        gt=0.0,
        le=7000.0,
        description="RDT output rate set on the box (comrdtrate) [Hz]; records are averaged "
        "in blocks of rate_hz / sensors.sensor_rate_hz (an integer). None: the sensor rate.",
    )
    silence_s: float = Field(
        0.25,
        gt=0.0,
        description="No record for this long is silence: logged, and the start request is "
        "sent again every silence_s until records come back [s].",
    )
    error_mask: int = Field(
        STATUS_ERROR_BIT,
        ge=0,
        lt=2**32,
        description="Status-word bits that mark a reading saturated (a fault in sensor_io); "
        "default bit 31, ATI's error bit [-].",
    )

    def block(self, rate_hz: float) -> int:
        """Records per reading at sensor_io's rate ``rate_hz`` [Hz]."""
        ratio = 1.0 if self.rate_hz is None else self.rate_hz / rate_hz
        block = round(ratio)
        if block < 1 or not math.isclose(ratio, block, rel_tol=1e-9):
            raise ValueError(
                f"netft {self.host}: rate_hz {self.rate_hz} must be a whole multiple of "
                f"sensors.sensor_rate_hz {rate_hz}"
            )
        return block

    def check_rate(self, rate_hz: float) -> None:
        self.block(rate_hz)

    def open(self, sensor: Sensor, rate_hz: float) -> NetFTSource:
        return NetFTSource(sensor, self, self.block(rate_hz))


class NetFTSource(ThreadedSource):
    """Readings of one Net F/T: start streaming, receive, convert, deliver; stop on close.

    Args:
        sensor: Which sensor the box reads ("handle" or "tool").
        settings: Address, scale and silence handling.
        block: Records averaged into one reading.
    """

    def __init__(self, sensor: Sensor, settings: NetFTSettings, block: int = 1) -> None:
        super().__init__(sensor, logging.getLogger("comanip.sensor_io.netft"))
        self.settings = settings
        self.stream = RdtStream(
            settings.counts_per_force, settings.counts_per_torque, block, settings.error_mask
        )
        self._sock: socket.socket | None = None
        self._lock = threading.Lock()

    @property
    def stats(self) -> RdtStats:
        """A snapshot of the counters."""
        with self._lock:
            return self.stream.stats.copy()

    def _open(self) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            # Connected: the kernel drops datagrams from any other address and port.
            sock.connect((self.settings.host, self.settings.port))
        except OSError:
            sock.close()
            raise
        sock.settimeout(min(self.settings.silence_s, 0.05))
        self._sock = sock
        self._request(CMD_START_REALTIME)
        self.log.info(
            "%s: Net F/T %s:%d streaming requested",
            self.sensor.value,
            self.settings.host,
            self.settings.port,
        )

    def _request(self, command: int) -> None:
        assert self._sock is not None
        try:
            self._sock.send(rdt_request(command))
        except OSError as exc:
            self.warn("send", "cannot send RDT command 0x%04x: %s", command, exc)
            return
        if command == CMD_START_REALTIME:
            with self._lock:
                self.stream.stats.start_requests += 1

    def _run(self, on_raw: RawCallback, stop: threading.Event) -> None:
        last_record = last_request = time.monotonic()
        silent = False
        while not stop.is_set():
            data = self._receive()
            now = time.monotonic()
            if data is not None:
                with self._lock:
                    before = self.stream.stats.records
                    readings = self.stream.push(data)
                    accepted = self.stream.stats.records > before
                if len(data) != RECORD.size:
                    self.warn("malformed", "dropped a %d-byte datagram (a record is 36)", len(data))
                if accepted:
                    last_record = now
                    if silent:
                        silent = False
                        self.log.info("%s: Net F/T streaming again", self.sensor.value)
                for reading in readings:
                    if reading.saturated:
                        self.warn(
                            "status", "status 0x%08x: reading marked saturated", reading.status
                        )
                    on_raw(self.reading(reading.wrench, reading.saturated, now), now)
            if now - last_record < self.settings.silence_s:
                continue
            # Silence (nothing usable for silence_s): the box rebooted, lost its link or obeyed
            # another client's stop. Say so once, and ask again every silence_s.
            if not silent:
                silent = True
                with self._lock:
                    self.stream.stats.silences += 1
                self.log.warning(
                    "%s: Net F/T silent for %.2f s; re-sending the start request",
                    self.sensor.value,
                    now - last_record,
                )
            if now - last_request >= self.settings.silence_s:
                last_request = now
                with self._lock:
                    self.stream.reset()  # the box numbers a new stream from 1
                self._request(CMD_START_REALTIME)

    def _receive(self) -> bytes | None:
        """One datagram, or None after the socket's timeout or an error."""
        assert self._sock is not None
        try:
            return self._sock.recv(RECORD.size + 1)  # one more: a longer datagram is malformed
        except TimeoutError:
            return None
        except OSError as exc:  # e.g. ICMP port unreachable from a box that is off
            self.warn("recv", "receive failed: %s", exc)
            return None

    def _release(self) -> None:
        if self._sock is None:
            return
        self._request(CMD_STOP)
        sock, self._sock = self._sock, None
        sock.close()
        self.log.info("%s: Net F/T closed: %s", self.sensor.value, self.stats)

"""A recording read whole and checked before anything is done with it.

:func:`read_recording` goes through the file record by record with mcap's stream reader, CRCs
checked, and returns its messages in log-time order. A file that is not MCAP, is cut short (no
footer: a recorder killed without warning) or is corrupted is refused with
:class:`RecordingError`, which names the byte offset where reading stopped and why; with
``salvage=True`` the messages read before that point are returned instead (what a killed
recorder wrote out: all but its last ``flush_interval_s``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import zenoh
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import MCAP0_MAGIC as MCAP_MAGIC

from comanip.errors import ComanipError


class RecordingError(ComanipError):
    """A file is not a complete, valid MCAP recording.

    Attributes:
        offset: Byte offset where reading stopped.
    """

    def __init__(self, path: Path, offset: int, reason: str) -> None:
        super().__init__(f"{path}: not a valid MCAP recording at byte {offset}: {reason}")
        self.offset = offset


@dataclass(frozen=True)
class RecordedMessage:
    """One message of a recording: its key (the channel's topic), payload as sent, receive time
    and publish time [ns]."""

    key: str
    payload: bytes
    log_time: int
    publish_time: int
    sequence: int


@dataclass
class Recording:
    """The messages of a recording in log-time order, with the schemas of its keys.

    Attributes:
        schemas: Schema name (``comanip.RobotState``...) of each key; absent: no schema.
        metadata: The file's metadata records, by name.
        complete: False when salvaged from a file cut short.
        stopped: Why reading stopped early (empty when complete).
    """

    messages: list[RecordedMessage] = field(default_factory=list)
    schemas: dict[str, str] = field(default_factory=dict)
    encodings: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = True
    stopped: str = ""

    def topics(self) -> list[str]:
        """Every key with at least one message, sorted."""
        return sorted({m.key for m in self.messages})


def select(recording: Recording, patterns: Sequence[str]) -> list[RecordedMessage]:
    """The messages whose key matches any of the Zenoh key ``patterns`` (all if empty).

    Raises:
        ValueError: If a pattern is not a valid key expression (zenoh's message).
    """
    if not patterns:
        return list(recording.messages)
    exprs = [zenoh.KeyExpr(p) for p in patterns]
    wanted = {k for k in recording.topics() if any(e.intersects(zenoh.KeyExpr(k)) for e in exprs)}
    return [m for m in recording.messages if m.key in wanted]


def unmatched(recording: Recording, patterns: Sequence[str]) -> list[str]:
    """The patterns that match no key of the recording."""
    keys = [zenoh.KeyExpr(k) for k in recording.topics()]
    return [p for p in patterns if not any(zenoh.KeyExpr(p).intersects(k) for k in keys)]


def read_recording(path: Path, *, salvage: bool = False) -> Recording:
    """Read and check a whole MCAP recording.

    Args:
        path: The file.
        salvage: Return what precedes a truncation or corruption instead of raising.

    Raises:
        RecordingError: The file cannot be opened, is not MCAP, is cut short or corrupted
            (unless ``salvage``; a file that is not MCAP at all is refused anyway).
    """
    rec = Recording()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    try:
        stream = path.open("rb")
    except OSError as exc:
        raise RecordingError(path, 0, exc.strerror or str(exc)) from None
    with stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise RecordingError(path, 0, "not an MCAP file (it does not start with MCAP's magic)")
        stream.seek(0)
        footer = False
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                    schema = schemas.get(record.schema_id)
                    if schema is not None:
                        rec.schemas[record.topic] = schema.name
                    rec.encodings[record.topic] = record.message_encoding
                elif isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None:
                        raise ValueError(f"message on unknown channel {record.channel_id}")
                    rec.messages.append(
                        RecordedMessage(
                            channel.topic,
                            bytes(record.data),
                            record.log_time,
                            record.publish_time,
                            record.sequence,
                        )
                    )
                elif isinstance(record, Metadata):
                    rec.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Footer):
                    footer = True
            if not footer:
                raise EOFError("no footer")
        except Exception as exc:
            offset = stream.tell()
            reason = _reason(exc, at_end=offset >= os.fstat(stream.fileno()).st_size)
            if not salvage or offset <= 8:
                raise RecordingError(path, offset, reason) from None
            rec.complete, rec.stopped = False, f"at byte {offset}: {reason}"
    rec.messages.sort(key=lambda m: m.log_time)
    return rec


def _reason(exc: BaseException, at_end: bool) -> str:
    if at_end:
        return "the file ends mid-record or before its footer (truncated: a recorder killed?)"
    return f"{type(exc).__name__}: {exc}"[:200]

"""The one wire codec of comanip: messages as msgpack maps with named fields.

A payload is a msgpack map whose keys are the message's field names (``schema_version``
included); vectors are arrays of float64, enums are their integer codes (the sensor name is a
string), optional fields are ``nil`` when absent. A C++ or Rust client can write one with any
msgpack library; see ``docs/interfaces.md``.

:func:`decode` treats its input as hostile: whatever the bytes, it returns a valid message or
raises :class:`DecodeError`, never anything else, so a service can drop, count and log a bad
payload without a crash.
"""

from __future__ import annotations

import reprlib
from typing import Any, Final, TypeVar

import msgpack
import msgspec
from pydantic import ValidationError

from comanip.errors import ComanipError
from comanip.message_fields import SCHEMA_VERSION
from comanip.messages import Message
from comanip.wire_schema import mirror_of

MAX_PAYLOAD_BYTES: Final = 64 * 1024
"""Largest payload :func:`decode` accepts, in bytes; a valid message is well under 4 KiB."""

MAX_ARRAY_LEN: Final = 256
"""Longest msgpack array accepted (no field needs more than MAX_FAULTS = 32 elements)."""

MAX_MAP_LEN: Final = 64
"""Most entries of a msgpack map accepted (no message has more than 16 fields)."""

MAX_STR_LEN: Final = 1024
"""Longest msgpack string accepted, in bytes."""

MAX_REASON_CHARS: Final = 120
"""Longest parser explanation quoted in a DecodeError message (they go to rate-limited logs)."""

M = TypeVar("M", bound=Message)

_PAYLOAD_TYPES: Final = (bytes, bytearray, memoryview)

_short = reprlib.Repr()
_short.maxstring = 40
_short.maxother = 40
_short.maxlist = 8
_short.maxdict = 8
_short.maxlevel = 3


class DecodeError(ComanipError, ValueError):
    """A payload is not a valid message of the expected type.

    Attributes:
        field: Dotted name of the offending field (``"q"``, ``"schema_version"``), or None when
            the payload as a whole is bad (not msgpack, too large, not a map, ...).
    """

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


def encode(msg: Message) -> bytes:
    """Serialise a message to a msgpack map of its fields.

    Args:
        msg: Any comanip message (already valid, since messages validate on construction).

    Returns:
        The payload: a msgpack map, vectors as float64 arrays, enums as integers.
    """
    # A pydantic model's __dict__ holds exactly its fields, in declaration order; packing it
    # directly is twice as fast as model_dump(). IntEnum members pack as ints, StrEnum
    # members as strings, tuples as arrays and floats as float64: the same bytes as
    # msgpack.packb(msg.__dict__, use_bin_type=True), at a third of its cost (tests compare).
    return _ENCODER.encode(msg.__dict__)


def decode(payload: bytes | bytearray | memoryview, model: type[M]) -> M:
    """Parse and validate a payload as a message of type ``model``.

    Args:
        payload: The received bytes, at most :data:`MAX_PAYLOAD_BYTES`.
        model: The expected message class, e.g. :class:`~comanip.messages.RobotState`.

    Returns:
        The validated message.

    Raises:
        DecodeError: If the payload is too large, not exactly one msgpack document, not a map
            with string keys, of another schema version, or any field is missing, unknown, of
            the wrong type or shape, non-finite or out of range. Nothing else is raised.
    """
    if type(payload) is bytes:  # what Zenoh hands over: the quick path of the checks below
        size = len(payload)
    elif isinstance(payload, _PAYLOAD_TYPES):
        size = payload.nbytes if isinstance(payload, memoryview) else len(payload)
    else:
        raise DecodeError(f"payload must be bytes, got {type(payload).__name__}")
    if size > MAX_PAYLOAD_BYTES:
        raise DecodeError(f"payload of {size} bytes exceeds the limit of {MAX_PAYLOAD_BYTES}")
    quick = mirror_of(model)
    if quick is not None:
        try:
            return quick.decode(payload)  # type: ignore[no-any-return]
        except Exception:  # the full path below names what is wrong
            pass
    try:
        document = msgpack.unpackb(
            payload,
            raw=False,
            strict_map_key=True,
            max_str_len=MAX_STR_LEN,
            max_bin_len=MAX_STR_LEN,
            max_array_len=MAX_ARRAY_LEN,
            max_map_len=MAX_MAP_LEN,
            max_ext_len=0,
        )
    # Hostile bytes make msgpack raise ExtraData, FormatError, StackError, UnicodeDecodeError,
    # ValueError, TypeError and more; all of them mean the same thing here.
    except Exception as exc:
        reason = f"{type(exc).__name__}: {exc}"[:MAX_REASON_CHARS]
        raise DecodeError(f"not a single valid msgpack document ({reason})") from None
    return _validate(document, model)


_ENCODER: Final = msgspec.msgpack.Encoder()


def _validate(document: Any, model: type[M]) -> M:
    name = model.__name__
    if not isinstance(document, dict):
        raise DecodeError(f"{name}: top level must be a map, got {type(document).__name__}")
    for key in document:
        if not isinstance(key, str):
            raise DecodeError(f"{name}: map key {_short.repr(key)} is not a string")
    if "schema_version" not in document:
        raise DecodeError(f"{name}.schema_version: missing", "schema_version")
    version = document["schema_version"]
    if type(version) is not int or version != SCHEMA_VERSION:
        raise DecodeError(
            f"{name}.schema_version: {_short.repr(version)} is not supported "
            f"(this build reads {SCHEMA_VERSION})",
            "schema_version",
        )
    try:
        # model_validate's own call, without its Python wrapper (a µs of a 3–6 µs validation).
        validated: M = model.__pydantic_validator__.validate_python(document)
        return validated
    except ValidationError as exc:
        raise _to_decode_error(exc, name) from None
    except (TypeError, ValueError, OverflowError, RecursionError) as exc:
        raise DecodeError(f"{name}: cannot be validated ({type(exc).__name__})") from None


def _to_decode_error(exc: ValidationError, name: str) -> DecodeError:
    """Name the first offending field of a pydantic error, e.g. ``W[2]`` -> field ``W``."""
    errors = exc.errors(include_url=False)
    first = errors[0]
    loc = first["loc"]
    ctx = first.get("ctx") or {}
    names = [part for part in loc if isinstance(part, str)]
    if not names and isinstance(ctx.get("field"), str):
        names = [ctx["field"]]  # cross-field rules say which field they judged
    field = ".".join(names) or None
    path = "".join(f"[{part}]" if isinstance(part, int) else f".{part}" for part in loc)
    if first["type"] == "missing" and loc and isinstance(loc[-1], int):
        detail = f"too few elements (element {loc[-1]} missing)"
    else:
        detail = first["msg"]
        if first["type"] not in ("missing", "contact_rule", "unit_vector"):
            detail += f", got {_short.repr(first.get('input'))}"
    more = f" (and {len(errors) - 1} more errors)" if len(errors) > 1 else ""
    where = f"{name}{path}" if path else name
    return DecodeError(f"{where}: {detail}{more}", field)

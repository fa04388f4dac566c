"""The codec's quick path: msgspec mirrors of the message models, derived from them.

:func:`comanip.codec.decode` first tries a payload against a msgspec ``Struct`` built here
from the pydantic model's own field types and constraints (msgspec parses and checks in C,
about 1 µs for a robot state against 4–14 µs through msgpack and pydantic). A payload the
mirror accepts becomes the model without a second validation (:func:`construct`, what
pydantic's ``model_construct`` does, without its per-field loop), after the model's own
``mode="after"`` validators have run on it; anything the mirror rejects goes down the full
path, which gives the error naming the field. So the mirror may be stricter than the model,
never laxer:

- a finite float is a float with bounds (msgspec's bounds reject NaN, and ±inf past
  ±float max); integers are accepted for floats, as pydantic's strict mode accepts them;
- integers, booleans, enums and strings are msgspec's, which take no other type (no 1 for
  True, no 7.0 for 7, no bytes for a string), as the models' strict fields do;
- a string pattern's final ``$`` becomes ``\\Z`` (Python's ``$`` also matches before a final
  newline, the model's regex engine does not);
- ``schema_version`` is required (the model defaults it, but the codec rejects a payload
  without it).

A model with a field type or validator this translation does not know gets no mirror and
always takes the full path (today :class:`~comanip.messages.FaultStatus`, for its map).
"""

from __future__ import annotations

import math
import sys
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Annotated, Any, Final, TypeVar, Union

import annotated_types as at
import msgspec
from pydantic import AllowInfNan, BeforeValidator, Strict, StringConstraints
from pydantic.fields import FieldInfo

from comanip.errors import ParameterError
from comanip.message_fields import _exact_int, _exact_str
from comanip.messages import Message

_FLOAT_MAX: Final = sys.float_info.max
_INT64_MAX: Final = 2**63 - 1
_INT64_MIN: Final = -(2**63)

#: BeforeValidators whose check msgspec's own enum decoding already makes.
_KNOWN_BEFORE: Final = frozenset({_exact_int, _exact_str})


class UntranslatableError(TypeError):
    """A field type or constraint with no msgspec mirror: the model keeps the full path."""


@dataclass
class _Bounds:
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    max_length: int | None = None
    min_length: int | None = None
    pattern: str | None = None
    finite: bool = False

    def take(self, item: Any) -> None:
        """Fold one metadata entry of an ``Annotated`` type or a FieldInfo into the bounds."""
        if isinstance(item, FieldInfo):
            for inner in item.metadata:
                self.take(inner)
        elif isinstance(item, at.Ge):
            self.ge = _tighter(self.ge, item.ge, max)
        elif isinstance(item, at.Gt):
            self.gt = _tighter(self.gt, item.gt, max)
        elif isinstance(item, at.Le):
            self.le = _tighter(self.le, item.le, min)
        elif isinstance(item, at.Lt):
            self.lt = _tighter(self.lt, item.lt, min)
        elif isinstance(item, at.MaxLen):
            self.max_length = item.max_length
        elif isinstance(item, at.MinLen):
            self.min_length = item.min_length
        elif isinstance(item, AllowInfNan):
            self.finite = not item.allow_inf_nan
        elif isinstance(item, StringConstraints):
            unsupported = (item.strip_whitespace, item.to_upper, item.to_lower, item.ascii_only)
            if any(unsupported):
                raise UntranslatableError(f"string transformation {item}")
            if item.pattern is not None:
                if not isinstance(item.pattern, str):
                    raise UntranslatableError("compiled pattern")
                self.pattern = item.pattern
            if item.max_length is not None:
                self.max_length = item.max_length
            if item.min_length is not None:
                self.min_length = item.min_length
        elif isinstance(item, Strict):
            if not item.strict:
                raise UntranslatableError("Strict(False)")
        elif isinstance(item, BeforeValidator):
            if item.func not in _KNOWN_BEFORE:
                raise UntranslatableError(f"BeforeValidator {item.func}")
        else:
            raise UntranslatableError(f"metadata {item!r}")


def _tighter(old: Any, new: Any, pick: Callable[[Any, Any], Any]) -> Any:
    return new if old is None else pick(old, new)


def _strip(tp: Any, bounds: _Bounds) -> Any:
    """``tp`` without its Annotated layers, their metadata folded into ``bounds``."""
    while typing.get_origin(tp) is Annotated:
        base, *extras = typing.get_args(tp)
        for item in extras:
            bounds.take(item)
        tp = base
    return tp


def _meta(bounds: _Bounds, kind: type) -> msgspec.Meta | None:
    kw: dict[str, Any] = {}
    if kind is float:
        for name in ("ge", "gt", "le", "lt"):
            value = getattr(bounds, name)
            if value is not None:
                kw[name] = float(value)
        if bounds.finite:
            if "ge" not in kw and "gt" not in kw:
                kw["ge"] = -_FLOAT_MAX
            if "le" not in kw and "lt" not in kw:
                kw["le"] = _FLOAT_MAX
        for name, value in kw.items():
            if not math.isfinite(value):
                raise UntranslatableError(f"float bound {name}={value}")
    elif kind is int:
        low = bounds.ge if bounds.gt is None else bounds.gt + 1
        high = bounds.le if bounds.lt is None else bounds.lt - 1
        if bounds.ge is not None and bounds.gt is not None:
            low = max(bounds.ge, bounds.gt + 1)
        if bounds.le is not None and bounds.lt is not None:
            high = min(bounds.le, bounds.lt - 1)
        for value in (low, high):
            if value is not None and (value != int(value)):
                raise UntranslatableError(f"int bound {value}")
        if low is not None:
            kw["ge"] = max(int(low), _INT64_MIN)
        if high is not None:
            kw["le"] = min(int(high), _INT64_MAX)
    elif kind is str:
        if bounds.pattern is not None:
            pattern = bounds.pattern
            kw["pattern"] = pattern[:-1] + r"\Z" if pattern.endswith("$") else pattern
        if bounds.max_length is not None:
            kw["max_length"] = bounds.max_length
        if bounds.min_length is not None:
            kw["min_length"] = bounds.min_length
    elif kind is tuple:
        if bounds.max_length is not None:
            kw["max_length"] = bounds.max_length
        if bounds.min_length is not None:
            kw["min_length"] = bounds.min_length
    else:
        if any(
            getattr(bounds, name) is not None
            for name in ("ge", "gt", "le", "lt", "max_length", "min_length", "pattern")
        ):
            raise UntranslatableError(f"constraints on {kind}")
    return msgspec.Meta(**kw) if kw else None


def _annotate(tp: Any, meta: msgspec.Meta | None) -> Any:
    return tp if meta is None else Annotated[tp, meta]


def mirror_type(tp: Any, metadata: list[Any] | tuple[Any, ...] = ()) -> Any:
    """The msgspec type that accepts at most what pydantic accepts for ``tp`` + ``metadata``.

    Raises:
        UntranslatableError: For a type or constraint it does not know.
    """
    bounds = _Bounds()
    for item in metadata:
        bounds.take(item)
    return _mirror(tp, bounds)


def _mirror(tp: Any, bounds: _Bounds) -> Any:
    """:func:`mirror_type` of ``tp`` under the bounds folded so far (an Optional's own bounds
    apply to its inner type, as pydantic applies them)."""
    tp = _strip(tp, bounds)
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        args = typing.get_args(tp)
        if len(args) != 2 or type(None) not in args:
            raise UntranslatableError(f"union {tp}")
        (inner,) = [arg for arg in args if arg is not type(None)]
        return _mirror(inner, bounds) | None
    if origin is tuple:
        args = typing.get_args(tp)
        meta = _meta(bounds, tuple)
        if len(args) == 2 and args[1] is Ellipsis:
            return _annotate(tuple[mirror_type(args[0]), ...], meta)  # type: ignore[misc]
        if meta is not None:
            raise UntranslatableError("length bounds on a fixed tuple")
        return tuple[tuple(mirror_type(arg) for arg in args)]  # type: ignore[misc]
    if origin is not None:
        raise UntranslatableError(f"generic {tp}")
    if tp is bool:
        _meta(bounds, bool)
        return bool
    if isinstance(tp, type) and issubclass(tp, Enum):
        _meta(bounds, Enum)
        return tp
    if tp in (float, int, str):
        return _annotate(tp, _meta(bounds, tp))
    raise UntranslatableError(f"type {tp}")


@dataclass(frozen=True)
class Mirror:
    """A model's msgspec decoder and the validators to run on what it accepts."""

    model: type[Message]
    decoder: msgspec.msgpack.Decoder[Any]
    after: tuple[Callable[[Any], Any], ...]

    def decode(self, payload: bytes | bytearray | memoryview) -> Any:
        """The model of ``payload``, checked by the mirror and the model's after-validators.

        Raises:
            Exception: Whatever msgspec or a validator raises for a payload it does not take
                (:func:`comanip.codec.decode` then takes the full path, which names the field).
        """
        msg = construct(self.model, _asdict(self.decoder.decode(payload)))
        for check in self.after:
            check(msg)
        return msg


def build_mirror(model: type[Message]) -> Mirror:
    """The quick path for ``model``.

    Raises:
        UntranslatableError: If a field type, a constraint or a validator has no mirror.
    """
    decorators = model.__pydantic_decorators__
    if decorators.field_validators or decorators.root_validators or decorators.validators:
        raise UntranslatableError(f"{model.__name__} has field validators")
    after = []
    for decorator in decorators.model_validators.values():
        if decorator.info.mode != "after":
            raise UntranslatableError(f"{model.__name__} has a {decorator.info.mode} validator")
        after.append(decorator.func)
    config = model.model_config
    if config.get("extra") != "forbid" or model.__private_attributes__:
        raise UntranslatableError(f"{model.__name__}: extra fields or private attributes")
    fields: list[tuple[str, Any] | tuple[str, Any, Any]] = []
    for name, info in model.model_fields.items():
        if info.alias not in (None, name) or info.validation_alias is not None:
            raise UntranslatableError(f"{model.__name__}.{name} has an alias")
        tp = mirror_type(info.annotation, info.metadata)
        if info.is_required() or name == "schema_version":
            fields.append((name, tp))
        else:
            if info.default_factory is not None:
                raise UntranslatableError(f"{model.__name__}.{name} has a default factory")
            fields.append((name, tp, info.default))
    struct = msgspec.defstruct(
        f"{model.__name__}Wire", fields, kw_only=True, forbid_unknown_fields=True
    )
    return Mirror(model, msgspec.msgpack.Decoder(struct), tuple(after))


_new = object.__new__
_set = object.__setattr__
_asdict: Final = msgspec.structs.asdict


_M = TypeVar("_M", bound=Message)


def construct(model: type[_M], values: dict[str, Any]) -> _M:
    """``model`` holding ``values`` (every field, already valid), as ``model_construct`` makes
    it: the values as ``__dict__``, every field counted as set, no extra, no private."""
    msg = _new(model)
    _set(msg, "__dict__", values)
    _set(msg, "__pydantic_fields_set__", set(values))
    _set(msg, "__pydantic_extra__", None)
    _set(msg, "__pydantic_private__", None)
    return msg


_DEFAULTS: dict[type[Message], tuple[dict[str, Any], frozenset[str], frozenset[str]]] = {}


def built(model: type[_M], **values: Any) -> _M:
    """:func:`construct` of the fields given, the model's defaults for the others
    (``schema_version`` among them): for a message its own producer builds from values it
    holds valid, without pydantic's second pass.

    Raises:
        ParameterError: If a field without a default is missing, or a name is not a field.
    """
    known = _DEFAULTS.get(model)
    if known is None:
        defaults = {}
        for name, info in model.model_fields.items():
            if info.default_factory is not None:
                raise ParameterError(f"{model.__name__}.{name}: a default factory")
            if not info.is_required():
                defaults[name] = info.default
        fields = frozenset(model.model_fields)
        known = _DEFAULTS[model] = (defaults, fields - defaults.keys(), fields)
    defaults, required, fields = known
    if not (required <= values.keys() <= fields):
        missing = sorted(required - values.keys())
        unknown = sorted(values.keys() - fields)
        raise ParameterError(f"{model.__name__}: missing {missing}, unknown {unknown}")
    return construct(model, {**defaults, **values})


_MIRRORS: dict[type[Message], Mirror | None] = {}


def mirror_of(model: type[Message]) -> Mirror | None:
    """``model``'s mirror, built on first use; None for a model that has none."""
    try:
        return _MIRRORS[model]
    except KeyError:
        pass
    try:
        mirror: Mirror | None = build_mirror(model)
    except UntranslatableError:
        mirror = None
    _MIRRORS[model] = mirror
    return mirror

"""Decoding what arrives: subscriber samples and query replies, a bad payload dropped.

A payload that does not decode as its key's message is no message: it is dropped, and the
caller decides whether to count or log it (``on_bad``). :class:`.node.Node` does the same for a
service's own subscriptions, with ``seq`` bookkeeping on top; these are for the observers
(commands, experiments, watchers) that need only the decoded message.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Any, TypeVar

import zenoh

from comanip.codec import DecodeError, decode
from comanip.messages import Message

M = TypeVar("M", bound=Message)

BadPayload = Callable[[DecodeError], None]
"""Told of each payload that did not decode (it is dropped either way)."""


def decoding(
    model: type[M], on_message: Callable[[M], None], on_bad: BadPayload | None = None
) -> Callable[[zenoh.Sample], None]:
    """A Zenoh subscriber callback: decode each payload as ``model`` and pass it on; one that
    does not decode is dropped (and reported to ``on_bad``)."""

    def on_sample(sample: zenoh.Sample) -> None:
        try:
            msg = decode(sample.payload.to_bytes(), model)
        except DecodeError as exc:
            if on_bad is not None:
                on_bad(exc)
            return
        on_message(msg)

    return on_sample


def decoded_replies(
    replies: Iterable[Any], model: type[M], on_bad: BadPayload | None = None
) -> Iterator[M]:
    """The answers of a Zenoh ``get`` decoded as ``model``, in arrival order; error replies
    are skipped, payloads that do not decode dropped (and reported to ``on_bad``)."""
    for reply in replies:
        if reply.ok is None:
            continue
        try:
            yield decode(bytes(reply.ok.payload), model)
        except DecodeError as exc:
            if on_bad is not None:
                on_bad(exc)

"""Closing: the ``with`` block of every object that holds Zenoh entities or a thread.

Sessions' subscribers, queryables and tokens must be undeclared deterministically (an unclosed
callback subscriber is the classic shutdown hang), so each such object has a ``close`` and is a
context manager that calls it. This base writes that context manager once.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from types import TracebackType
from typing import Self


class Closing(ABC):
    """A context manager whose ``__exit__`` calls :meth:`close`; ``__enter__`` returns self."""

    @abstractmethod
    def close(self) -> None:
        """Release what the object holds; called once on leaving its ``with`` block."""

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

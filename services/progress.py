"""Progress of long commands: a bar on a terminal, plain lines anywhere else.

:class:`Progress` is one bar; :class:`StagedProgress` is a :data:`ProgressCallback` the
experiment runner, the calibration and the bench call with ``(stage, done, total, unit)``, one
bar a stage.

``comanip experiment``, ``calibrate``, ``soak`` and ``bench`` and the ``--worlds`` robustness
runs take minutes; on a terminal they redraw one line::

    calibrate  [##########----------]  12/24 poses  50 %  0:41 left 0:41

and when their output goes to a file, a pipe or a CI log they write plain lines instead, no
carriage returns or escape codes, at most one every ``plain_every_s`` (and the last one)::

    calibrate: 12/24 poses (50 %), 0:41

Messages of the command (:meth:`Progress.line`) are printed above the bar, which is drawn again
below them. No dependency: a bar is 20 characters of ``#`` and ``-``.
"""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable
from types import TracebackType
from typing import Final, TextIO

BAR_WIDTH: Final = 20
"""Characters of the bar."""

REDRAW_EVERY_S: Final = 0.1
"""Fastest redraw of the bar on a terminal [s]."""

PLAIN_EVERY_S: Final = 10.0
"""Default spacing of the plain lines [s]."""


def _number(value: float) -> str:
    """A count as an integer, anything else to a tenth."""
    return f"{value:.0f}" if float(value).is_integer() else f"{value:.1f}"


def _clock(seconds: float) -> str:
    minutes, secs = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


class Progress:
    """Shows how far a long piece of work is.

    Args:
        label: What is progressing (``"calibrate"``).
        total: How much there is in all (poses, worlds, seconds); None if unknown.
        unit: What is counted, after the numbers (``"poses"``).
        stream: Where to write (default ``sys.stdout``).
        tty: Draw a bar (True) or plain lines (False); default: whether ``stream`` is a
            terminal.
        plain_every_s: Least time between two plain lines [s]; 0 writes every update.
    """

    def __init__(
        self,
        label: str,
        total: float | None,
        unit: str = "",
        *,
        stream: TextIO | None = None,
        tty: bool | None = None,
        plain_every_s: float = PLAIN_EVERY_S,
    ) -> None:
        self.label = label
        self.total = total
        self.unit = unit
        self.stream = sys.stdout if stream is None else stream
        self.tty = self.stream.isatty() if tty is None else tty
        self.plain_every_s = plain_every_s
        self.done = 0.0
        self.note = ""
        self._start = time.monotonic()
        self._drawn_at = -float("inf")
        self._bar_shown = False
        self._closed = False
        self._last_plain: float | None = None  # ``done`` of the last plain line

    def update(self, done: float, note: str = "") -> None:
        """``done`` of ``total`` are done; ``note`` says what is going on now."""
        self.done, self.note = done, note
        now = time.monotonic()
        finished = self.total is not None and done >= self.total
        every = REDRAW_EVERY_S if self.tty else self.plain_every_s
        if finished or now - self._drawn_at >= every:
            self._draw(now)

    def line(self, text: str) -> None:
        """Print a message of the command; on a terminal above the bar."""
        if self.tty and self._bar_shown:
            self.stream.write("\r\033[K")
        self.stream.write(text + "\n")
        if self.tty and self._bar_shown:
            self._draw(time.monotonic())
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line (a terminal) or write the last plain line, once; nothing if
        nothing was shown."""
        if self._closed:
            return
        self._closed = True
        if self.tty:
            if self._bar_shown:
                self._draw(time.monotonic())
                self.stream.write("\n")
        elif self._last_plain is not None and self.done != self._last_plain:
            self._draw(time.monotonic())
        self.stream.flush()

    def _counts(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if self.total is None:
            return f"{_number(self.done)}{unit}"
        return f"{_number(self.done)}/{_number(self.total)}{unit}"

    def _fraction(self) -> float | None:
        if not self.total:
            return None
        return min(max(self.done / self.total, 0.0), 1.0)

    def _draw(self, now: float) -> None:
        self._drawn_at = now
        elapsed = now - self._start
        fraction = self._fraction()
        note = f"  {self.note}" if self.note else ""
        if not self.tty:
            percent = f" ({100 * fraction:.0f} %)" if fraction is not None else ""
            self.stream.write(f"{self.label}: {self._counts()}{percent}, {_clock(elapsed)}{note}\n")
            self._last_plain = self.done
            self.stream.flush()
            return
        if fraction is None:
            bar, percent, left = "", "", ""
        else:
            filled = round(BAR_WIDTH * fraction)
            bar = f" [{'#' * filled}{'-' * (BAR_WIDTH - filled)}]"
            percent = f"  {100 * fraction:3.0f} %"
            left = f" left {_clock(elapsed * (1 - fraction) / fraction)}" if fraction > 0 else ""
        text = f"{self.label}{bar}  {self._counts()}{percent}  {_clock(elapsed)}{left}{note}"
        # A line longer than the terminal wraps, and the carriage return redraws only its end.
        width = shutil.get_terminal_size().columns - 1
        self.stream.write(f"\r\033[K{text[:width]}")
        self.stream.flush()
        self._bar_shown = True

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


ProgressCallback = Callable[[str, float, float, str], None]
"""How long work reports itself: ``(stage, done, total, unit)``, from the thread that waits
for it (never a Zenoh callback), a few times a second at most."""


class StagedProgress:
    """A :data:`ProgressCallback` that shows one :class:`Progress` a stage, in turn.

    Args:
        label: Put before each stage's name (``"comanip experiment contact"``).
        stream, tty, plain_every_s: As for :class:`Progress`.
    """

    def __init__(
        self,
        label: str,
        *,
        stream: TextIO | None = None,
        tty: bool | None = None,
        plain_every_s: float = PLAIN_EVERY_S,
    ) -> None:
        self.label = label
        self._stream, self._tty, self._plain_every_s = stream, tty, plain_every_s
        self._stage: str | None = None
        self.current: Progress | None = None

    def __call__(self, stage: str, done: float, total: float, unit: str = "") -> None:
        if stage != self._stage or self.current is None:
            self.close()
            self._stage = stage
            self.current = Progress(
                f"{self.label} {stage}",
                total,
                unit,
                stream=self._stream,
                tty=self._tty,
                plain_every_s=self._plain_every_s,
            )
        self.current.total = total
        self.current.update(done)

    def close(self) -> None:
        if self.current is not None:
            self.current.close()
            self.current = None

    def __enter__(self) -> StagedProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

"""Process helpers of a service's ``__main__``: stop on SIGINT/SIGTERM, logging."""

from __future__ import annotations

import contextlib
import logging
import signal
import socket
import threading
from collections.abc import Callable, Iterator
from types import FrameType
from typing import Final

import zenoh

from comanip.errors import ComanipError

_log = logging.getLogger(__name__)

_RELAY_GRACE: Final = 0.05
"""How long the main thread may take to run its signal handler before the signal is sent to
it once more, in [s]."""

_RELAY_ECHO_WAIT: Final = 1.0
"""How long to wait for the main thread to handle a relayed signal, in [s]."""


STOP_SIGNALS: Final = (signal.SIGINT, signal.SIGTERM)
"""The signals that ask a comanip process to stop cleanly."""


class SignalWatcher:
    """Hears SIGINT and SIGTERM in a thread of its own, whichever thread the OS delivers to.

    CPython runs Python signal handlers in the main thread only, and only when it executes
    bytecode. The kernel may deliver a process-directed signal to any thread, e.g. one of
    Zenoh's; the main thread, blocked in ``Event.wait()``, then never wakes to run the handler
    (seen here: about one SIGTERM in fifteen). CPython's C-level handler does write every
    signal number to the wakeup fd (``signal.set_wakeup_fd``); this class reads it from a
    thread and calls ``on_signal(signum)`` there, at once.

    Main thread only. Installs a no-op Python handler for each of ``signals`` unless
    ``handler`` is given (a Python handler is what makes CPython catch the signal at all).

    Args:
        on_signal: Called from the watcher thread with the signal number.
        signals: The signals to watch.
        handler: Python-level handler to install for them, or None for a no-op.

    Raises:
        ComanipError: If called outside the main thread.
    """

    def __init__(
        self,
        on_signal: Callable[[int], None],
        signals: tuple[signal.Signals, ...] = STOP_SIGNALS,
        handler: Callable[[int, FrameType | None], None] | None = None,
    ) -> None:
        if threading.current_thread() is not threading.main_thread():
            raise ComanipError("SignalWatcher: signals can only be handled in the main thread")
        self._on_signal = on_signal
        self._signals = frozenset(int(sig) for sig in signals)
        self._reader, self._writer = socket.socketpair()
        self._writer.setblocking(False)  # set_wakeup_fd requires it
        self._previous_fd = signal.set_wakeup_fd(self._writer.fileno(), warn_on_full_buffer=False)
        chosen = handler or _ignore_signal
        self._previous = {sig: signal.signal(sig, chosen) for sig in signals}
        self._thread = threading.Thread(target=self._run, name="comanip-signals", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            try:
                data = self._reader.recv(64)
            except OSError:
                return
            if not data:
                return  # the writer was closed: close() ran
            for signum in data:
                if signum in self._signals:
                    try:
                        self._on_signal(signum)
                    except Exception:
                        _log.exception("signal callback failed")

    def close(self) -> None:
        """Restore the previous handlers and wakeup fd; stop the watcher thread."""
        for sig, old in self._previous.items():
            signal.signal(sig, old)
        signal.set_wakeup_fd(self._previous_fd)
        self._writer.close()
        self._thread.join()
        self._reader.close()


def _ignore_signal(signum: int, frame: FrameType | None) -> None:
    """The Python-level handler of watched signals: the watcher thread does the work."""


@contextlib.contextmanager
def stop_on_signal(stop: threading.Event) -> Iterator[threading.Event]:
    """Within the block, SIGINT and SIGTERM set ``stop`` instead of killing the process.

    Enter it before opening the Zenoh session, so that a signal during start-up (the launcher
    stopping a stack that is still starting) ends the service cleanly too. ``stop`` is set
    from a :class:`SignalWatcher` thread, so it is set at once even while the main thread
    waits. The previous handlers are restored on exit. Outside the main thread (a test
    running a service's ``main()`` in a thread) it installs nothing: only the main thread can
    handle signals.

    Args:
        stop: The service's stop event.

    Yields:
        ``stop``.
    """
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    watcher = SignalWatcher(lambda signum: stop.set())
    try:
        yield stop
    finally:
        watcher.close()


def run_until_signal(stop: threading.Event) -> None:
    """Block until ``stop`` is set; in the main thread SIGINT and SIGTERM set it.

    Same handlers as :func:`stop_on_signal`, for the wait only.

    Args:
        stop: The stop event; anything may set it to end the wait.
    """
    with stop_on_signal(stop):
        stop.wait()


def configure_logging(level: str = "info") -> None:
    """Configure Python logging for a service process and Zenoh's own log.

    Zenoh logs to stdout at ``RUST_LOG`` if set, else at ``error``.

    Args:
        level: Python logging level name (``debug``, ``info``, ``warning``, ``error``).
    """
    logging.basicConfig(
        level=level.upper(),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    zenoh.init_log_from_env_or("error")


class MainThreadRelay:
    """SIGINT as ``KeyboardInterrupt``, SIGTERM as ``SystemExit(143)``, in the main thread.

    Installs these handlers for ``signals`` (a subset of SIGINT, SIGTERM; SIGTERM raises only
    once) and makes sure they run even if another thread received the signal.

    CPython runs Python handlers in the main thread only, and a main thread blocked in a lock
    wait wakes only for a signal delivered to itself; the OS may deliver a process-directed
    signal to any thread (a Zenoh thread, say). A :class:`SignalWatcher` thread hears every
    signal; if the main thread's handler has not run within :data:`_RELAY_GRACE`, it sends
    the signal once more, to the main thread itself (``pthread_kill``).
    """

    def __init__(self, signals: tuple[signal.Signals, ...]) -> None:
        self._main = threading.main_thread().ident
        self._handled = {int(sig): threading.Event() for sig in signals}
        self._relayed = dict.fromkeys(self._handled, 0)
        self._exiting = False
        self._watcher = SignalWatcher(self._on_signal, signals, self._handler)

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        # Only this handler ever touches these events in the main thread: setting one
        # cannot deadlock on a lock the interrupted code holds.
        self._handled[signum].set()
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        if not self._exiting:  # a relayed copy of a SIGTERM already handled does nothing
            self._exiting = True
            raise SystemExit(128 + signum)

    def _on_signal(self, signum: int) -> None:
        handled = self._handled[signum]
        if self._relayed[signum]:
            # The echo of our own pthread_kill: wait for the main thread to handle it.
            self._relayed[signum] -= 1
            handled.wait(_RELAY_ECHO_WAIT)
            handled.clear()
            return
        if handled.wait(_RELAY_GRACE):
            handled.clear()
            return
        if self._main is not None:
            self._relayed[signum] += 1
            signal.pthread_kill(self._main, signum)

    def close(self) -> None:
        """Restore the previous handlers."""
        self._watcher.close()


def install_relay() -> MainThreadRelay | None:
    """Make SIGINT and SIGTERM reach the main thread, so ``with`` blocks (a launcher's) unwind.

    SIGTERM, when it has its default action (which would orphan a launcher's children),
    becomes ``SystemExit(143)``; SIGINT, when it has Python's default handler, stays
    ``KeyboardInterrupt``. Either way the exception unwinds through ``with Launcher``, whose
    ``__exit__`` stops the children. Handlers the application installed itself are left alone.

    Returns:
        The relay (:func:`restore_relay` undoes it), or None: not the main thread, or nothing
        to relay.
    """
    if threading.current_thread() is not threading.main_thread():
        return None
    signals: list[signal.Signals] = []
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signals.append(signal.SIGTERM)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signals.append(signal.SIGINT)
    return MainThreadRelay(tuple(signals)) if signals else None


def restore_relay(relay: MainThreadRelay) -> bool:
    """Undo :func:`install_relay`; only from the main thread (elsewhere it does nothing).

    Returns:
        True if the handlers were restored.
    """
    if threading.current_thread() is not threading.main_thread():
        return False
    relay.close()
    return True


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """In the main thread, make SIGINT and SIGTERM only log while the block runs.

    A second Ctrl-C while the launcher stops its children must not abandon half-stopped children;
    stopping is bounded by twice the stop timeout anyway.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        _log.warning("%s: already stopping, please wait", signal.Signals(signum).name)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)

"""The stack's child processes: started in their own process groups, watched, stopped.

:class:`Children` is the process half of :class:`~.launcher.Launcher`: it spawns each process
with its output in ``<workdir>/<name>.log`` (or the terminal), records how each ended
(:class:`~.launch_types.ProcessExit`) and which was the first to end unasked (the failure), and
sends SIGTERM then SIGKILL to a process group. Its state is guarded by the launcher's
condition, so the launcher waits on process exits and liveliness changes alike.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import subprocess
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from .launch_types import LaunchError, LogTarget, ProcessExit

_log = logging.getLogger("comanip.services.runtime.launcher")


@dataclass
class _Child:
    name: str
    process: subprocess.Popen[bytes]
    log: Path | None
    log_file: IO[bytes] | None


class Children:
    """The processes of one stack.

    Args:
        changed: The launcher's condition: it guards this state and is notified on each exit.
        workdir: Where the logs go.
        logs: ``files`` (``<workdir>/<name>.log``) or ``inherit`` (the terminal).
        env: Extra environment variables of every child.
        stop_timeout: Grace time between SIGTERM and SIGKILL [s].
        on_unexpected: Called (outside the lock) with a process that ended unasked and
            whether it is the stack's first such failure.
    """

    def __init__(
        self,
        changed: threading.Condition,
        workdir: Path,
        logs: LogTarget,
        env: Mapping[str, str],
        stop_timeout: float,
        on_unexpected: Callable[[ProcessExit, bool], None],
    ) -> None:
        self._changed = changed
        self._workdir = workdir
        self._logs = logs
        self._env = dict(env)
        self.stop_timeout = stop_timeout
        self._on_unexpected = on_unexpected
        self._children: dict[str, _Child] = {}
        self.exits: dict[str, ProcessExit] = {}  # under the condition
        self.failure: ProcessExit | None = None  # under the condition
        self.stopping = False  # under the condition

    @property
    def names(self) -> list[str]:
        """Every process started, by name (under the condition)."""
        return list(self._children)

    def pids(self) -> dict[str, int]:
        """The process id of every process started (under the condition)."""
        return {name: child.process.pid for name, child in self._children.items()}

    def all_exited(self) -> bool:
        """Every process started has exited (under the condition)."""
        return set(self.exits) == set(self._children)

    def log_of(self, name: str) -> Path | None:
        child = self._children.get(name)
        return None if child is None else child.log

    def spawn(self, name: str, argv: list[str], env: Mapping[str, str]) -> None:
        """Start ``argv`` as ``name`` in its own process group and watch it.

        Raises:
            LaunchError: If the stack is stopping or the process cannot be started.
        """
        log: Path | None = None
        log_file: IO[bytes] | None = None
        if self._logs == "files":
            log = self._workdir / f"{name}.log"
            log_file = log.open("wb")
        child_env = {**os.environ, "PYTHONUNBUFFERED": "1", **self._env, **env}
        # Spawn under the lock that stopping takes: a process is either registered before
        # the stop looks at the children, or never started.
        with self._changed:
            if self.stopping:
                if log_file is not None:
                    log_file.close()
                raise LaunchError(f"not starting {name}: the stack is stopping", dict(self.exits))
            try:
                process = subprocess.Popen(
                    argv,
                    env=child_env,
                    stdin=subprocess.DEVNULL,
                    stdout=log_file,
                    stderr=subprocess.STDOUT if log_file is not None else None,
                    # Own session and process group: the terminal's Ctrl-C reaches only the
                    # launcher, which stops the children in order.
                    start_new_session=True,
                )
            except OSError as exc:
                if log_file is not None:
                    log_file.close()
                message = f"cannot start {name} ({argv[0]}): {exc}"
                raise LaunchError(message, dict(self.exits)) from None
            child = _Child(name, process, log, log_file)
            self._children[name] = child
        _log.info("started %s (pid %d): %s", name, process.pid, " ".join(argv))
        threading.Thread(
            target=self._watch, args=(child,), name=f"watch-{name}", daemon=True
        ).start()

    def forget_exit(self, name: str) -> ProcessExit:
        """Before a restart (under the condition): the exit record of ``name``, removed."""
        previous = self.exits.pop(name)
        if self.failure is not None and self.failure.name == name:
            self.failure = None
        return previous

    def terminate(self, names: Sequence[str]) -> None:
        """SIGTERM to each of ``names`` still running, SIGKILL after the stop timeout."""
        with self._changed:
            running = [n for n in names if n not in self.exits]
        for name in running:
            self._signal(name, signal.SIGTERM)
        if not self.wait_exited(running, self.stop_timeout):
            for name in running:
                with self._changed:
                    exited = name in self.exits
                if not exited:
                    _log.warning("%s did not stop within %.1f s: SIGKILL", name, self.stop_timeout)
                    self._signal(name, signal.SIGKILL)
            self.wait_exited(running, self.stop_timeout)

    def wait_exited(self, names: Sequence[str], timeout: float) -> bool:
        with self._changed:
            return self._changed.wait_for(lambda: all(n in self.exits for n in names), timeout)

    def close_logs(self) -> None:
        for child in list(self._children.values()):
            if child.log_file is not None:
                child.log_file.close()

    def _signal(self, name: str, signum: signal.Signals) -> None:
        process = self._children[name].process
        if process.returncode is not None:
            return
        # The child leads its own process group: reach its children too.
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signum)

    def _watch(self, child: _Child) -> None:
        returncode = child.process.wait()
        with self._changed:
            expected = self.stopping
            record = ProcessExit(child.name, child.process.pid, returncode, expected, child.log)
            self.exits[child.name] = record
            first_failure = not expected and self.failure is None
            if first_failure:
                self.failure = record
            self._changed.notify_all()
        if not expected:
            self._on_unexpected(record, first_failure)

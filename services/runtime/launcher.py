"""Launcher: the router and the services, each in its own OS process, as one stack.

``comanip up`` and the experiment runner use it::

    with Launcher(["sim", "sensor_io", "safety", "controller"], workdir=run_dir,
                  mode="lockstep", robot_rate_hz=125, scenario_path=scenario) as stack:
        ...  # every service is alive here; stack.done is set if one of them dies

It starts the router and waits until its own client session reaches it, writes each
service's settings file and starts each process in its own process group
(:class:`~.launch_plan.LaunchPlan` says what, :class:`~.children.Children` does it), waits
until every service's liveliness token is visible, watches the processes (``keep_going``: the
rest keeps running when one dies, and :meth:`Launcher.restart` brings it back; else the first
death stops the stack), answers ``launcher/status`` and ``launcher/restart``
(:mod:`.stack_control`), and stops everything: the robot side first, then the other services,
then the router, SIGKILL to whatever is left after ``stop_timeout``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Literal, Self

import zenoh

from comanip.errors import ParameterError
from comanip.keys import DEFAULT_ROBOT, Keys

from .children import Children
from .kernels import warm_kernels
from .launch_plan import LaunchPlan
from .launch_types import (
    DEFAULT_START_TIMEOUT,
    DEFAULT_STOP_TIMEOUT,
    ROBOT_SIDE,
    ROUTER,
    LaunchError,
    LogTarget,
    ProcessExit,
    RouterKind,
    ServiceSpec,
)
from .liveliness import AliveWatcher
from .process import MainThreadRelay, deferred_signals, install_relay, restore_relay
from .settings import ClockMode
from .stack_control import StackControl, StackStatus, connect_operator
from .zenoh_config import DEFAULT_ROUTER_ENDPOINT

_log = logging.getLogger(__name__)


class Launcher:
    """Starts, watches and stops the router and the services of one stack.

    Args:
        services, workdir, mode, robot, robot_rate_hz, scenario_path, settings, router, listen,
            zenoh_mode, secure_dir, composed: What to start and with what; see
            :class:`~.launch_plan.LaunchPlan` (``services``: names or :class:`ServiceSpec` s).
        logs: Where the children's output goes (see :data:`LogTarget`).
        env: Extra environment variables of every child.
        start_timeout: Longest wait for the router and for all services to be alive, [s].
        stop_timeout: Grace time between SIGTERM and SIGKILL, [s].
        keep_going: A process that dies is recorded (:attr:`exits`, the ``launcher/status``
            queryable) and the rest keeps running: the robot side brings the arm to rest and
            holds its latch until a reset, and :meth:`restart` (or ``comanip restart``) starts
            the dead one again. False (experiments): the first death stops the stack.

    Raises:
        ParameterError: For a non-positive timeout, or what :class:`~.launch_plan.LaunchPlan`
            refuses.
    """

    def __init__(
        self,
        services: Sequence[ServiceSpec | str],
        *,
        workdir: Path,
        mode: ClockMode = "realtime",
        robot: str = DEFAULT_ROBOT,
        robot_rate_hz: float | None = None,
        scenario_path: Path | None = None,
        settings: Mapping[str, Mapping[str, Any]] | None = None,
        router: RouterKind = "auto",
        listen: str = DEFAULT_ROUTER_ENDPOINT,
        zenoh_mode: Literal["client", "peer"] = "client",
        logs: LogTarget = "files",
        env: Mapping[str, str] | None = None,
        start_timeout: float = DEFAULT_START_TIMEOUT,
        stop_timeout: float = DEFAULT_STOP_TIMEOUT,
        secure_dir: Path | None = None,
        keep_going: bool = False,
        composed: bool = False,
    ) -> None:
        self._keep_going = keep_going
        if start_timeout <= 0.0 or stop_timeout <= 0.0:
            raise ParameterError("start_timeout and stop_timeout must be > 0 s")
        self._plan = LaunchPlan(
            [s if isinstance(s, ServiceSpec) else ServiceSpec(s) for s in services],
            workdir=workdir,
            keys=Keys(robot),
            mode=mode,
            robot_rate_hz=robot_rate_hz,
            scenario_path=scenario_path,
            settings=settings or {},
            router=router,
            listen=listen,
            zenoh_mode=zenoh_mode,
            secure_dir=secure_dir,
            composed=composed,
        )
        self._workdir = self._plan.workdir
        self._keys = self._plan.keys
        self._listen = listen
        self._start_timeout = start_timeout
        self._stop_timeout = stop_timeout

        self._changed = threading.Condition()
        self._procs = Children(
            self._changed, self._workdir, logs, env or {}, stop_timeout, self._on_unexpected
        )
        self._alive: set[str] = set()
        self._started = False
        self._stop_lock = threading.Lock()
        self._done = threading.Event()
        self._session: zenoh.Session | None = None
        self._watcher: AliveWatcher | None = None
        self._signal_relay: MainThreadRelay | None = None
        self._control: StackControl | None = None
        self._restarts: dict[str, int] = {}
        self._status_seq = 0

    @property
    def services(self) -> list[str]:
        """The names of the services of this stack, in start order."""
        return self._plan.services

    @property
    def endpoint(self) -> str:
        """The router's endpoint: every service connects to it, and so can other tools."""
        return self._listen

    @property
    def done(self) -> threading.Event:
        """Set when the stack stops: :meth:`request_stop`, :meth:`stop` or a process died."""
        return self._done

    @property
    def failure(self) -> ProcessExit | None:
        """The first process that exited without being asked to, or None."""
        with self._changed:
            return self._procs.failure

    @property
    def exits(self) -> dict[str, ProcessExit]:
        """How each process that ended so far ended, by name."""
        with self._changed:
            return dict(self._procs.exits)

    @property
    def pids(self) -> dict[str, int]:
        """The process id of every process started, by name (``"router"`` included)."""
        with self._changed:
            return self._procs.pids()

    @property
    def alive(self) -> frozenset[str]:
        """The services whose liveliness token is visible now."""
        with self._changed:
            return frozenset(self._alive)

    def settings_path(self, service: str) -> Path:
        """Where the settings file of ``service`` is written."""
        return self._plan.settings_path(service)

    def service_settings(self, service: str) -> dict[str, Any]:
        """What the settings file of ``service`` will hold: the common fields merged under its
        own settings (the deployment tests compare it with ``compose.yaml``).

        Raises:
            ParameterError: If ``service`` is not one of this stack's services.
        """
        spec = self._plan.spec(service)
        if spec is not None:
            return self._plan.service_settings(spec)
        raise ParameterError(f"{service!r} is not a service of this stack {self.services}")

    def restart(self, service: str) -> str:
        """Start ``service`` (or the router) again with the same settings, once its process has
        exited (``keep_going`` stacks). Motion is not re-armed: the latches hold until a reset.

        Returns:
            What was done, for people.

        Raises:
            ParameterError: If ``service`` is not one of this stack's processes or still runs.
            LaunchError: If the stack is stopping or the process cannot be started.
        """
        argv, env = self._plan.process_command(service)
        # A process just killed: its watcher thread records the exit a moment later.
        self._procs.wait_exited([service], self._stop_timeout)
        with self._changed:
            if service not in self._procs.exits:
                raise ParameterError(f"{service} is still running")
            previous = self._procs.forget_exit(service)
            self._restarts[service] = self._restarts.get(service, 0) + 1
        self._procs.spawn(service, argv, env)
        pid = self.pids[service]
        return (
            f"{service} started again (pid {pid}; before: {previous.describe()}); latched "
            "faults hold until `comanip reset`"
        )

    def snapshot(self) -> StackStatus:
        """The launcher's view of its processes (what ``launcher/status`` answers)."""
        with self._changed:
            self._status_seq += 1
            return StackStatus(
                stamp=time.monotonic(),
                seq=self._status_seq,
                services=tuple(self.services),
                pids=self._procs.pids(),
                exits={name: record.describe() for name, record in self._procs.exits.items()},
                restarts=dict(self._restarts),
            )

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.stop()
        failure = self.failure
        if failure is not None and exc_type is None:
            raise LaunchError(f"the stack failed: {failure.describe()}", self.exits)

    def start(self) -> None:
        """Start the router and the services; return once every service is alive.

        Raises:
            LaunchError: If the router or a service does not come up within the start
                timeout, or a process exits first; everything started is stopped first.
        """
        with self._changed:
            if self._started:
                raise LaunchError("a Launcher starts once; make a new one", self.exits)
            self._started = True
        self._workdir.mkdir(parents=True, exist_ok=True)
        self._signal_relay = install_relay()
        try:
            # Compiled here once, so the services load them from numba's cache instead of
            # compiling the same kernels side by side past the start timeout (.kernels).
            if (took := warm_kernels()) > 2.0:
                _log.info("compiled the kernels in %.1f s (cached from now on)", took)
            router = self._plan.router_command()
            if router is not None:
                self._procs.spawn(ROUTER, router, {})
            self._connect()
            for spec in self._plan.specs:
                self._plan.write_settings(spec)
                if spec.name not in self._plan.hosted:
                    self._procs.spawn(spec.name, self._plan.argv(spec), spec.env)
            self._wait_alive()
        except BaseException:
            self.stop()
            raise

    def request_stop(self) -> None:
        """Ask the stack to stop: sets :attr:`done` and interrupts a :meth:`start` in progress.

        Safe from any thread; not from a signal handler (it takes a lock): a handler should
        hand it to a thread, as :func:`~comanip.services.runtime.stop_on_signal` does.
        """
        self._done.set()
        with self._changed:
            self._changed.notify_all()

    def wait(self, timeout: float | None = None) -> ProcessExit | None:
        """Block until the stack is done (stop requested or a process died), at most
        ``timeout`` [s] (None: for ever); the failed process, or None if none failed."""
        self._done.wait(timeout)
        return self.failure

    def wait_stopped(self, timeout: float | None = None) -> bool:
        """Block until every process started has exited (after a stop or a failure), at most
        ``timeout`` [s] (None: for ever); True if all have."""
        with self._changed:
            return self._changed.wait_for(self._procs.all_exited, timeout)

    def stop(self) -> dict[str, ProcessExit]:
        """Stop every process: SIGTERM, then SIGKILL after the stop timeout. Idempotent.

        The robot side first (ur_bridge sends ``speedStop`` on its way out and waits for the
        arm to decelerate; the sim's arm stops with it), then the other services (all at
        once), then the launcher's session, then the router, so no service loses its router
        while it shuts down and no arm moves while its controller goes.

        Returns:
            How each process ended, by name.
        """
        with self._stop_lock:
            with self._changed:
                self._procs.stopping = True
                services = [n for n in self._procs.names if n != ROUTER]
                has_router = ROUTER in self._procs.names
            self._done.set()
            if self._signal_relay is not None and restore_relay(self._signal_relay):
                self._signal_relay = None
            with deferred_signals():
                self._procs.terminate([n for n in services if n in ROBOT_SIDE])
                self._procs.terminate([n for n in services if n not in ROBOT_SIDE])
                if self._control is not None:
                    self._control.close()
                    self._control = None
                if self._watcher is not None:
                    self._watcher.close()
                    self._watcher = None
                if self._session is not None:
                    # The stubs leave Session.close unannotated.
                    self._session.close()  # type: ignore[no-untyped-call]
                    self._session = None
                if has_router:
                    self._procs.terminate([ROUTER])
                self._procs.close_logs()
        return self.exits

    def _connect(self) -> None:
        """Open the launcher's client session, retrying while the router starts."""
        plan = self._plan
        self._session = connect_operator(
            self._listen,
            None if plan.secure_dir is None else plan.zenoh_file("operator"),
            self._start_timeout,
            self._done,
            lambda: self.exits,
        )
        self._watcher = AliveWatcher(self._session, self._keys, self._on_alive_change)
        self._control = StackControl(self._session, self._keys, self.snapshot, self.restart)

    def _wait_alive(self) -> None:
        wanted = set(self.services)
        with self._changed:
            self._changed.wait_for(
                lambda: (
                    wanted <= self._alive or self._procs.failure is not None or self._done.is_set()
                ),
                self._start_timeout,
            )
            failure = self._procs.failure
            missing = wanted - self._alive
        if failure is not None:
            raise LaunchError(f"a process died during start: {failure.describe()}", self.exits)
        if missing and self._done.is_set():
            raise LaunchError("start interrupted: stop requested", self.exits)
        if missing:
            found = (self._procs.log_of(name) for name in sorted(missing))
            logs = ", ".join(str(log) for log in found if log is not None)
            raise LaunchError(
                f"not alive after {self._start_timeout:.0f} s: {sorted(missing)}"
                + (f" (logs: {logs})" if logs else ""),
                self.exits,
            )
        _log.info("all services alive: %s", ", ".join(self.services))

    def _on_unexpected(self, record: ProcessExit, first_failure: bool) -> None:
        _log.error("%s", record.describe())
        if self._keep_going:
            _log.error(
                "the rest of the stack keeps running; to bring it back: `comanip restart %s`, "
                "then `comanip reset`",
                record.name,
            )
            return
        if first_failure:
            self._done.set()
            threading.Thread(target=self.stop, name="launcher-stop", daemon=True).start()

    def _on_alive_change(self, service: str, alive: bool) -> None:
        with self._changed:
            if alive:
                self._alive.add(service)
            else:
                self._alive.discard(service)
            stopping = self._procs.stopping
            self._changed.notify_all()
        if not alive and not stopping:
            _log.warning("%s: liveliness token lost", service)


__all__ = ["Launcher"]

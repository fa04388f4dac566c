"""Launcher: the router and the services, each in its own OS process, as one stack.

``comanip up`` and the experiment runner use it::

    with Launcher(["sim", "sensor_io", "safety", "controller"], workdir=run_dir,
                  mode="lockstep", robot_rate_hz=125, scenario_path=scenario) as stack:
        ...  # every service is alive here; stack.done is set if one of them dies

What it does:

* starts the router (``zenohd`` when on PATH and ``router="auto"``, else
  ``python -m comanip.services.runtime.router``) and waits until its own client session
  connects to it;
* writes each service's settings to ``<workdir>/<service>.json`` (the common fields robot,
  mode, zenoh, robot_rate_hz, scenario, merged under the per-service settings it is given)
  and starts ``python -m comanip.services.<service> --config <that file>`` in its own process
  group, its output in ``<workdir>/<service>.log`` (or the terminal);
* waits until every service's liveliness token is visible (a process that exits first fails
  the start at once);
* watches the processes: if one exits while the stack runs, it records which one failed
  (:attr:`Launcher.failure`); with ``keep_going`` (``comanip up``) the rest keeps running, the
  robot side holding the arm at rest until a reset, and :meth:`Launcher.restart` brings the
  dead one back; without, it stops all the others and sets :attr:`Launcher.done`;
* answers the operator's tools on ``launcher/status`` and ``launcher/restart``
  (:mod:`.stack_control`: ``comanip status`` names a dead process and how it ended,
  ``comanip restart SERVICE`` starts it again);
* stops everything on :meth:`Launcher.stop` (and on leaving the ``with`` block): SIGTERM to
  the robot side first (the arm comes to rest), then the other services, then the router,
  SIGKILL to whatever is left after ``stop_timeout``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Final, Literal, Self

import zenoh

from comanip.errors import ParameterError
from comanip.keys import DEFAULT_ROBOT, Keys, Service

from .faults import fault_file_for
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
from .mappings import deep_merge
from .process import MainThreadRelay, deferred_signals
from .settings import ClockMode
from .stack_control import StackControl, StackStatus
from .zenoh_config import DEFAULT_ROUTER_ENDPOINT, ZenohSettings, make_config

_ROUTER_ATTEMPT: Final = 1.0
"""Length of one attempt to reach the router, in [s]; between attempts the router's process
is checked, so a router that died is reported at once instead of after the full timeout."""

_FAST_RETRY: Final = {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 2}
"""Zenoh connect retry of the launcher's own session: the router comes up within a second."""

_log = logging.getLogger(__name__)


@dataclass
class _Child:
    name: str
    process: subprocess.Popen[bytes]
    log: Path | None
    log_file: IO[bytes] | None


class Launcher:
    """Starts, watches and stops the router and the services of one stack.

    Args:
        services: Service names or :class:`ServiceSpec` s, started in this order.
        workdir: Directory for the settings files and logs; created if missing.
        mode: Clock of every service (``realtime`` or ``lockstep``).
        robot: Robot name of every service's keys.
        robot_rate_hz: Robot control rate handed to every service, [Hz]; None: not set.
        scenario_path: Scenario file handed to every service; None: not set.
        settings: Per-service settings by name, merged over each spec's own settings.
        router: Which router to start (see :data:`RouterKind`).
        listen: The router's endpoint; every service connects to it.
        zenoh_mode: Zenoh mode of the services: ``client`` (all traffic through the router)
            or ``peer`` (the router is only the entry point; the services then link to each
            other directly, which saves about 80 µs a hop on one machine).
        logs: Where the children's output goes (see :data:`LogTarget`).
        env: Extra environment variables of every child.
        start_timeout: Longest wait for the router and for all services to be alive, [s].
        stop_timeout: Grace time between SIGTERM and SIGKILL, [s].
        secure_dir: The secure lab profile (docs/security.md): a folder made by
            ``comanip certs``; the router loads its ``zenoh/router.json5`` (mutual TLS, ACL),
            each service its ``zenoh/<service>.json5``, the launcher's own session
            ``zenoh/operator.json5``. ``listen`` must then be a ``tls/`` endpoint the router's
            certificate names, and ``zenoh_mode`` ``client``. None: plain TCP.
        composed: The composed deployment (docs/deployment.md): sensor_io, safety and the
            controller run inside the sim's process (``python -m comanip.services.composed``),
            one loop, every key still published; each keeps its own settings file. The
            process is the sim's in :attr:`pids` and :attr:`exits`; the loop's own timing goes
            to ``<workdir>/composed_timing.json`` at exit.
        keep_going: A process that dies is recorded (:attr:`exits`, the ``launcher/status``
            queryable) and the rest keeps running: the robot side brings the arm to rest and
            holds its latch until a reset, and :meth:`restart` (or ``comanip restart``) starts
            the dead one again. False (experiments): the first death stops the stack.

    Raises:
        ParameterError: For an unknown or repeated service name or a non-positive timeout,
            or ``secure_dir`` without its router config or with ``zenoh_mode="peer"``.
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
        self._specs = [s if isinstance(s, ServiceSpec) else ServiceSpec(s) for s in services]
        self._keep_going = keep_going
        names = [spec.name for spec in self._specs]
        if len(set(names)) != len(names):
            raise ParameterError(f"services: each may be launched once, got {names}")
        unknown = set(settings or {}) - set(names)
        if unknown:
            raise ParameterError(f"settings: for services not launched: {sorted(unknown)}")
        if start_timeout <= 0.0 or stop_timeout <= 0.0:
            raise ParameterError("start_timeout and stop_timeout must be > 0 s")
        self._workdir = Path(workdir)
        self._keys = Keys(robot)
        self._mode = mode
        self._robot_rate_hz = robot_rate_hz
        self._scenario_path = scenario_path
        self._settings = {name: dict(values) for name, values in (settings or {}).items()}
        self._router_kind = router
        self._listen = listen
        self._zenoh_mode = zenoh_mode
        self._logs = logs
        self._env = dict(env or {})
        self._start_timeout = start_timeout
        self._stop_timeout = stop_timeout
        self._secure_dir = None if secure_dir is None else Path(secure_dir).resolve()
        if self._secure_dir is not None:
            if zenoh_mode != "client":
                raise ParameterError(
                    "secure_dir: the ACL runs in the router; use zenoh_mode client"
                )
            if not self._zenoh_file(ROUTER).is_file():
                raise ParameterError(f"secure_dir: no {self._zenoh_file(ROUTER)} (comanip certs)")

        self._hosted = _hosted_services(names, composed, secure_dir)

        self._changed = threading.Condition()
        self._children: dict[str, _Child] = {}
        self._exits: dict[str, ProcessExit] = {}
        self._alive: set[str] = set()
        self._failure: ProcessExit | None = None
        self._started = False
        self._stopping = False
        self._stop_lock = threading.Lock()
        self._done = threading.Event()
        self._session: zenoh.Session | None = None
        self._watcher: AliveWatcher | None = None
        self._signal_relay: MainThreadRelay | None = None
        self._control: StackControl | None = None
        self._restarts: dict[str, int] = {}
        self._status_seq = 0

    # -- public state --------------------------------------------------------------------

    @property
    def services(self) -> list[str]:
        """The names of the services of this stack, in start order."""
        return [spec.name for spec in self._specs]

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
            return self._failure

    @property
    def exits(self) -> dict[str, ProcessExit]:
        """How each process that ended so far ended, by name."""
        with self._changed:
            return dict(self._exits)

    @property
    def pids(self) -> dict[str, int]:
        """The process id of every process started, by name (``"router"`` included)."""
        with self._changed:
            return {name: child.process.pid for name, child in self._children.items()}

    @property
    def alive(self) -> frozenset[str]:
        """The services whose liveliness token is visible now."""
        with self._changed:
            return frozenset(self._alive)

    def settings_path(self, service: str) -> Path:
        """Where the settings file of ``service`` is written."""
        return self._workdir / f"{service}.json"

    def service_settings(self, service: str) -> dict[str, Any]:
        """What the settings file of ``service`` will hold: the common fields merged under its
        own settings (the deployment tests compare it with ``compose.yaml``).

        Raises:
            ParameterError: If ``service`` is not one of this stack's services.
        """
        for spec in self._specs:
            if spec.name == service:
                return self._service_settings(spec)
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
        if service in self._hosted:
            raise ParameterError(
                f"{service} runs inside the sim's process (composed deployment): restart sim"
            )
        spec = next((s for s in self._specs if s.name == service), None)
        command = self._router_command() if service == ROUTER else None
        if spec is None and command is None:
            raise ParameterError(f"{service!r} is not a process of this stack {self.services}")
        # A process just killed: its watcher thread records the exit a moment later.
        self._wait_exited([service], self._stop_timeout)
        with self._changed:
            if service not in self._exits:
                raise ParameterError(f"{service} is still running")
            previous = self._exits.pop(service)
            if self._failure is not None and self._failure.name == service:
                self._failure = None
            self._restarts[service] = self._restarts.get(service, 0) + 1
        if spec is not None:
            self._spawn(spec.name, self._argv(spec), spec.env)
        elif command is not None:
            self._spawn(ROUTER, command, {})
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
                pids={name: child.process.pid for name, child in self._children.items()},
                exits={name: record.describe() for name, record in self._exits.items()},
                restarts=dict(self._restarts),
            )

    # -- lifecycle -----------------------------------------------------------------------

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
        self._install_signal_relay()
        try:
            self._start_router()
            self._connect()
            for spec in self._specs:
                self._start_service(spec)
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
        """Block until the stack is done (stop requested or a process died).

        Args:
            timeout: Longest wait in [s]; None waits for ever.

        Returns:
            The failed process, or None if none failed.
        """
        self._done.wait(timeout)
        return self.failure

    def wait_stopped(self, timeout: float | None = None) -> bool:
        """Block until every process started has exited (after a stop or a failure).

        Args:
            timeout: Longest wait in [s]; None waits for ever.

        Returns:
            True if all have exited.
        """
        with self._changed:
            return self._changed.wait_for(lambda: set(self._exits) == set(self._children), timeout)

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
                self._stopping = True
                services = [n for n in self._children if n != ROUTER]
                has_router = ROUTER in self._children
            self._done.set()
            self._restore_signal_handlers()
            with deferred_signals():
                self._terminate([n for n in services if n in ROBOT_SIDE])
                self._terminate([n for n in services if n not in ROBOT_SIDE])
                if self._control is not None:
                    self._control.close()
                    self._control = None
                if self._watcher is not None:
                    self._watcher.close()
                    self._watcher = None
                if self._session is not None:
                    _close_session(self._session)
                    self._session = None
                if has_router:
                    self._terminate([ROUTER])
                for child in list(self._children.values()):
                    if child.log_file is not None:
                        child.log_file.close()
        return self.exits

    # -- starting ------------------------------------------------------------------------

    def _router_command(self) -> list[str] | None:
        kind = self._router_kind
        zenohd = shutil.which("zenohd")
        if kind == "none":
            return None
        if kind == "zenohd" or (kind == "auto" and zenohd is not None):
            if zenohd is None:
                raise LaunchError("router='zenohd' but zenohd is not on PATH", {})
            zenohd_argv = [zenohd, "--listen", self._listen, "--no-multicast-scouting"]
            if self._secure_dir is not None:
                zenohd_argv += ["-c", str(self._zenoh_file(ROUTER))]
            return zenohd_argv
        router = [sys.executable, "-m", "comanip.services.runtime.router", "--listen", self._listen]
        if self._secure_dir is not None:
            router += ["--config", str(self._zenoh_file(ROUTER))]
        return router

    def _zenoh_file(self, name: str) -> Path:
        """The secure profile's Zenoh config of ``name`` (router, a service, operator)."""
        if self._secure_dir is None:
            raise ParameterError("not a secure stack: the launcher has no secure_dir")
        return self._secure_dir / "zenoh" / f"{name}.json5"

    def _start_router(self) -> None:
        command = self._router_command()
        if command is not None:
            self._spawn(ROUTER, command, {})

    def _connect(self) -> None:
        """Open the launcher's client session, retrying while the router starts."""
        settings = ZenohSettings(
            mode="client",
            connect=(self._listen,),
            connect_timeout=_ROUTER_ATTEMPT,
            extra={"connect/retry": _FAST_RETRY},
            config_file=None if self._secure_dir is None else self._zenoh_file("operator"),
        )
        deadline = time.monotonic() + self._start_timeout
        while True:
            try:
                self._session = zenoh.open(make_config(settings))
                break
            except zenoh.ZError as exc:
                if self._done.is_set():
                    raise LaunchError("start interrupted: stop requested", self.exits) from None
                router_exit = self.exits.get(ROUTER)
                if router_exit is not None:
                    raise LaunchError(
                        f"the router did not start: {router_exit.describe()}", self.exits
                    ) from None
                if time.monotonic() > deadline:
                    raise LaunchError(
                        f"no router reachable at {self._listen} after "
                        f"{self._start_timeout:.0f} s: {exc}",
                        self.exits,
                    ) from None
        self._watcher = AliveWatcher(self._session, self._keys, self._on_alive_change)
        self._control = StackControl(self._session, self._keys, self.snapshot, self.restart)

    def _service_settings(self, spec: ServiceSpec) -> dict[str, Any]:
        common: dict[str, Any] = {
            "robot": self._keys.robot,
            "mode": self._mode,
            "zenoh": {"mode": self._zenoh_mode, "connect": [self._listen]},
        }
        if self._secure_dir is not None:
            common["zenoh"]["config_file"] = str(self._zenoh_file(spec.name))
        if self._robot_rate_hz is not None:
            common["robot_rate_hz"] = self._robot_rate_hz
        if self._scenario_path is not None:
            common["scenario"] = str(Path(self._scenario_path).resolve())
        # Latched faults survive a restart of the service in this workdir (runtime.faults).
        common["fault_file"] = str(fault_file_for(self._workdir.resolve(), spec.name))
        merged = deep_merge(common, dict(spec.settings))
        return deep_merge(merged, self._settings.get(spec.name, {}))

    def _start_service(self, spec: ServiceSpec) -> None:
        path = self.settings_path(spec.name)
        path.write_text(json.dumps(self._service_settings(spec), indent=2) + "\n")
        if spec.name not in self._hosted:
            self._spawn(spec.name, self._argv(spec), spec.env)

    def _argv(self, spec: ServiceSpec) -> list[str]:
        """The command line of ``spec``'s process; in the composed deployment the sim's hosts
        the others (their settings files are written before, in start order)."""
        if not self._hosted or spec.name != Service.SIM.value:
            return spec.argv(self.settings_path(spec.name))
        argv = [sys.executable, "-m", "comanip.services.composed"]
        for name in sorted(self._hosted):
            argv += [f"--{name.replace('_', '-')}", str(self.settings_path(name).resolve())]
        argv += ["--timing", str((self._workdir / "composed_timing.json").resolve())]
        return [*argv, "--config", str(self.settings_path(spec.name))]

    def _spawn(self, name: str, argv: list[str], env: Mapping[str, str]) -> None:
        log: Path | None = None
        log_file: IO[bytes] | None = None
        if self._logs == "files":
            log = self._workdir / f"{name}.log"
            log_file = log.open("wb")
        child_env = {**os.environ, "PYTHONUNBUFFERED": "1", **self._env, **env}
        # Spawn under the lock that stop() takes to mark the stack as stopping: a process is
        # either registered before stop() looks at the children, or never started.
        with self._changed:
            if self._stopping:
                if log_file is not None:
                    log_file.close()
                raise LaunchError(f"not starting {name}: the stack is stopping", self.exits)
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
                raise LaunchError(f"cannot start {name} ({argv[0]}): {exc}", self.exits) from None
            child = _Child(name, process, log, log_file)
            self._children[name] = child
        _log.info("started %s (pid %d): %s", name, process.pid, " ".join(argv))
        threading.Thread(
            target=self._watch, args=(child,), name=f"watch-{name}", daemon=True
        ).start()

    def _wait_alive(self) -> None:
        wanted = set(self.services)
        with self._changed:
            self._changed.wait_for(
                lambda: wanted <= self._alive or self._failure is not None or self._done.is_set(),
                self._start_timeout,
            )
            failure = self._failure
            missing = wanted - self._alive
        if failure is not None:
            raise LaunchError(f"a process died during start: {failure.describe()}", self.exits)
        if missing and self._done.is_set():
            raise LaunchError("start interrupted: stop requested", self.exits)
        if missing:
            logs = ", ".join(
                str(self._children[name].log) for name in sorted(missing) if name in self._children
            )
            raise LaunchError(
                f"not alive after {self._start_timeout:.0f} s: {sorted(missing)}"
                + (f" (logs: {logs})" if logs else ""),
                self.exits,
            )
        _log.info("all services alive: %s", ", ".join(self.services))

    # -- watching ------------------------------------------------------------------------

    def _watch(self, child: _Child) -> None:
        returncode = child.process.wait()
        with self._changed:
            expected = self._stopping
            record = ProcessExit(child.name, child.process.pid, returncode, expected, child.log)
            self._exits[child.name] = record
            first_failure = not expected and self._failure is None
            if first_failure:
                self._failure = record
            self._changed.notify_all()
        if expected:
            return
        _log.error("%s", record.describe())
        if self._keep_going:
            _log.error(
                "the rest of the stack keeps running; to bring it back: `comanip restart %s`, "
                "then `comanip reset`",
                child.name,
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
            stopping = self._stopping
            self._changed.notify_all()
        if not alive and not stopping:
            _log.warning("%s: liveliness token lost", service)

    # -- stopping ------------------------------------------------------------------------

    def _terminate(self, names: Sequence[str]) -> None:
        running = [n for n in names if n not in self.exits]
        for name in running:
            self._signal(name, signal.SIGTERM)
        if not self._wait_exited(running, self._stop_timeout):
            for name in running:
                if name not in self.exits:
                    _log.warning("%s did not stop within %.1f s: SIGKILL", name, self._stop_timeout)
                    self._signal(name, signal.SIGKILL)
            self._wait_exited(running, self._stop_timeout)

    def _signal(self, name: str, signum: signal.Signals) -> None:
        process = self._children[name].process
        if process.returncode is not None:
            return
        # The child leads its own process group: reach its children too.
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signum)

    def _wait_exited(self, names: Sequence[str], timeout: float) -> bool:
        with self._changed:
            return self._changed.wait_for(lambda: all(n in self._exits for n in names), timeout)

    def _install_signal_relay(self) -> None:
        """Make SIGINT and SIGTERM reach the main thread, so ``with`` blocks stop the stack.

        SIGTERM, when it has its default action (which would orphan the children), becomes
        ``SystemExit(143)``; SIGINT, when it has Python's default handler, stays
        ``KeyboardInterrupt``. Either way the exception unwinds through ``with Launcher``,
        whose ``__exit__`` stops the children. Handlers the application installed itself are
        left alone.
        """
        if threading.current_thread() is not threading.main_thread():
            return
        signals: list[signal.Signals] = []
        if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
            signals.append(signal.SIGTERM)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            signals.append(signal.SIGINT)
        if signals:
            self._signal_relay = MainThreadRelay(tuple(signals))

    def _restore_signal_handlers(self) -> None:
        on_main = threading.current_thread() is threading.main_thread()
        if self._signal_relay is not None and on_main:
            self._signal_relay.close()
            self._signal_relay = None


COMPOSED_HOSTED: Final = frozenset({"sensor_io", "safety", "controller"})
"""The services the composed deployment runs inside the sim's process."""


def _hosted_services(
    names: Sequence[str], composed: bool, secure_dir: Path | None
) -> frozenset[str]:
    """The services not started as processes of their own: in the composed deployment, the
    three the sim's process hosts.

    Raises:
        ParameterError: If composed and the stack is not the sim with those three, or under
            the secure profile (its ACL gives each service its own identity; one process
            speaks for four).
    """
    if not composed:
        return frozenset()
    wanted = COMPOSED_HOSTED | {Service.SIM.value}
    if set(names) != wanted:
        raise ParameterError(
            f"composed: the stack must be exactly {sorted(wanted)} (got {sorted(names)}); "
            "ur_bridge composed is not built yet, run it as processes"
        )
    if secure_dir is not None:
        raise ParameterError(
            "composed: the secure profile gives each service its own certificate and ACL, and "
            "one composed process would speak for four; run the process deployment"
        )
    return COMPOSED_HOSTED


def _close_session(session: Any) -> None:
    """Close a Zenoh session (the stubs leave ``Session.close`` unannotated)."""
    session.close()


__all__ = [
    "ROUTER",
    "LaunchError",
    "Launcher",
    "ProcessExit",
    "RouterKind",
    "ServiceSpec",
]

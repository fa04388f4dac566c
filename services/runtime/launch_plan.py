"""What a stack starts and with what: each process's settings file and command line, the
router's command, the secure profile's files, the composed deployment's hosting. No processes
here: :class:`~.launcher.Launcher` starts, watches and stops what :class:`LaunchPlan` says.
"""

from __future__ import annotations

import json
import shutil
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Final, Literal

from comanip.errors import ParameterError
from comanip.keys import Keys

from .faults import fault_file_for
from .launch_types import ROBOT_SIDE, ROUTER, LaunchError, RouterKind, ServiceSpec
from .mappings import deep_merge
from .settings import ClockMode

COMPOSED_HOSTED: Final = frozenset({"sensor_io", "safety", "controller"})
"""The services the composed deployment runs inside the robot side's process."""

COMPOSED_TIMING: Final = "composed_timing.json"
"""The composed loop's own timing, written at exit in the stack's workdir
(:mod:`comanip.services.composed.timing`)."""


class LaunchPlan:
    """The processes of one stack and their settings.

    Args:
        specs: The services, started in this order.
        workdir: Directory for the settings files and logs; created if missing.
        mode: Clock of every service (``realtime`` or ``lockstep``).
        keys: The keys of the robot every service works for.
        robot_rate_hz: Robot control rate handed to every service, [Hz]; None: not set.
        scenario_path: Scenario file handed to every service; None: not set.
        settings: Per-service settings by name, merged over each spec's own settings.
        router: Which router to start (see :data:`RouterKind`).
        listen: The router's endpoint; every service connects to it.
        zenoh_mode: Zenoh mode of the services: ``client`` (all traffic through the router)
            or ``peer`` (the router is only the entry point; the services then link to each
            other directly, which saves about 80 µs a hop on one machine).
        secure_dir: The secure lab profile (docs/security.md): a folder made by
            ``comanip certs``; the router loads its ``zenoh/router.json5`` (mutual TLS, ACL),
            each service its ``zenoh/<service>.json5``, the launcher's own session
            ``zenoh/operator.json5``. ``listen`` must then be a ``tls/`` endpoint the router's
            certificate names, and ``zenoh_mode`` ``client``. None: plain TCP.
        composed: The composed deployment (docs/deployment.md): sensor_io, safety and the
            controller run inside the robot side's process (the sim or ur_bridge; ``python -m
            comanip.services.composed``), one loop, every key still published; each keeps its
            own settings file. The process is the robot side's in the launcher's ``pids`` and
            ``exits``; the loop's own timing goes to ``<workdir>/composed_timing.json`` at
            exit.

    Raises:
        ParameterError: For a repeated service, settings for a service not launched,
            ``secure_dir`` without its router config or with ``zenoh_mode="peer"``, or a
            composed stack that is not the sim and the three it hosts, or is secure.
    """

    def __init__(
        self,
        specs: Sequence[ServiceSpec],
        *,
        workdir: Path,
        keys: Keys,
        mode: ClockMode,
        robot_rate_hz: float | None,
        scenario_path: Path | None,
        settings: Mapping[str, Mapping[str, Any]],
        router: RouterKind,
        listen: str,
        zenoh_mode: Literal["client", "peer"],
        secure_dir: Path | None,
        composed: bool,
    ) -> None:
        self.specs = list(specs)
        names = [spec.name for spec in self.specs]
        if len(set(names)) != len(names):
            raise ParameterError(f"services: each may be launched once, got {names}")
        unknown = set(settings) - set(names)
        if unknown:
            raise ParameterError(f"settings: for services not launched: {sorted(unknown)}")
        self.workdir = Path(workdir)
        self.keys = keys
        self._mode = mode
        self._robot_rate_hz = robot_rate_hz
        self._scenario_path = scenario_path
        self._settings = {name: dict(values) for name, values in settings.items()}
        self._router_kind = router
        self.listen = listen
        self._zenoh_mode = zenoh_mode
        self.secure_dir = None if secure_dir is None else Path(secure_dir).resolve()
        if self.secure_dir is not None:
            if zenoh_mode != "client":
                raise ParameterError(
                    "secure_dir: the ACL runs in the router; use zenoh_mode client"
                )
            if not self.zenoh_file(ROUTER).is_file():
                raise ParameterError(f"secure_dir: no {self.zenoh_file(ROUTER)} (comanip certs)")
        self.hosted = _hosted_services(names, composed, secure_dir)

    @property
    def services(self) -> list[str]:
        """The names of the services, in start order."""
        return [spec.name for spec in self.specs]

    def spec(self, name: str) -> ServiceSpec | None:
        return next((s for s in self.specs if s.name == name), None)

    def settings_path(self, service: str) -> Path:
        """Where the settings file of ``service`` is written."""
        return self.workdir / f"{service}.json"

    def service_settings(self, spec: ServiceSpec) -> dict[str, Any]:
        """The settings file of ``spec``: the common fields under its own settings."""
        common: dict[str, Any] = {
            "robot": self.keys.robot,
            "mode": self._mode,
            "zenoh": {"mode": self._zenoh_mode, "connect": [self.listen]},
        }
        if self.secure_dir is not None:
            common["zenoh"]["config_file"] = str(self.zenoh_file(spec.name))
        if self._robot_rate_hz is not None:
            common["robot_rate_hz"] = self._robot_rate_hz
        if self._scenario_path is not None:
            common["scenario"] = str(Path(self._scenario_path).resolve())
        # Latched faults survive a restart of the service in this workdir (runtime.faults).
        common["fault_file"] = str(fault_file_for(self.workdir.resolve(), spec.name))
        merged = deep_merge(common, dict(spec.settings))
        return deep_merge(merged, self._settings.get(spec.name, {}))

    def write_settings(self, spec: ServiceSpec) -> None:
        path = self.settings_path(spec.name)
        path.write_text(json.dumps(self.service_settings(spec), indent=2) + "\n")

    def argv(self, spec: ServiceSpec) -> list[str]:
        """The command line of ``spec``'s process; in the composed deployment the sim's hosts
        the others (their settings files are written before, in start order)."""
        if not self.hosted or spec.name not in ROBOT_SIDE:
            return spec.argv(self.settings_path(spec.name))
        argv = [sys.executable, "-m", "comanip.services.composed", "--robot", spec.name]
        for name in sorted(self.hosted):
            argv += [f"--{name.replace('_', '-')}", str(self.settings_path(name).resolve())]
        argv += ["--timing", str((self.workdir / COMPOSED_TIMING).resolve())]
        return [*argv, "--config", str(self.settings_path(spec.name))]

    def process_command(self, name: str) -> tuple[list[str], Mapping[str, str]]:
        """The command line and extra environment of the process ``name`` (a service or the
        router), to start it again.

        Raises:
            ParameterError: If ``name`` is not a process of this stack (a service the composed
                process hosts is not one).
        """
        if name in self.hosted:
            robot_side = next(n for n in self.services if n in ROBOT_SIDE)
            raise ParameterError(
                f"{name} runs inside the {robot_side}'s process (composed deployment): "
                f"restart {robot_side}"
            )
        spec = self.spec(name)
        if spec is not None:
            return self.argv(spec), spec.env
        command = self.router_command() if name == ROUTER else None
        if command is None:
            raise ParameterError(f"{name!r} is not a process of this stack {self.services}")
        return command, {}

    def router_command(self) -> list[str] | None:
        """The router's command line; None: use a router already listening."""
        kind = self._router_kind
        zenohd = shutil.which("zenohd")
        if kind == "none":
            return None
        if kind == "zenohd" or (kind == "auto" and zenohd is not None):
            if zenohd is None:
                raise LaunchError("router='zenohd' but zenohd is not on PATH", {})
            zenohd_argv = [zenohd, "--listen", self.listen, "--no-multicast-scouting"]
            if self.secure_dir is not None:
                zenohd_argv += ["-c", str(self.zenoh_file(ROUTER))]
            return zenohd_argv
        router = [sys.executable, "-m", "comanip.services.runtime.router", "--listen", self.listen]
        if self.secure_dir is not None:
            router += ["--config", str(self.zenoh_file(ROUTER))]
        return router

    def zenoh_file(self, name: str) -> Path:
        """The secure profile's Zenoh config of ``name`` (router, a service, operator)."""
        if self.secure_dir is None:
            raise ParameterError("not a secure stack: the launcher has no secure_dir")
        return self.secure_dir / "zenoh" / f"{name}.json5"


def _hosted_services(
    names: Sequence[str], composed: bool, secure_dir: Path | None
) -> frozenset[str]:
    """The services not started as processes of their own: in the composed deployment, the
    three the sim's process hosts (see :class:`LaunchPlan`'s errors)."""
    if not composed:
        return frozenset()
    robot_side = set(names) & ROBOT_SIDE
    if len(robot_side) != 1 or set(names) != COMPOSED_HOSTED | robot_side:
        raise ParameterError(
            f"composed: the stack must be sim or ur_bridge with {sorted(COMPOSED_HOSTED)} "
            f"(got {sorted(names)})"
        )
    if secure_dir is not None:
        raise ParameterError(
            "composed: the secure profile gives each service its own certificate and ACL, and "
            "one composed process would speak for four; run the process deployment"
        )
    return COMPOSED_HOSTED

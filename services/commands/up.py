"""``comanip up``: start the router and the services, stop them all on Ctrl-C.

``comanip up --real`` starts ``ur_bridge`` (the real UR5 over ur_rtde) where the list has
``sim``; the services above the robot (sensor_io, safety, controller) start exactly as they do
with the sim. ``compose.yaml`` starts the same stack in containers (tests/test_deployment.py).
``comanip up --secure CERT_DIR`` runs it over mutual TLS with the router's ACL
(docs/security.md).

It never publishes uncompensated wrenches as if they were contact: with ``--params FILE`` the
stack arms at once; without, sensor_io waits for a parameter file, and in the sim ``comanip up``
first calibrates in the running sim itself (``_arming.py``; docs/running.md, "Arming").

A service that dies does not stop the stack: the robot side brings the arm to rest and holds
its latch, the rest keeps running, ``comanip status`` names the dead one and how it ended, and
``comanip restart SERVICE`` starts it again (motion still waits for ``comanip reset``;
docs/faults.md). Ctrl-C stops the robot side first, so the arm is at rest before its
controller goes, then the other services, then the router.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

if TYPE_CHECKING:
    from ..runtime import Launcher, ProcessExit
    from ._arming import ParamsPlan

HELP: Final = "start the router and the services; Ctrl-C stops the arm, then them all"

EXIT_USAGE: Final = 2
"""Exit code for invalid options or settings files."""

EXIT_INTERRUPTED: Final = 130
"""Exit code when Ctrl-C or SIGTERM arrived before every service was up (128 + SIGINT)."""

CALIBRATION_JOIN_S: Final = 10.0
"""Longest wait for a stopped calibration to close its session after the stack stopped [s]."""

DEFAULT_SERVICES: Final = ("sim", "sensor_io", "safety", "controller")
"""The services of a simulated stack, in start order."""

SECURE_ENDPOINT: Final = "tls/localhost:7447"
"""The router's endpoint with ``--secure``: loopback, a name in the router's certificate."""

SIM_SERVICE: Final = "sim"
REAL_ROBOT_SERVICE: Final = "ur_bridge"
"""``--real`` replaces :data:`SIM_SERVICE` by this one in the service list."""

SIM_WAITS_FOR: Final = ("sensor_io", "safety", "controller")
"""The services the sim waits for before its first tick, of those this command starts."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``comanip up``."""
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="the sim steps only when the command answering its state arrives (default: "
        "realtime, paced by the wall clock)",
    )
    parser.add_argument(
        "--robot-rate", type=float, default=None, metavar="HZ", help="robot control rate [Hz]"
    )
    parser.add_argument("--scenario", type=Path, default=None, metavar="FILE", help="scenario")
    parser.add_argument(
        "--router",
        choices=("auto", "zenohd", "python", "none"),
        default="auto",
        help="router to start: zenohd if on PATH else Python (auto), or none (use a running one)",
    )
    parser.add_argument(
        "--listen",
        default=None,
        metavar="ENDPOINT",
        help="the router's endpoint, the services connect to it (default tcp/127.0.0.1:7447)",
    )
    parser.add_argument(
        "--zenoh-mode",
        choices=("client", "peer"),
        default="client",
        help="services as clients of the router (default) or as peers linked directly",
    )
    parser.add_argument(
        "--services",
        default=",".join(DEFAULT_SERVICES),
        help=f"comma-separated services to start (default {','.join(DEFAULT_SERVICES)})",
    )
    parser.add_argument("--robot", default="ur5", help="robot name in the keys (default ur5)")
    parser.add_argument(
        "--real",
        action="store_true",
        help="drive the real arm: start ur_bridge instead of sim, everything else unchanged "
        "(robot address: --settings ur_bridge=config/ur_bridge.toml or COMANIP_UR_BRIDGE_HOST; "
        "see docs/real-robot.md); not with --lockstep or --scenario",
    )
    parser.add_argument(
        "--composed",
        action="store_true",
        help="the composed deployment: sensor_io, safety and the controller inside the robot "
        "side's process (the sim, or ur_bridge with --real), one loop at real-time priority "
        "where allowed, every key still published (docs/deployment.md)",
    )
    parser.add_argument(
        "--params",
        type=Path,
        default=None,
        metavar="FILE",
        help="the sensors' parameter file (what `comanip calibrate` writes): sensor_io loads "
        "it and the stack arms at once; checked before anything starts. Without it the stack "
        "starts not armed (docs/running.md, Arming)",
    )
    parser.add_argument(
        "--calibrate",
        choices=("auto", "manual"),
        default=None,
        help="without --params: auto (the sim's default) calibrates in the running sim, then "
        "arms; manual (always with --real) waits for `comanip calibrate --connect ... --out "
        "<workdir>/params.json` and `comanip reset`",
    )
    parser.add_argument(
        "--settings",
        action="append",
        default=[],
        metavar="SERVICE=FILE",
        help="a service's own settings (TOML or JSON), repeatable",
    )
    parser.add_argument(
        "--workdir",
        type=Path,
        default=None,
        help="where settings files (and logs with --logs files) go (default: a temp dir)",
    )
    parser.add_argument(
        "--secure",
        type=Path,
        default=None,
        metavar="CERT_DIR",
        help="secure lab profile: mutual TLS + ACL with the certificates and configs made by "
        "`comanip certs CERT_DIR` (default endpoint tls/localhost:7447; client mode only; "
        "docs/security.md)",
    )
    parser.add_argument(
        "--logs",
        choices=("inherit", "files"),
        default="inherit",
        help="services' output to this terminal (default) or to <workdir>/<service>.log",
    )


def _read_settings(specs: list[str]) -> dict[str, dict[str, Any]]:
    settings: dict[str, dict[str, Any]] = {}
    for spec in specs:
        service, sep, file = spec.partition("=")
        if not sep or not service or not file:
            raise ValueError(f"--settings {spec!r}: expected SERVICE=FILE")
        path = Path(file)
        text = path.read_text()
        data = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
        settings[service] = data
    return settings


def selected_services(args: argparse.Namespace) -> list[str]:
    """The services to start, in order: ``--services``, with ``sim`` -> ``ur_bridge`` if --real."""
    services = [name.strip() for name in args.services.split(",") if name.strip()]
    if args.real:
        services = [REAL_ROBOT_SERVICE if name == SIM_SERVICE else name for name in services]
    return services


def build_launcher(args: argparse.Namespace, workdir: Path) -> Launcher:
    """The :class:`Launcher` that ``comanip up`` runs for ``args`` (not started yet).

    Raises:
        ValueError: For options that do not go together (``--real`` with ``--lockstep`` or
            ``--scenario``: the real arm keeps its own time and has no scenario), or a
            parameter file that is given but is not one (see :func:`build_stack`).
        ParameterError: For an unknown or repeated service, or a settings file's problem.
        OSError: If a ``--settings`` file cannot be read.
    """
    return build_stack(args, workdir)[0]


def build_stack(args: argparse.Namespace, workdir: Path) -> tuple[Launcher, ParamsPlan]:
    """The launcher and where sensor_io's parameters come from (``_arming.plan_params``)."""
    from ..runtime import DEFAULT_ROUTER_ENDPOINT, Launcher
    from ._arming import plan_params

    if args.real and args.lockstep:
        raise ValueError("--real: the arm runs in realtime; --lockstep is for the sim only")
    composed: bool = getattr(args, "composed", False)
    if args.real and args.scenario is not None:
        raise ValueError("--real: --scenario describes a simulated run, not the real arm")
    # getattr: a Namespace built by hand (another command, a test) may not have --secure.
    secure: Path | None = getattr(args, "secure", None)
    default_listen = DEFAULT_ROUTER_ENDPOINT if secure is None else SECURE_ENDPOINT
    services = selected_services(args)
    settings = _read_settings(args.settings)
    plan = plan_params(args, services, settings, workdir)
    if plan.path is not None:
        settings.setdefault("sensor_io", {})["params_file"] = str(plan.path)
    if SIM_SERVICE in services and "wait_for" not in settings.get(SIM_SERVICE, {}):
        # Only for what this stack starts: a sim waiting for a service nobody starts exits.
        waits = [name for name in SIM_WAITS_FOR if name in services]
        settings.setdefault(SIM_SERVICE, {})["wait_for"] = waits
    launcher = Launcher(
        services,
        workdir=workdir,
        mode="lockstep" if args.lockstep else "realtime",
        robot=args.robot,
        robot_rate_hz=args.robot_rate,
        scenario_path=args.scenario,
        settings=settings,
        router=args.router,
        listen=args.listen or default_listen,
        zenoh_mode=args.zenoh_mode,
        logs=args.logs,
        secure_dir=secure,
        keep_going=True,
        composed=composed,
    )
    return launcher, plan


def run(args: argparse.Namespace) -> int:
    """Start the stack, wait for Ctrl-C/SIGTERM or a failure, stop everything, report."""
    from comanip.errors import ParameterError

    from ..runtime import LaunchError, configure_logging, stop_on_signal

    configure_logging("info")
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="comanip-up-"))
    try:
        launcher, plan = build_stack(args, workdir)
    except (ParameterError, OSError, ValueError) as exc:
        print(f"comanip up: {exc}", file=sys.stderr)
        return EXIT_USAGE
    stop = threading.Event()
    # From here on, Ctrl-C and SIGTERM only set `stop`; a thread turns that into a request to
    # the launcher, which also interrupts a start in progress. Nothing can escape past the
    # launcher's stop() (an unclosed Zenoh session would keep this process alive).
    with stop_on_signal(stop):
        threading.Thread(
            target=_forward_stop, args=(stop, launcher), name="up-stop", daemon=True
        ).start()
        try:
            launcher.start()
        except LaunchError as exc:
            print(f"comanip up: {exc}", file=sys.stderr)
            _report(launcher.exits.values())
            return EXIT_INTERRUPTED if stop.is_set() else 1
        services = launcher.services
        up = ", ".join(services) + " alive" if services else "router up, no services"
        print(f"comanip up: {up} (settings in {workdir}); Ctrl-C stops", file=sys.stderr)
        calibration = _arm(args, launcher, plan)
        launcher.done.wait()
        if calibration is not None:
            calibration.stop.set()  # before the stack goes: the calibration lets go of the arm
        exits = launcher.stop()
        if calibration is not None:
            calibration.thread.join(CALIBRATION_JOIN_S)
    _report(exits.values())
    failure = launcher.failure
    if failure is not None:
        # Not the reason it stopped (a person did): it died earlier and was not restarted.
        print(f"comanip up: while running, {failure.describe()}", file=sys.stderr)
        return 1
    return 0 if all(e.clean for e in exits.values()) else 1


@dataclass
class _Calibration:
    thread: threading.Thread
    stop: threading.Event


def _arm(args: argparse.Namespace, launcher: Launcher, plan: ParamsPlan) -> _Calibration | None:
    """Say how the stack arms; in ``auto``, start the calibration that arms it."""
    from ._arming import calibrate_then_arm, manual_steps

    path = plan.path
    if path is None:
        return None
    if plan.given:
        print(f"comanip up: sensor_io loads {path}; the stack arms", file=sys.stderr)
        return None
    endpoint = launcher.endpoint
    if plan.calibrate == "manual":
        print(
            f"comanip up: not armed: sensor_io waits for {path}. Calibrate, then arm:\n"
            + manual_steps(endpoint, path),
            file=sys.stderr,
        )
        return None
    stop = threading.Event()
    thread = threading.Thread(
        target=calibrate_then_arm,
        args=(endpoint, args.robot, launcher.services, args.scenario, path, stop),
        name="up-calibrate",
        daemon=True,
    )
    thread.start()
    return _Calibration(thread, stop)


def _forward_stop(stop: threading.Event, launcher: Launcher) -> None:
    stop.wait()
    launcher.request_stop()


def _report(exits: Iterable[ProcessExit]) -> None:
    for record in exits:
        print(f"  {record.describe()}", file=sys.stderr)

"""Where ``comanip up`` gets the sensors' parameters from, and the calibration it runs itself.

``comanip up`` never publishes uncompensated wrenches as if they were contact: sensor_io
publishes none until it has identified parameters, and the controller commands nothing until
its inputs flow (docs/running.md, "Arming"). What the stack does without them:

* ``--params FILE``, or a ``params_file`` in sensor_io's settings that exists: sensor_io loads
  it at start and the stack arms at once. The file is checked here first: missing, unreadable
  or not parameters of both sensors is an error before anything starts.
* otherwise sensor_io waits for a file (``<workdir>/params.json``, or the ``params_file`` of its
  settings): ``comanip calibrate --connect ENDPOINT --out FILE`` writes it while the stack is
  up, ``comanip reset`` loads it and arms the stack (``manual``). In the sim, by default,
  ``comanip up`` does that itself (``auto``): it calibrates in the running sim with the poses
  ``comanip calibrate --sim`` uses, prints the identified figures, writes the file and resets.
  With ``--real`` it never does: a person starts the arm's first motion.
"""

from __future__ import annotations

import argparse
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal

PENDING_NAME: Final = "params.json"
"""The file in the workdir that the stack waits for when no parameters are given."""

CALIBRATION_POSES: Final = 8
CALIBRATION_TILT_DEG: Final = 45.0
"""The cone of ``comanip calibrate``'s defaults: the same poses as ``comanip calibrate --sim``."""

CALIBRATION_TIMEOUT_S: Final = 600.0
"""Longest automatic calibration [s] (``comanip calibrate --timeout``'s default)."""

ARMING_WAIT_S: Final = 10.0
"""How long ``comanip up`` waits for the controller to arm after its own reset [s]."""

STATUS_WAIT_S: Final = 2.0
"""How long to wait for every service's status before calibrating [s] (they come at 2 Hz)."""

COMMANDS_STOPPED_WAIT_S: Final = 2.0
"""Longest wait for the sim to latch command_lost after the calibration's last command [s]."""

Calibrate = Literal["auto", "manual"]


@dataclass(frozen=True)
class ParamsPlan:
    """What sensor_io is given and what happens before the stack arms.

    Attributes:
        path: sensor_io's ``params_file`` (absolute), or None when sensor_io is not started.
        given: The file exists (checked) and is loaded at start: the stack arms at once.
        calibrate: Without ``given``: ``auto`` (``comanip up`` calibrates in the sim) or
            ``manual`` (it waits for ``comanip calibrate --connect`` and ``comanip reset``).
    """

    path: Path | None
    given: bool
    calibrate: Calibrate | None


def check_params_file(path: Path) -> None:
    """Raise ValueError, saying what is wrong, unless ``path`` holds both sensors' parameters.

    Both: the file ``comanip calibrate`` writes has both, and a sensor left out would have its
    readings published uncompensated.
    """
    from comanip.keys import Sensor

    from ..sensor_io.params import load_params_file, read_params_file

    if not path.is_file():
        raise ValueError(f"{path}: no such parameter file (`comanip calibrate --out` writes it)")
    try:
        load_params_file(path)
        missing = sorted({s.value for s in Sensor} - set(read_params_file(path)))
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"{path}: not a parameter file ({exc})") from None
    if missing:
        raise ValueError(
            f"{path}: no parameters for the {' and '.join(missing)} sensor (its readings would "
            f"be published uncompensated); `comanip calibrate` writes both"
        )


def plan_params(
    args: argparse.Namespace,
    services: list[str],
    settings: dict[str, dict[str, Any]],
    workdir: Path,
) -> ParamsPlan:
    """Decide where sensor_io's parameters come from (see the module docstring).

    Raises:
        ValueError: A given file is not a parameter file; options that do not go together.
    """
    params: Path | None = getattr(args, "params", None)
    calibrate: Calibrate | None = getattr(args, "calibrate", None)
    if "sensor_io" not in services:
        if params is not None or calibrate is not None:
            raise ValueError("--params, --calibrate: sensor_io is not among --services")
        return ParamsPlan(None, False, None)
    own = settings.get("sensor_io", {}).get("params_file")
    if params is not None:
        path = params.resolve()
        if own is not None and Path(own).resolve() != path:
            raise ValueError(f"--params {params}: sensor_io's settings name another ({own})")
        if calibrate is not None:
            raise ValueError("--calibrate: the parameters are given (--params)")
        check_params_file(path)
        return ParamsPlan(path, True, None)
    if own is not None and Path(own).resolve().exists():
        path = Path(own).resolve()
        check_params_file(path)
        if calibrate is not None:
            raise ValueError(f"--calibrate: sensor_io's settings give {path}")
        return ParamsPlan(path, True, None)
    if args.lockstep:
        raise ValueError(
            "--lockstep: the sim steps only on commands and cannot wait unarmed; give --params "
            "FILE (`comanip calibrate --sim --out FILE` writes one)"
        )
    if own is not None:  # the lab's settings say where the file will be: wait for it there
        if calibrate == "auto":
            raise ValueError(f"--calibrate auto writes into the workdir; sensor_io waits for {own}")
        return ParamsPlan(Path(own).resolve(), False, "manual")
    pending = (workdir / PENDING_NAME).resolve()
    if pending.exists():
        raise ValueError(
            f"{pending} exists from an earlier run: pass --params {pending} to use it, or "
            "remove it to calibrate again"
        )
    automatic = "sim" in services and not args.real and getattr(args, "secure", None) is None
    if calibrate == "auto" and not automatic:
        raise ValueError(
            "--calibrate auto: only in a sim that comanip up starts, without --secure; the real "
            "arm's first motion is a person's (`comanip calibrate --connect`)"
        )
    return ParamsPlan(pending, False, calibrate or ("auto" if automatic else "manual"))


def manual_steps(endpoint: str, path: Path) -> str:
    """The commands that calibrate a stack waiting for ``path``, and arm it."""
    return (
        f"  comanip calibrate --connect {endpoint} --out {path}\n"
        "  comanip reset\n"
        "(the tool in free air, nothing within its reach; comanip status says who waits for what)"
    )


def calibrate_then_arm(
    endpoint: str,
    robot: str,
    services: list[str],
    scenario_path: Path | None,
    out: Path,
    stop: threading.Event,
) -> bool:
    """Calibrate in the running sim, write ``out``, reset, wait for the controller to arm.

    Prints the identified figures (and the error against the sim's truth) like ``comanip
    calibrate``. On any refusal or failure it says why and how to calibrate by hand; the stack
    stays up, not armed.

    Returns:
        True if the controller armed.
    """
    import zenoh

    from comanip.errors import ComanipError
    from comanip.keys import Keys, Service
    from comanip.scenario import Scenario
    from comanip.scenario_toml import load_scenario

    from ..experiments.calibration import (
        calibrate,
        cone_plan,
        report_document,
        write_atomically,
    )
    from ..experiments.calibration_config import CalibrationConfig
    from ..runtime import StatusWatch, client_config
    from .calibrate import print_fit, print_truth
    from .reset import describe, reset_and_follow

    keys = Keys(robot)
    conf = client_config(endpoint)

    def say(text: str) -> None:
        print(f"comanip up: {text}", file=sys.stderr, flush=True)

    with zenoh.open(conf) as session, StatusWatch(session, keys) as statuses:
        statuses.wait_for(lambda newest: set(services) <= set(newest), STATUS_WAIT_S)
        latched = {name: s.faults for name, s in statuses.newest().items() if s.faults}
        if latched:
            say(
                f"faults latched from before {latched}: not calibrating. Look "
                f"(comanip status), reset (comanip reset), then calibrate and arm:\n"
                f"{manual_steps(endpoint, out)}"
            )
            return False
        scenario = load_scenario(scenario_path) if scenario_path else Scenario()
        config = CalibrationConfig()
        plan, labels = cone_plan(CALIBRATION_POSES, CALIBRATION_TILT_DEG)
        say(
            f"not armed: calibrating first, in the running sim ({CALIBRATION_POSES} poses on a "
            f"{CALIBRATION_TILT_DEG:g}° cone and back; the arm moves)"
        )
        try:
            calibration = calibrate(
                scenario,
                plan,
                config,
                connect=endpoint,
                keys=keys,
                workdir=out.parent,
                timeout_s=CALIBRATION_TIMEOUT_S,
                labels=labels,
                stop=stop,
            )
        except ComanipError as exc:  # refused plan or fit, no state, stopped, armed meanwhile
            if not stop.is_set():
                latched = {name: s.faults for name, s in statuses.newest().items() if s.faults}
                why = f"\n  faults latched meanwhile: {latched}" if latched else ""
                say(
                    f"calibration failed, not armed:\n  {exc}{why}\nCalibrate and arm by hand "
                    f"(comanip reset first if a fault is latched):\n" + manual_steps(endpoint, out)
                )
            return False
        for fit in calibration.fits.values():
            print_fit(fit)
        print_truth(calibration, scenario)
        document = {name: fit.params.to_dict() for name, fit in calibration.fits.items()}
        report = out.with_name(out.stem + ".report.json")
        try:
            write_atomically(out, document, force=False)
            write_atomically(report, report_document(calibration, config), True)
        except OSError as exc:  # FileExistsError: someone wrote it meanwhile; not replaced
            say(f"cannot write {out} ({exc}): not armed")
            return False
        # The robot side latches command_lost once the calibration's commands have stopped
        # (0.1 s): a reset sent before that latch would leave it standing, blocking the stack
        # just armed. Wait for it (or, should it never come, long enough for the sim to count
        # those commands as stopped and forget them at the reset).
        statuses.wait_for(
            lambda newest: "sim" in newest and "command_lost" in newest["sim"].faults,
            COMMANDS_STOPPED_WAIT_S,
        )
        say(f"wrote {out} (report {report}); resetting to arm")
        answers = reset_and_follow(session, keys, statuses, ARMING_WAIT_S)
        for name, answer in sorted(answers.items()):
            say(f"  {name:<10} {describe(answer)}")
        controller = answers.get(Service.CONTROLLER.value)
        armed = controller is not None and controller.armed is True
        if armed:
            say(f"armed (parameters {out})")
        else:
            say(f"the controller did not arm within {ARMING_WAIT_S:g} s: comanip status says why")
        return armed

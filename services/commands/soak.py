"""``comanip soak``: the full stack in realtime for N minutes; missed deadlines, worst input age.

Not part of the test suite (it runs for minutes): the sim, sensor_io, safety and controller as
OS processes at ``--rate`` (500 Hz by default, an e-Series), the operator sliding the tool on
experiment 4's plane the whole time. A session of this command records every robot state and
joint-velocity command (receive clock) and every service's FaultStatus, and reports:

* ``ticks`` (states received) and ``deadline_misses``: states whose command arrived later than
  one robot period after the state (or never);
* ``state_to_command_ms`` {p50, p99, max};
* ``worst_input_age_ms`` per service and input (from the services' own FaultStatus reports);
* every fault latched during the run (a soak must end with none).

Writes ``DIR/soak.json``. Exit code 0 if no fault latched, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Final

HELP: Final = "run the stack in realtime for minutes; report missed deadlines and input ages"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``comanip soak``."""
    parser.add_argument("--minutes", type=float, default=10.0, help="how long to run [min]")
    parser.add_argument("--rate", type=float, default=500.0, help="robot rate [Hz]")
    parser.add_argument("--out", type=Path, default=Path("runs/soak"), help="report folder")


def run(args: argparse.Namespace) -> int:
    """Start the stack, record, report."""
    import numpy as np
    import zenoh

    from comanip.codec import DecodeError, decode
    from comanip.keys import Keys, Service
    from comanip.messages import FaultStatus, JointVelocityCommand, RobotState
    from comanip.scenario_toml import save_scenario

    from ..experiments.calibration import calibrate_in_world
    from ..experiments.runner import service_settings
    from ..experiments.stacks import free_endpoint
    from ..lab.scenario_io import default_scenario
    from ..progress import Progress, StagedProgress
    from ..runtime import Launcher, client_config, configure_logging

    configure_logging("warning")
    seconds = 60.0 * args.minutes
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    workdir = Path(tempfile.mkdtemp(prefix="comanip-soak-"))
    # The scenario's own duration does not end a realtime sim (it runs until stopped).
    scenario = default_scenario("multi").model_copy(update={"robot_rate_hz": args.rate})
    scenario_file = save_scenario(scenario, workdir / "scenario.toml")
    params = workdir / "params.json"
    with StagedProgress("comanip soak") as calibrating:  # as a lab would
        calibration = calibrate_in_world(scenario, workdir / "calibration", progress=calibrating)
    params.write_text(json.dumps(calibration.document))
    settings = service_settings(scenario, params, calibration.clock_end_s)
    settings["sim"] = {}  # start at once, run until the stack is stopped
    endpoint = free_endpoint()
    keys = Keys("soak")
    lock = threading.Lock()
    states: dict[float, float] = {}
    commands: dict[float, float] = {}
    ages: dict[str, float] = {}
    faults: dict[str, set[str]] = {}

    def on_state(sample: zenoh.Sample) -> None:
        t = time.monotonic()
        with lock:
            states.setdefault(decode(bytes(sample.payload), RobotState).stamp, t)

    def on_command(sample: zenoh.Sample) -> None:
        t = time.monotonic()
        with lock:
            commands.setdefault(decode(bytes(sample.payload), JointVelocityCommand).state_stamp, t)

    def on_fault(sample: zenoh.Sample) -> None:
        try:
            status = decode(bytes(sample.payload), FaultStatus)
        except DecodeError:
            return
        with lock:
            for name, age in status.input_ages.items():
                key = f"{status.service}.{name}"
                ages[key] = max(ages.get(key, 0.0), age)
            if status.faults:
                faults.setdefault(status.service, set()).update(status.faults)

    with Launcher(
        ["sim", "sensor_io", "safety", "controller"],
        workdir=workdir,
        mode="realtime",
        robot=keys.robot,
        robot_rate_hz=args.rate,
        scenario_path=scenario_file,
        settings=settings,
        router="python",
        listen=endpoint,
    ) as stack:
        conf = client_config(endpoint)
        with zenoh.open(conf) as session:
            subs = [
                session.declare_subscriber(keys.robot_state, on_state),
                session.declare_subscriber(keys.joint_velocity_cmd, on_command),
                *(session.declare_subscriber(keys.fault(s), on_fault) for s in Service),
            ]
            print(f"comanip soak: {args.minutes:g} min at {args.rate:g} Hz (workdir {workdir})")
            with Progress("comanip soak", seconds, "s") as bar:
                deadline = time.monotonic() + seconds
                # An event wait: it ends at once if a service dies (stack.done).
                while not stack.done.wait(max(0.0, min(1.0, deadline - time.monotonic()))):
                    left = deadline - time.monotonic()
                    bar.update(seconds - max(left, 0.0), f"{len(states)} ticks")
                    if left <= 0.0:
                        break
            for sub in subs:
                sub.undeclare()  # type: ignore[no-untyped-call]
    period = 1.0 / args.rate
    with lock:
        # The controller commands nothing before it arms (about arm_quiet_s after the first
        # state): deadlines count from the first state it answered.
        armed = min((t for s, t in states.items() if s in commands), default=np.inf)
        ticks = {s: t for s, t in states.items() if t >= armed}
        latencies = np.array([commands[s] - t for s, t in ticks.items() if s in commands])
        missed = sum(1 for s, t in ticks.items() if commands.get(s, np.inf) - t > period)
        report: dict[str, Any] = {
            "minutes": args.minutes,
            "rate_hz": args.rate,
            "ticks": len(ticks),
            "ticks_before_armed": len(states) - len(ticks),
            "deadline_misses": missed,
            "deadline_miss_fraction": missed / max(len(ticks), 1),
            "state_to_command_ms": {
                "p50": float(np.percentile(latencies, 50) * 1e3) if latencies.size else None,
                "p99": float(np.percentile(latencies, 99) * 1e3) if latencies.size else None,
                "max": float(latencies.max() * 1e3) if latencies.size else None,
            },
            "worst_input_age_ms": {k: 1e3 * v for k, v in sorted(ages.items())},
            "faults_latched": {k: sorted(v) for k, v in faults.items()},
        }
    (out / "soak.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
    return 1 if faults else 0

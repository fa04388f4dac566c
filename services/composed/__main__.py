"""The composed deployment's process: the robot side (the sim, or ur_bridge) with sensor_io,
safety and the controller in it.

Run (the launcher does, for ``comanip up --composed`` and ``comanip up --real --composed``)::

    python -m comanip.services.composed [--robot ur_bridge] --config sim.json \\
        --sensor-io sensor_io.json --safety safety.json --controller controller.json

Each file is the settings file that service would get in the process deployment (the
environment overrides each with its own prefix, ``COMANIP_CONTROLLER_…`` and so on); the
process uses the robot side's Zenoh settings for its one session. In realtime the loop thread runs
at ``--priority`` (SCHED_FIFO) with memory locked where the OS allows (:mod:`.realtime`), and
at exit writes its own timing to ``--timing FILE`` (:mod:`.timing`).
"""

from __future__ import annotations

import argparse
import threading
from pathlib import Path

import zenoh

from ..controller.__main__ import ControllerSettings
from ..runtime.entry import freeze_imports
from ..runtime.process import configure_logging, stop_on_signal
from ..runtime.settings import load_settings
from ..runtime.zenoh_config import make_config
from ..safety.__main__ import SafetySettings
from ..sensor_io.__main__ import SensorIOSettings
from ..sim.__main__ import SimSettings
from ..sim.__main__ import serve as serve_sim
from ..ur_bridge.__main__ import UrBridgeSettings
from ..ur_bridge.__main__ import serve as serve_bridge
from ..ur_bridge.rtde import RobotInterface
from .host import ComposedHost
from .realtime import DEFAULT_PRIORITY


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m comanip.services.composed",
        description="comanip's composed deployment: the robot side (the sim or ur_bridge) "
        "with sensor_io, safety and the controller in one process, one loop.",
    )
    parser.add_argument(
        "--robot",
        choices=("sim", "ur_bridge"),
        default="sim",
        help="the robot side: the sim (default) or ur_bridge (the real arm through ur_rtde)",
    )
    parser.add_argument("--config", type=Path, required=True, help="the robot side's settings file")
    parser.add_argument("--sensor-io", type=Path, required=True, help="sensor_io's settings")
    parser.add_argument("--safety", type=Path, required=True, help="safety's settings")
    parser.add_argument("--controller", type=Path, required=True, help="the controller's")
    parser.add_argument(
        "--priority",
        type=int,
        default=DEFAULT_PRIORITY,
        help=f"SCHED_FIFO priority of the loop in realtime, 0 for none (default "
        f"{DEFAULT_PRIORITY})",
    )
    parser.add_argument("--no-mlock", action="store_true", help="do not lock memory")
    parser.add_argument("--timing", type=Path, default=None, help="write the loop's timing here")
    return parser.parse_args(argv)


def run(
    robot_side: SimSettings | UrBridgeSettings,
    sensor_io: SensorIOSettings,
    safety: SafetySettings,
    controller: ControllerSettings,
    stop: threading.Event,
    *,
    priority: int = DEFAULT_PRIORITY,
    lock_memory: bool = True,
    timing_file: Path | None = None,
    robot: RobotInterface | None = None,
) -> None:
    """The composed process's work on these settings until ``stop`` (a test runs it in a
    thread, with ``priority=0`` and ``lock_memory=False``; ``robot``: ur_bridge's arm, e.g. a
    FakeRobot, None to connect as its settings say).

    Raises:
        ValueError: If the services' modes differ.
    """
    modes = {s.mode for s in (robot_side, sensor_io, safety, controller)}
    if len(modes) != 1:
        raise ValueError(f"composed: every service needs the same mode, got {sorted(modes)}")
    with (
        zenoh.open(make_config(robot_side.zenoh)) as session,
        ComposedHost(
            session,
            sensor_io,
            safety,
            controller,
            priority=priority,
            lock_memory=lock_memory,
            timing_file=timing_file,
        ) as host,
    ):
        if isinstance(robot_side, UrBridgeSettings):
            host.start_sources()
            serve_bridge(session, robot_side, stop, robot, host)
        else:
            serve_sim(session, robot_side, stop, host)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    robot_side: SimSettings | UrBridgeSettings = (
        load_settings(UrBridgeSettings, args.config)
        if args.robot == "ur_bridge"
        else load_settings(SimSettings, args.config)
    )
    configure_logging(robot_side.log_level)
    freeze_imports()
    with stop_on_signal(threading.Event()) as stop:
        run(
            robot_side,
            load_settings(SensorIOSettings, args.sensor_io),
            load_settings(SafetySettings, args.safety),
            load_settings(ControllerSettings, args.controller),
            stop,
            priority=args.priority,
            lock_memory=not args.no_mlock,
            timing_file=args.timing,
        )


if __name__ == "__main__":
    main()

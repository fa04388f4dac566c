"""A stand-in service for the runtime tests: the shape every real service's main() has.

Run as ``python tests/fake_service.py --name sim --config FILE [--echo] [--exit-code N]
[--ignore-sigterm] [--silent]``. It joins Zenoh with the settings file, announces itself, and with
``--echo`` republishes each JointVelocityCommand it gets on the robot state key as a RobotState
whose ``stamp`` is the command's. Test-only: nothing in src/ or services/ imports it.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

import zenoh
from comanip.services.runtime import (
    Node,
    ServiceSettings,
    configure_logging,
    load_settings,
    make_config,
    stop_on_signal,
)

from comanip.keys import Keys, Service
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import JointVelocityCommand, RobotState


def main(
    conf: zenoh.Config,
    settings: ServiceSettings,
    service: Service,
    echo: bool,
    stop: threading.Event,
    announce: bool = True,
) -> None:
    keys = Keys(settings.robot)
    with zenoh.open(conf) as session, Node(session, keys, service, settings) as node:
        if echo:
            state = node.publisher(keys.robot_state)

            def on_command(cmd: JointVelocityCommand, t_receive: float) -> None:
                state.put(
                    RobotState(
                        stamp=cmd.stamp,
                        seq=state.seq,
                        q=cmd.qd,
                        qd=cmd.qd,
                        robot_mode=RobotMode.RUNNING,
                        safety_mode=SafetyMode.NORMAL,
                        period=0.008,
                    )
                )

            node.subscribe(keys.joint_velocity_cmd, JointVelocityCommand, on_command)
        if announce:
            node.announce()
        stop.wait()


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--name", required=True)
    parser.add_argument("--config", type=Path, default=None)
    parser.add_argument("--echo", action="store_true")
    parser.add_argument("--exit-code", type=int, default=None, help="exit at once with it")
    parser.add_argument("--ignore-sigterm", action="store_true")
    parser.add_argument("--silent", action="store_true", help="never announce (hung start)")
    args = parser.parse_args()
    if args.exit_code is not None:
        sys.exit(args.exit_code)
    settings = load_settings(ServiceSettings, args.config)
    configure_logging(settings.log_level)
    service = Service(args.name)
    with stop_on_signal(threading.Event()) as stop:
        if args.ignore_sigterm:  # a hung service: only SIGKILL ends it
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
        conf = make_config(settings.zenoh)
        main(conf, settings, service, args.echo, stop, announce=not args.silent)

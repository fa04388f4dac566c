"""The lab's calibrate-then-run flow, end to end: ``comanip up``, ``comanip calibrate --connect``,
``comanip reset``, each as its own process, against the realtime sim and the four services as
real processes over a real Zenoh router.

What the test measures, in order:

1. ``comanip up --calibrate manual`` (no parameters): the stack comes up not armed. sensor_io,
   safety and the controller say so in their status, the controller's reason naming sensor_io's
   (no parameter file yet). For a second of states (125 at 125 Hz) not one joint-velocity
   command is published: the controller publishes nothing, not even zeros.
2. ``comanip calibrate --connect`` drives that running sim through its poses (the controller
   does not fight it) and writes the file sensor_io waits for; the fit recovers the sim's tool.
   Afterwards the command key stays silent: the new file alone arms nothing.
3. ``comanip reset``: sensor_io loads the file, and the controller reports armed.
4. The controller commands motion (``approach_speed``: with no person at the handle, the tool
   moves along its axis), and the arm moves.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import zenoh
from comanip.services.experiments.stacks import free_endpoint
from comanip.services.lab.scenario_io import default_scenario
from comanip.services.runtime import StatusWatch, ZenohSettings, make_config
from comanip.services.sensor_io.params import load_params_file
from comanip.services.sim.sensors import true_tool_params

from comanip.codec import decode
from comanip.keys import Keys, Sensor
from comanip.messages import FaultStatus, JointVelocityCommand, RobotState
from comanip.scenario import true_tool
from comanip.scenario_toml import save_scenario

#: Longest wait for one step (the stack's start, the calibration, the arming) [s]; generous,
#: as the 2-core machine is shared (no timing is asserted).
STEP_TIMEOUT = 120.0

#: Shorter moves and dwells than the defaults (which are for the real arm), but slower and
#: longer than test_calibrate.py's: on this shared machine, with the four services beside the
#: calibration, commands come late, the arm lags the plan, and a dwell's first readings were
#: still moving (a fit refused at 3.1 σ once with 0.3 s of settling).
FAST_CONFIG = """
[motion]
max_joint_speed = 0.5
max_joint_accel = 2.0
min_move_s = 1.0
dwell_s = 0.9
settle_s = 0.5
"""

#: An armed controller moves the tool along its axis out of contact: motion without a person.
CONTROLLER_TOML = """
[control]
approach_speed = 0.01
"""

#: The sim latches command_lost after 0.1 s without a command (its default): on this shared
#: 2-core machine, with the four services and the calibration's driver on it, one such gap
#: stopped a calibration half-way. 0.5 s still latches when the calibration ends.
SIM_TOML = """
command_loss_fault_s = 0.5
"""

QUIET_STATES = 125
"""States watched without a command before calibrating: one second at 125 Hz."""


def comanip(*args: str | Path) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(
        [sys.executable, "-m", "comanip.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=STEP_TIMEOUT,
    )
    print(result.stdout, result.stderr, sep="\n")
    return result


class _Stderr:
    """``comanip up``'s stderr, line by line, drained in a thread (the pipe never fills)."""

    def __init__(self, stream: object) -> None:
        self.lines: list[str] = []
        self.changed = threading.Condition()
        self._thread = threading.Thread(target=self._drain, args=(stream,), daemon=True)
        self._thread.start()

    def _drain(self, stream: object) -> None:
        for line in stream:  # type: ignore[attr-defined]
            print("up:", line, end="")
            with self.changed:
                self.lines.append(line)
                self.changed.notify_all()

    def wait_for(self, pattern: str, timeout: float) -> re.Match[str] | None:
        found: list[re.Match[str]] = []

        def seen() -> bool:
            found[:] = [m for line in self.lines if (m := re.search(pattern, line))]
            return bool(found)

        with self.changed:
            self.changed.wait_for(seen, timeout)
        return found[0] if found else None


class _Watch:
    """States and joint-velocity commands as the test's session receives them."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.changed = threading.Condition()
        self.q: list[np.ndarray] = []
        self.commands: list[JointVelocityCommand] = []
        self.subscribers = [
            session.declare_subscriber(keys.robot_state, self.on_state),
            session.declare_subscriber(keys.joint_velocity_cmd, self.on_command),
        ]

    def on_state(self, sample: zenoh.Sample) -> None:
        q = np.asarray(decode(sample.payload.to_bytes(), RobotState).q)
        with self.changed:
            self.q.append(q)
            self.changed.notify_all()

    def on_command(self, sample: zenoh.Sample) -> None:
        command = decode(sample.payload.to_bytes(), JointVelocityCommand)
        with self.changed:
            self.commands.append(command)
            self.changed.notify_all()

    def counts(self) -> tuple[int, int]:
        with self.changed:
            return len(self.q), len(self.commands)

    def wait_states(self, more: int, timeout: float) -> bool:
        with self.changed:
            target = len(self.q) + more
            return self.changed.wait_for(lambda: len(self.q) >= target, timeout)


def _armed(service: str, value: bool):  # type: ignore[no-untyped-def]
    def predicate(newest: dict[str, FaultStatus]) -> bool:
        return service in newest and newest[service].armed is value

    return predicate


def test_up_unarmed_then_calibrate_connect_then_reset_arms_and_the_controller_moves_the_arm(
    tmp_path: Path,
) -> None:
    scenario = default_scenario("compensation")
    scenario_path = save_scenario(scenario, tmp_path / "scenario.toml")
    (tmp_path / "controller.toml").write_text(CONTROLLER_TOML, encoding="utf-8")
    (tmp_path / "sim.toml").write_text(SIM_TOML, encoding="utf-8")
    (tmp_path / "fast.toml").write_text(FAST_CONFIG, encoding="utf-8")
    endpoint, keys, workdir = free_endpoint(), Keys(), tmp_path / "up"
    up = subprocess.Popen(
        [
            sys.executable, "-m", "comanip.cli", "up", "--calibrate", "manual",
            "--scenario", str(scenario_path), "--listen", endpoint, "--router", "python",
            "--workdir", str(workdir), "--logs", "files",
            "--settings", f"controller={tmp_path / 'controller.toml'}",
            "--settings", f"sim={tmp_path / 'sim.toml'}",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        stderr = _Stderr(up.stderr)
        waiting = stderr.wait_for(r"not armed: sensor_io waits for (\S+)\.", STEP_TIMEOUT)
        assert waiting is not None, "comanip up did not come up not armed"
        params = Path(waiting.group(1))
        assert params == (workdir / "params.json").resolve()
        assert stderr.wait_for(rf"comanip calibrate --connect {endpoint} --out {params}", 1.0)
        assert not params.exists()

        conf = make_config(ZenohSettings(mode="client", connect=(endpoint,)))
        with zenoh.open(conf) as session, StatusWatch(session, keys) as statuses:
            watch = _Watch(session, keys)
            # 1. Up, not armed: each service says why; no command for a second of states.
            for service in ("sensor_io", "safety", "controller"):
                assert statuses.wait_for(_armed(service, False), STEP_TIMEOUT), service
            # The controller names sensor_io as the cause once it has heard sensor_io's own
            # status; just after start it may not have yet (then the reason stops at the inputs).
            expected = (
                "waiting for the first tool wrench, handle wrench, safety command: sensor_io is "
                "not armed"
            )
            said = statuses.wait_for(
                lambda newest: newest["controller"].unarmed_reason == expected, STEP_TIMEOUT
            )
            reason = statuses.newest()["controller"].unarmed_reason
            print(f"controller not armed: {reason}")
            assert said, reason
            assert statuses.newest()["sensor_io"].unarmed_reason == (
                f"no parameter file at {params} yet: comanip calibrate --connect {endpoint} "
                f"--out {params}, then comanip reset"
            )
            assert watch.wait_states(QUIET_STATES, STEP_TIMEOUT)
            commands = watch.counts()[1]
            assert commands == 0, "a controller that is not armed published a command"
            q_before = np.array(watch.q)
            assert float(np.max(np.abs(q_before - q_before[0]))) < 1e-6  # the arm stood still
            status = comanip("status", "--connect", endpoint)
            assert "not armed: waiting for the first tool wrench" in status.stdout

            # 2. Calibrate through the running stack; the controller does not fight it.
            calibrated = comanip(
                "calibrate", "--connect", endpoint, "--scenario", scenario_path,
                "--out", params, "--poses", "4", "--max-tilt", "30", "--config",
                tmp_path / "fast.toml",
            )  # fmt: skip
            assert calibrated.returncode == 0, calibrated.stderr
            assert "sensor_io waits for this file: `comanip reset` loads it" in calibrated.stdout
            driven = watch.counts()[1]
            assert driven > 100  # the calibration's commands
            assert statuses.newest()["controller"].armed is False
            assert watch.wait_states(QUIET_STATES, STEP_TIMEOUT)
            assert watch.counts()[1] == driven, "something commanded the arm after calibrating"
            report = params.with_name("params.report.json")
            mean_stamp = __import__("json").loads(report.read_text())["sensors"]["tool"][
                "mean_stamp_s"
            ]
            world_tool = true_tool(scenario.tool, scenario.rig)  # the rig, not its description
            true = true_tool_params(world_tool, scenario.tool_sensor, mean_stamp)
            tool = load_params_file(params)[Sensor.TOOL]  # sensor_io's own loader
            print(f"tool: G {tool.G:.4f} N (sim {true.G:.4f} N)")
            assert abs(tool.G - true.G) < 0.01 * true.G
            assert float(np.linalg.norm(tool.r - true.r)) < 1e-3

            # 3. The reset loads the file: sensor_io, then the controller, arm.
            reset = comanip("reset", "--connect", endpoint, "--timeout", "10")
            relatched = re.search(r"sim\s+still latched: command_lost", reset.stdout)
            if reset.returncode != 0 and relatched:
                # A race seen in some full-suite runs (2026-12-23): the sim's command_lost stood
                # again just after the reset. Traced on 2026-12-24 to the reset counting itself
                # before it forgot the commands, so the sim's loop could read the new count
                # with the old command (test_runtime_faults.py holds the fixed order). The
                # second reset stays until full-suite runs have shown this branch unused.
                print(f"first reset left the sim latched (known race):\n{reset.stdout}")
                reset = comanip("reset", "--connect", endpoint, "--timeout", "10")
            assert reset.returncode == 0, reset.stdout + reset.stderr  # command_lost cleared
            for service in ("sensor_io", "safety", "controller"):
                assert re.search(rf"{service}\s+clear, armed\n", reset.stdout), service
            assert re.search(r"sim\s+clear\n", reset.stdout)  # its command_lost, cleared
            assert statuses.wait_for(_armed("controller", True), STEP_TIMEOUT)
            t_armed = time.monotonic()

            # 4. The controller commands motion and the arm moves.
            with watch.changed:
                q_armed = watch.q[-1]
                moving = watch.changed.wait_for(
                    lambda: any(np.max(np.abs(c.qd)) > 1e-3 for c in watch.commands[driven:]),
                    STEP_TIMEOUT,
                )
                assert moving, "the armed controller commanded no motion"
                moved = watch.changed.wait_for(
                    lambda: float(np.max(np.abs(watch.q[-1] - q_armed))) > 1e-3, STEP_TIMEOUT
                )
                ours = len(watch.commands) - driven
                travel = float(np.max(np.abs(watch.q[-1] - q_armed)))
            print(
                f"armed: {ours} commands, the joints {travel:.4f} rad from where they were, "
                f"{time.monotonic() - t_armed:.2f} s after arming"
            )
            assert moved, "the arm did not move for the armed controller"
            for subscriber in watch.subscribers:
                subscriber.undeclare()  # type: ignore[no-untyped-call]
        up.send_signal(signal.SIGINT)
        assert up.wait(30.0) == 0
    finally:
        if up.poll() is None:
            up.send_signal(signal.SIGTERM)
            try:
                up.wait(30.0)
            except subprocess.TimeoutExpired:
                up.kill()
                up.wait(10.0)

"""Under ``comanip up``, a peer that dies leaves the robot side up, the arm at rest, the latch on.

``comanip up`` runs as its own process (router, sim, sensor_io, safety, controller; realtime at
125 Hz, experiment 4's scenario: the operator drags the tool on the inclined plane). With the
arm moving, the test SIGKILLs the controller (the issue's case), and checks:

* ``comanip up`` goes on running, and so does the sim: the arm comes to rest within 3 periods
  plus the deceleration (``fault_support.rest_bound``, in the sim's time) and its state is still
  published at rest for ``HOLD_S`` afterwards;
* ``comanip status`` names the controller as not alive and how it ended (SIGKILL), and the
  sim's latched ``peer_lost_controller``; exit code 1;
* ``comanip restart controller`` brings it back alive, and the arm still stays at rest (a
  restart never re-arms motion); a second restart of a running service is refused;
* ``comanip reset`` puts the arm in motion again;
* Ctrl-C (SIGINT to ``comanip up``) stops the sim first: its arm comes to rest in its last
  states, and it exits before the controller, the router last.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from comanip.services.experiments.stacks import free_endpoint
from comanip.services.runtime import AliveWatcher, ZenohSettings, make_config
from comanip.services.runtime.stack_control import query_stack
from fault_support import (
    RATE_HZ,
    REST_QD,
    States,
    at_rest,
    reset_until_moving,
    rest_bound,
    write_stack_files,
)

from comanip import cli
from comanip.keys import Keys

SERVICES = ("sim", "sensor_io", "safety", "controller")
ROBOT = "updeath"
HOLD_S = 1.0  # how long the arm must stay at rest, killed and restarted [s]
STOP_S = 20.0  # longest wait for `comanip up` to stop after Ctrl-C [s]


@pytest.fixture
def up(tmp_path: Path) -> Iterator[tuple[subprocess.Popen[bytes], str, Path]]:
    files = write_stack_files(tmp_path / "files")
    endpoint = free_endpoint()
    workdir = tmp_path / "up"
    argv = [
        sys.executable,
        "-m",
        "comanip.cli",
        "up",
        "--router",
        "python",
        "--listen",
        endpoint,
        "--robot",
        ROBOT,
        "--robot-rate",
        "125",
        "--scenario",
        str(files["scenario"]),
        "--workdir",
        str(workdir),
        "--logs",
        "files",
    ]
    for name in SERVICES:
        argv += ["--settings", f"{name}={files[name]}"]
    log = (tmp_path / "up.log").open("wb")
    process = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT)
    try:
        yield process, endpoint, tmp_path / "up.log"
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(STOP_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        log.close()


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    capsys.readouterr()
    code = cli.main([*argv])
    captured = capsys.readouterr()
    return code, captured.out + captured.err


def test_a_killed_controller_leaves_the_robot_side_up_at_rest_until_restart_and_reset(
    up: tuple[subprocess.Popen[bytes], str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    process, endpoint, log = up
    keys = Keys(ROBOT)
    connect = ("--connect", endpoint, "--robot", ROBOT)
    # The router of `comanip up` takes a few seconds to come up on a loaded machine.
    test_session = ZenohSettings(mode="client", connect=(endpoint,), connect_timeout=60.0)
    with zenoh.open(make_config(test_session)) as session:
        states = States()
        session.declare_subscriber(keys.robot_state, states.on_sample)
        with AliveWatcher(session, keys) as watcher:
            assert watcher.wait_alive(SERVICES, 60.0) == set(SERVICES), log.read_text()
        reset_until_moving(states, lambda: _cli(capsys, "reset", *connect))
        stack = query_stack(session, keys, timeout=2.0)
        assert stack is not None and set(stack.services) == set(SERVICES)

        _, stamp_before, qd_at_fault, _ = states.last()
        t_kill = time.monotonic()
        os.kill(stack.pids["controller"], signal.SIGKILL)
        states.wait(lambda rows: at_rest([r for r in rows if r[0] > t_kill]) is not None)
        first_rest = at_rest(states.since(t_kill))
        assert first_rest is not None
        took, bound = first_rest[1] - stamp_before, rest_bound(qd_at_fault)
        print(f"\ncontroller SIGKILL: at rest {1e3 * took:.0f} ms (sim), bound {1e3 * bound:.0f}")
        assert took <= bound, (took, bound)
        # The robot side stays up and keeps publishing its state, at rest (HOLD_S of sim time:
        # on a loaded machine the sim runs behind the wall clock).
        states.wait(lambda rows: rows[-1][1] > first_rest[1] + HOLD_S)
        after = [r for r in states.since(first_rest[0]) if r[1] <= first_rest[1] + HOLD_S]
        assert process.poll() is None, log.read_text()
        assert len(after) > 0.8 * HOLD_S * RATE_HZ and max(r[2] for r in after) < REST_QD

        code, out = _cli(capsys, "status", *connect)
        print(out)
        assert code == 1
        controller_line = next(i for i, s in enumerate(out.splitlines()) if s.startswith("contr"))
        lines = out.splitlines()
        assert lines[controller_line].split()[1] == "NO"
        assert "killed by SIGKILL" in lines[controller_line + 1], out
        assert "peer_lost_controller" in next(s for s in lines if s.startswith("sim "))

        code, out = _cli(capsys, "restart", "controller", *connect, "--timeout", "60")
        assert code == 0, out
        t_back, stamp_back = time.monotonic(), states.last()[1]
        code, out = _cli(capsys, "restart", "controller", *connect)
        assert code == 1 and "still running" in out, out
        states.wait(lambda rows: rows[-1][1] > stamp_back + HOLD_S)
        assert max(r[2] for r in states.since(t_back)) < REST_QD, "moved before a reset"

        code, out = _cli(capsys, "reset", *connect)
        assert code == 0, out
        reset_until_moving(states, lambda: _cli(capsys, "reset", *connect))

        # Ctrl-C: the arm first, then the services.
        t_stop = time.monotonic()
        process.send_signal(signal.SIGINT)
        assert process.wait(STOP_S) == 0, log.read_text()
        time.sleep(0.2)
    last = states.since(t_stop)
    assert last and last[-1][2] < REST_QD, f"the sim's last state moves: {last[-1]}"
    lines = log.read_text().splitlines()
    report = [s.strip() for s in lines if s.startswith("  ") and " (pid " in s]
    order = [s.split()[0] for s in report[-5:]]
    assert order[0] == "sim" and order[-1] == "router", report

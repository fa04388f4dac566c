"""The ``comanip`` console script: the command table, dispatch, `up` options."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import psutil
import pytest
from runtime_support import endpoint, free_tcp_port

from comanip import cli

COMMANDS = (
    "up", "experiment", "demo", "bench", "status", "reset", "calibrate",
    "certs", "record", "replay", "restart", "soak", "view",
)  # fmt: skip
"""Every command, in the order of ``comanip --help``."""


def test_the_table_lists_every_command_in_order_and_each_has_help_arguments_and_run() -> None:
    commands = cli.discover_commands()
    assert [command.name for command in commands] == list(COMMANDS)
    for command in commands:
        assert command.help and callable(command.add_arguments) and callable(command.run)


def test_a_module_that_is_not_a_command_is_refused_by_name() -> None:
    with pytest.raises(cli.CommandTableError, match="lacks HELP"):
        cli._command("incomplete", SimpleNamespace(HELP="no run()"))


def test_an_unknown_command_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["no-such-command"])
    assert exit_info.value.code == 2
    assert "no-such-command" in capsys.readouterr().err


def test_help_lists_every_known_command() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "comanip.cli", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    for name in COMMANDS:
        assert f"\n    {name}" in result.stdout


def test_importing_the_library_and_the_cli_does_not_import_zenoh() -> None:
    code = (
        "import sys, comanip, comanip.cli; comanip.cli.discover_commands(); "
        "print('zenoh' in sys.modules)"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == "False"


def test_up_parses_its_options() -> None:
    commands = {command.name: command for command in cli.discover_commands()}
    parser = cli.build_parser([commands["up"]])
    args = parser.parse_args(
        [
            "up",
            "--lockstep",
            "--robot-rate",
            "500",
            "--scenario",
            "s.toml",
            "--router",
            "python",
            "--listen",
            "tcp/127.0.0.1:7500",
        ]
    )
    assert args.lockstep is True
    assert args.robot_rate == 500.0
    assert args.scenario == Path("s.toml")
    assert args.router == "python"
    assert args.listen == "tcp/127.0.0.1:7500"
    assert args.services == "sim,sensor_io,safety,controller"


def test_up_rejects_unknown_services_before_starting_anything(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = cli.main(["up", "--services", "sim,planner", "--workdir", str(tmp_path)])
    assert code == 2
    assert "'planner' is not one of" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_up_runs_until_ctrl_c_or_sigterm_then_stops_its_router(
    tmp_path: Path, signum: signal.Signals
) -> None:
    """``comanip up`` with no services: the router alone, then the signal path end to end."""
    options = ["--services", "", "--router", "python", "--listen", endpoint(free_tcp_port())]
    router_pid: int | None = None
    up = subprocess.Popen(
        [sys.executable, "-m", "comanip.cli", "up", *options, "--workdir", str(tmp_path)],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert up.stderr is not None
        for line in up.stderr:  # blocks until the launcher reports; no sleeps
            started = re.search(r"started router \(pid (\d+)\)", line)
            if started:
                router_pid = int(started.group(1))
            if "Ctrl-C stops" in line:
                break
        assert router_pid is not None and psutil.pid_exists(router_pid)
        up.send_signal(signum)
        assert up.wait(10.0) == 0
        report = up.stderr.read()
    finally:
        if up.poll() is None:
            up.kill()
            up.wait(10.0)
            if router_pid is not None and psutil.pid_exists(router_pid):
                psutil.Process(router_pid).kill()  # do not leave an orphan behind a failure
    assert f"router (pid {router_pid}) exited with code 0" in report
    assert not psutil.pid_exists(router_pid)

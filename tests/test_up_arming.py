"""``comanip up``: where sensor_io's parameters come from, checked before anything starts.

``--params FILE`` must be a parameter file of both sensors; without it the stack starts not
armed and waits for ``<workdir>/params.json`` (calibrating itself in the sim unless told not
to, never with ``--real``). Nothing is started here: the launcher is only built.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
from comanip.services.commands import up

from comanip import cli
from comanip.tool_params import ToolParams

TOOL = ToolParams(G=3.9, r=np.array([0.0, 0.0, 0.07]), f0=np.zeros(3), tau0=np.zeros(3))
HANDLE = ToolParams.offsets_only(np.array([-0.6, 0.4, -0.9]), np.zeros(3))


def up_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    up.add_arguments(parser)
    return parser.parse_args(argv)


def params_file(path: Path, document: object) -> Path:
    path.write_text(document if isinstance(document, str) else json.dumps(document))
    return path


def test_a_given_file_is_loaded_by_sensor_io_and_the_stack_arms_at_once(tmp_path: Path) -> None:
    good = params_file(tmp_path / "p.json", {"tool": TOOL.to_dict(), "handle": HANDLE.to_dict()})
    launcher, plan = up.build_stack(up_args(["--params", str(good)]), tmp_path / "up")
    assert plan.given and plan.calibrate is None and plan.path == good.resolve()
    assert launcher.service_settings("sensor_io")["params_file"] == str(good.resolve())


@pytest.mark.parametrize(
    ("document", "message"),
    [
        (None, "no such parameter file"),
        ("{not json", "not a parameter file"),
        ([1, 2], "not a parameter file"),
        ({"wrist": {}}, "unknown sensors"),
        ({"tool": {"G": 1.0}}, "not a parameter file"),
        ({"tool": TOOL.to_dict()}, "no parameters for the handle sensor"),
    ],
    ids=["missing", "not-json", "not-a-map", "unknown-sensor", "incomplete", "one-sensor"],
)
def test_a_bad_params_file_is_refused_before_anything_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], document: object, message: str
) -> None:
    path = tmp_path / "p.json"
    if document is not None:
        params_file(path, document)
    workdir = tmp_path / "up"
    code = cli.main(["up", "--params", str(path), "--workdir", str(workdir)])
    assert code == up.EXIT_USAGE
    err = capsys.readouterr().err
    assert message in err and str(path) in err
    assert not workdir.exists() or list(workdir.iterdir()) == []  # nothing written, started


def test_without_parameters_the_sim_calibrates_itself_into_the_workdir(tmp_path: Path) -> None:
    launcher, plan = up.build_stack(up_args([]), tmp_path / "up")
    pending = (tmp_path / "up" / "params.json").resolve()
    assert (plan.path, plan.given, plan.calibrate) == (pending, False, "auto")
    assert launcher.service_settings("sensor_io")["params_file"] == str(pending)
    _, manual = up.build_stack(up_args(["--calibrate", "manual"]), tmp_path / "up")
    assert manual.calibrate == "manual"


def test_the_real_arm_is_never_calibrated_by_comanip_up(tmp_path: Path) -> None:
    _, plan = up.build_stack(up_args(["--real"]), tmp_path / "up")
    assert (plan.given, plan.calibrate) == (False, "manual")
    with pytest.raises(ValueError, match="real arm's first motion is a person's"):
        up.build_stack(up_args(["--real", "--calibrate", "auto"]), tmp_path / "up")


def test_options_that_cannot_arm_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="lockstep"):
        up.build_stack(up_args(["--lockstep"]), tmp_path / "up")
    stale = tmp_path / "up" / "params.json"
    stale.parent.mkdir()
    stale.write_text("{}")
    with pytest.raises(ValueError, match="exists from an earlier run"):
        up.build_stack(up_args([]), tmp_path / "up")
    with pytest.raises(ValueError, match="sensor_io is not among --services"):
        up.build_stack(up_args(["--services", "sim,controller", "--calibrate", "manual"]), tmp_path)


def test_a_params_file_named_by_sensor_io_s_settings_is_given_if_there_else_waited_for(
    tmp_path: Path,
) -> None:
    lab = tmp_path / "lab.json"
    settings = tmp_path / "sensor_io.toml"
    settings.write_text(f'params_file = "{lab}"\n')
    argv = ["--settings", f"sensor_io={settings}"]
    _, waiting = up.build_stack(up_args(argv), tmp_path / "up")
    assert (waiting.path, waiting.given, waiting.calibrate) == (lab, False, "manual")
    params_file(lab, {"tool": TOOL.to_dict(), "handle": HANDLE.to_dict()})
    _, given = up.build_stack(up_args(argv), tmp_path / "up")
    assert (given.path, given.given) == (lab, True)


def test_the_sim_waits_only_for_the_services_this_stack_starts(tmp_path: Path) -> None:
    """`comanip up --services sim,sensor_io` (calibrating by hand with the controller stopped,
    as before arming existed) must not leave the sim waiting 30 s for safety and the
    controller and exiting."""
    launcher = up.build_launcher(up_args(["--services", "sim,sensor_io"]), tmp_path / "up")
    assert launcher.service_settings("sim")["wait_for"] == ["sensor_io"]
    full = up.build_launcher(up_args([]), tmp_path / "full")
    assert full.service_settings("sim")["wait_for"] == list(up.SIM_WAITS_FOR)

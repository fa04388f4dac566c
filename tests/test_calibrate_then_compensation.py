"""Issue 4's chain, as a user runs it: ``comanip calibrate`` in the sim writes the parameter file,
and ``comanip experiment compensation --params`` meets every bar of experiment 1 with it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from comanip.services.lab.scenario_io import default_scenario
from comanip.services.sensor_io.core import load_params
from comanip.services.sim.sensors import true_tool_params

from comanip.keys import Sensor
from comanip.scenario import true_tool

TIMEOUT_S = 180.0  # each command takes ~10 s here; a hung stack fails instead of blocking CI


def _comanip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "comanip.cli", *args],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=False,
    )


def test_calibrated_file_meets_experiment_1(tmp_path: Path) -> None:
    params_file = tmp_path / "params.json"
    calibrate = _comanip("calibrate", "--out", str(params_file), "--workdir", str(tmp_path / "c"))
    assert calibrate.returncode == 0, calibrate.stdout + calibrate.stderr
    scenario = default_scenario("compensation")
    true = true_tool_params(true_tool(scenario.tool, scenario.rig), scenario.tool_sensor, 0.0)
    tool = load_params(json.loads(params_file.read_text()))[Sensor.TOOL]
    assert abs(tool.G - true.G) / true.G < 0.01
    assert float(sum((a - b) ** 2 for a, b in zip(tool.r, true.r, strict=True)) ** 0.5) < 1e-3
    out = tmp_path / "exp1"
    experiment = _comanip(
        "experiment", "compensation", "--params", str(params_file), "--out", str(out)
    )
    assert experiment.returncode == 0, experiment.stdout + experiment.stderr
    bars = json.loads((out / "bars.json").read_text())
    assert bars and all(b["passed"] for b in bars), [b for b in bars if not b["passed"]]
    assert json.loads((out / "metrics.json").read_text())["params_file"] == str(params_file)

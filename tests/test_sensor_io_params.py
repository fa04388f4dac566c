"""sensor_io's parameter file: loaded at start if there, waited for until a reset finds it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from comanip.services.sensor_io.params import ParameterFile

from comanip.keys import Sensor
from comanip.tool_params import ToolParams

TOOL = ToolParams(G=3.9, r=np.array([0.0, 0.0, 0.07]), f0=np.zeros(3), tau0=np.zeros(3))
HANDLE = ToolParams.offsets_only(np.array([-0.6, 0.4, -0.9]), np.zeros(3))
DOCUMENT = {"tool": TOOL.to_dict(), "handle": HANDLE.to_dict()}


def test_a_missing_file_is_waited_for_and_loaded_by_the_first_reset_that_finds_it(
    tmp_path: Path,
) -> None:
    path = tmp_path / "params.json"
    source = ParameterFile(path, "tcp/127.0.0.1:7447")
    assert source.at_start() is None
    assert not source.loaded
    assert source.reason == (
        f"no parameter file at {path} yet: comanip calibrate --connect tcp/127.0.0.1:7447 "
        f"--out {path}, then comanip reset"
    )
    assert source.at_reset() is None  # still not there
    path.write_text(json.dumps(DOCUMENT))
    params = source.at_reset()
    assert params is not None
    tool = params[Sensor.TOOL]
    assert abs(tool.G - 3.9) < 1e-12
    assert source.loaded and source.reason == ""
    path.write_text(json.dumps({**DOCUMENT, "tool": {**DOCUMENT["tool"], "G": 9.0}}))
    assert source.at_reset() is None  # loaded once for good: a reset never swaps them


def test_a_file_there_at_start_is_loaded_and_a_broken_one_stops_the_start(
    tmp_path: Path,
) -> None:
    path = tmp_path / "params.json"
    path.write_text(json.dumps(DOCUMENT))
    params = ParameterFile(path, "E").at_start()
    assert params is not None
    np.testing.assert_allclose(params[Sensor.HANDLE].f0, HANDLE.f0)
    path.write_text("{not json")
    with pytest.raises(ValueError):
        ParameterFile(path, "E").at_start()
    path.write_text(json.dumps({"wrist": DOCUMENT["tool"]}))
    with pytest.raises(KeyError, match="unknown sensors"):
        ParameterFile(path, "E").at_start()


def test_a_broken_file_found_at_a_reset_is_not_loaded_and_the_reason_says_so(
    tmp_path: Path,
) -> None:
    path = tmp_path / "params.json"
    source = ParameterFile(path, "E")
    assert source.at_start() is None
    path.write_text("[1, 2]")
    assert source.at_reset() is None
    assert not source.loaded
    assert source.reason.startswith(f"{path} is not a parameter file")
    path.write_text(json.dumps(DOCUMENT))
    assert source.at_reset() is not None  # fixed: the next reset loads it


def test_without_a_configured_file_nothing_ever_loads() -> None:
    source = ParameterFile(None, "E")
    assert source.at_start() is None and source.at_reset() is None
    assert "no params_file" in source.reason

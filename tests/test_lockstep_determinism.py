"""Two lockstep runs of one scenario are the same run: byte-identical signals.

Experiment 2's scenario, shortened to the first contact and its force transient, through the
five processes in lockstep, twice with one parameter file. Before the states named their raw
samples (``RobotState.raw_seq``) the runs differed from the third tick on, because a state could
overtake its tick's samples and sensor_io answered with fewer (issue 13).
"""

from __future__ import annotations

import json
from pathlib import Path

from comanip.services.experiments.runner import run_scenario
from comanip.services.lab.scenario_io import default_scenario
from integration_support import perfect_calibration

DURATION_S = 3.5  # contact at ≈ 2.3 s: the run covers the approach, the touch and the push


def test_two_lockstep_runs_of_one_scenario_write_identical_signals(tmp_path: Path) -> None:
    scenario = default_scenario("contact").model_copy(update={"duration_s": DURATION_S})
    params = tmp_path / "params.json"
    params.write_text(json.dumps(perfect_calibration(scenario)), encoding="utf-8")
    runs = []
    for k in range(2):
        result = run_scenario(scenario, tmp_path / f"run{k}", timeout_s=90.0, params_file=params)
        runs.append(result.recording.save(tmp_path / f"signals{k}").read_bytes())
    first, second = runs
    assert len(first) > 10_000  # a real recording: hundreds of ticks of tens of columns
    assert first == second

"""Experiment 4 with the simulated person as a person is: the region holds.

A person with a 0.2 s reaction delay, 0.3 N of 8–12 Hz tremor and a wandering arm impedance,
who knows nothing of the safe region and pulls the handle 20 mm past its boundary, in the
default (honest) world, calibrated first: the tool stays within 5 mm of the region (issue 10).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from comanip.services.experiments.runner import run_scenario
from comanip.services.lab.metrics import multi_metrics
from comanip.services.lab.scenario_io import default_scenario
from comanip.services.safety.core import build_region

#: Two boundary approaches (outer at 7.6 s, inner at 12.9 s) and a little after.
DURATION_S = 14.0


def test_a_person_with_tremor_still_yields_a_region_violation_within_5_mm(
    tmp_path: Path,
) -> None:
    scenario = default_scenario("multi").model_copy(update={"duration_s": DURATION_S})
    person = scenario.operator
    assert person.tremor_N >= 0.3 and person.reaction_delay_s >= 0.15  # a person, not a spring
    result = run_scenario(scenario, tmp_path / "run", timeout_s=120.0)
    assert result.params_source == "identified"
    region = build_region(scenario.task.region)
    assert region is not None
    m = multi_metrics(result.recording, region, scenario.task.force_setpoint, guided_from_s=5.0)
    print(
        f"violation {1e3 * m['max_region_violation_m']:.2f} mm, approaches "
        f"{m['boundary_approaches']}, peaks {m['boundary_force_peaks']}"
    )
    assert m["boundary_approaches"] == 2
    assert m["max_region_violation_m"] <= 0.005
    assert not m["contact_lost"]
    # The tremor reached the handle: the true hand force has power at 8–12 Hz.
    hand = result.recording.column("f_handle_true")[:, :3]
    hand = hand - hand.mean(axis=0)
    spectrum = np.abs(np.fft.rfft(hand, axis=0)) ** 2
    freqs = np.fft.rfftfreq(len(hand), d=1.0 / scenario.robot_rate_hz)
    band = (freqs >= 8.0) & (freqs <= 12.0)
    quiet = (freqs >= 20.0) & (freqs <= 30.0)
    assert spectrum[band].mean() > 10.0 * spectrum[quiet].mean()

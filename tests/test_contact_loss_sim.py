"""The surface vanishes mid-contact: the tool travels less than 10 mm past where it was.

Experiment 2's scenario through the five processes in lockstep; the plane stops colliding at
``REMOVE_S``, 3 s after the force settled at 6 N. The controller sees the force fall below 30 %
of the setpoint for 50 ms, latches ``contact_lost`` and commands zero; the tool's tip (truth)
must stay within ``MAX_TRAVEL_M`` of the plane it was pressing on, and end at rest. Without the
latch the force law and then the approach motion drive the tool on into free space at up to
the 20 mm/s normal speed limit.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from comanip.services.experiments.runner import run_scenario
from comanip.services.lab.scenario_io import default_scenario
from comanip.services.sim.world import surface_rotation

REMOVE_S = 6.0
DURATION_S = 8.0
MAX_TRAVEL_M = 0.010  # the bar


def test_tool_stops_within_10_mm_when_the_surface_vanishes(tmp_path: Path) -> None:
    base = default_scenario("contact")
    scenario = base.model_copy(
        update={
            "duration_s": DURATION_S,
            "surface": base.surface.model_copy(update={"remove_at_s": REMOVE_S}),
        }
    )
    result = run_scenario(scenario, tmp_path / "run", timeout_s=90.0)
    rec = result.recording
    t = rec.column("t")
    tip = np.asarray(rec.column("p_contact"))
    normal = surface_rotation(scenario.surface)[:, 2]
    distance = (tip - np.asarray(scenario.surface.position)) @ normal  # > 0 above the plane
    before = (t > REMOVE_S - 1.0) & (t < REMOVE_S)
    after = t >= REMOVE_S
    assert np.all(np.abs(distance[before]) < 1e-3), "the tool was not on the plane before"
    travel = float(-np.min(distance[after]))
    qd = np.asarray(rec.column("qd"))
    print(f"\ncontact loss: tip {1e3 * travel:.2f} mm past the plane (bar {1e3 * MAX_TRAVEL_M} mm)")
    assert travel < MAX_TRAVEL_M
    assert float(np.max(np.abs(qd[t > DURATION_S - 0.5]))) < 1e-3, "not at rest at the end"
    faults = json.loads((tmp_path / "run" / "controller.faults.json").read_text())["faults"]
    assert "contact_lost" in faults, faults

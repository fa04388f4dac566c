"""A stiff bump in the tool's way trips the contact-force ceiling within 2 robot periods.

Issue 11's bump run (:func:`comanip.services.lab.surfaces.bump`) through the five processes in
lockstep: the person drags the tool along a plane at 0.02 m/s into a half-buried 4 mm sphere
of 2e5 N/m. The true contact force (the sim's contacts) jumps past the ceiling, 16 N at the
6 N setpoint; within 2 periods of the first tick above it the controller commands zero, it
latches ``contact_force_ceiling`` naming the force, and the arm comes to rest and stays there
while the person keeps pulling.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from comanip.services.experiments.runner import run_scenario
from comanip.services.lab.surfaces import bump

from comanip.force_ceiling import default_ceiling

AT_REST_RAD_S = 5e-3  # docs/faults.md's "at rest"


def test_a_stiff_bump_trips_the_ceiling_within_two_periods(tmp_path: Path) -> None:
    scenario = bump().model_copy(update={"duration_s": 7.5})
    result = run_scenario(scenario, tmp_path / "run", timeout_s=120.0)
    rec = result.recording
    t = rec.column("t")
    force = np.linalg.norm(rec.column("f_contact"), axis=1)
    ceiling = default_ceiling(scenario.task.force_setpoint)
    over = np.flatnonzero(force > ceiling)
    assert over.size, "the bump never pushed past the ceiling"
    first = int(over[0])
    assert float(np.max(force[: first - 1])) < ceiling
    command = np.abs(np.asarray(rec.column("qd_cmd"))).max(axis=1)
    period = 1.0 / scenario.robot_rate_hz
    stopped = np.flatnonzero((command == 0.0) & (t >= t[first]))
    after = command[int(stopped[0]) :] if stopped.size else command[:0]
    # (the last tick has no command answering it yet: NaN)
    assert stopped.size and np.all(after[np.isfinite(after)] == 0.0), "not held at zero"
    delay = float(t[int(stopped[0])] - t[first])
    print(f"\nceiling: {force[first]:.1f} N at {t[first]:.3f} s, zero {delay * 1e3:.0f} ms later")
    assert delay <= 2.0 * period + 1e-9
    qd = np.abs(np.asarray(rec.column("qd"))).max(axis=1)
    assert float(np.max(qd[t > t[-1] - 0.5])) < AT_REST_RAD_S
    faults = json.loads((tmp_path / "run" / "controller.faults.json").read_text())["faults"]
    assert "contact_force_ceiling" in faults, faults
    assert "N above the ceiling 16.0 N" in faults["contact_force_ceiling"]

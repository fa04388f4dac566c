"""The stack as OS processes: router + sim, sensor_io, safety, controller, as ``comanip up`` and
the experiment runner start them.

A lockstep run of experiment 2 through :func:`run_scenario`, and a realtime stack under the
:class:`Launcher` whose controller is killed. Waits are on events and process exits.
"""

from __future__ import annotations

import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from comanip.services.experiments.runner import (
    APPROACH_SPEED,
    recorded_stamps_are_complete,
    run_scenario,
)
from comanip.services.experiments.stacks import free_endpoint
from comanip.services.lab.scenario_io import CONTACT_GAP_M, PAPER_SETPOINT_N, default_scenario
from comanip.services.runtime import Launcher, LaunchError

SERVICES = ["sim", "sensor_io", "safety", "controller"]

"""Most lockstep ticks held at start-up (0.2 s at 125 Hz); 2 to 6 on an idle machine."""

NOTICE_TIMEOUT = 5.0
"""Longest wait for the launcher to notice a dead service and stop the stack [s]."""


def gone(pid: int) -> bool:
    """True if the process no longer exists (or is a zombie nobody will reap)."""
    try:
        return bool(psutil.Process(pid).status() == psutil.STATUS_ZOMBIE)
    except psutil.NoSuchProcess:
        return True


def test_lockstep_contact_run_through_the_processes(tmp_path: Path) -> None:
    duration = 7.0
    scenario = default_scenario("contact").model_copy(update={"duration_s": duration})
    result = run_scenario(scenario, tmp_path / "run", timeout_s=60.0)

    assert result.ticks == round(duration * scenario.robot_rate_hz)
    assert recorded_stamps_are_complete(result)  # the lockstep answered every tick
    rec = result.recording
    t = rec.column("t")
    assert len(t) == result.ticks  # ticks 0..N-1 with their truth; the last, unanswered, is no row
    np.testing.assert_allclose(np.diff(t), 1.0 / scenario.robot_rate_hz, atol=1e-9)
    period = 1.0 / scenario.robot_rate_hz
    qd_cmd = rec.column("qd_cmd")[:-1]
    assert np.all(np.abs(qd_cmd) <= 1.0)
    # Zero commands only at start-up, before sensor_io and safety have answered once.
    held = np.all(qd_cmd == 0.0, axis=1)
    holds = int(np.argmin(held))
    print(
        f"run_scenario: {result.ticks} ticks of {duration} s in {result.wall_s:.1f} s wall,"
        f" {holds} start-up holds"
    )
    assert not np.any(held[holds:])
    assert holds == 0  # lockstep: the controller waits for each tick's inputs, never holds
    # The tool approached along its axis, tilted 19° from the normal, and touched the plane
    # CONTACT_GAP_M below its start: at the approach speed times cos 19°, about 2.6 s after
    # the holds.
    in_contact = rec.column("in_contact") > 0.5
    assert np.any(in_contact), "the tool never touched the surface"
    t_touch = float(t[np.argmax(in_contact)])
    descent = APPROACH_SPEED * math.cos(math.radians(scenario.misalignment_deg))
    # The world's tool is longer than its description: its tip starts that much lower.
    gap = CONTACT_GAP_M - scenario.rig.tool_length_offset
    assert t_touch == pytest.approx(holds * period + gap / descent, abs=0.1)
    # Once pressed, it stays in contact (the force controller pushes, it does not bounce off;
    # the stiff surface may throw the tip back once at the very first touch, before 30 % of
    # the setpoint, which is no loss: docs/scenarios.md).
    pressed = np.argmax(in_contact & (np.linalg.norm(rec.column("f_contact"), axis=1) > 1.8))
    assert np.all(in_contact[pressed:])
    # Touched at half the setpoint (comanip.touch); once that force settles and the tool has
    # turned within 3° of the estimate (or 1.5 s after the touch), the probe slides the tip
    # 3 mm out along world x and back in 1.4 s (comanip.probe); then pressed at 5 N/s: 3.6 s
    # after touching, the force controller holds the setpoint normal to the plane (the surface
    # pushes the tool up, +z world), and sensor_io's compensated estimate of sensor II's
    # reading matches the true contact force (the last tick's wrench may come after the run's
    # end and is left out).
    touching = ((t >= t_touch + 0.4) & (t <= t_touch + 0.7))[:-1]
    np.testing.assert_allclose(
        rec.column("f_contact")[:-1][touching][:, 2], PAPER_SETPOINT_N / 2, atol=0.6
    )
    tip_x = rec.column("p_contact")[:, 0]
    start = tip_x[np.argmax(t >= t_touch + 0.3)]
    stroke = tip_x[(t >= t_touch + 0.3) & (t <= t_touch + 3.0)] - start
    assert 0.002 < np.max(stroke) < 0.0035, "the probe did not slide the tip out 3 mm"
    assert abs(stroke[-1]) < 0.001, "the probe did not bring the tip back"
    settled = (t >= t_touch + 3.6)[:-1]
    f_true = rec.column("f_contact")[:-1][settled]
    f_est = rec.column("f_tool_est")[:-1][settled]
    assert len(f_true) > 10
    np.testing.assert_allclose(f_true[:, 2], PAPER_SETPOINT_N, atol=0.25)
    np.testing.assert_allclose(f_est[:, 2], f_true[:, 2], atol=0.1)
    assert np.max(np.linalg.norm(f_est[:, :2] - f_true[:, :2], axis=1)) < 0.5
    # Last, as it fails on a loaded machine until the controller waits for its inputs in
    # lockstep: a hold releases the sim at once, so a slow start of sensor_io or safety lets
    # the sim run ahead, and every state it publishes is then stale and held again.


def test_launcher_notices_a_killed_controller_and_leaves_no_orphans(tmp_path: Path) -> None:
    workdir = tmp_path / "stack"
    with pytest.raises(LaunchError, match="controller") as raised:  # noqa: SIM117
        with Launcher(
            SERVICES,
            workdir=workdir,
            mode="realtime",
            router="python",
            listen=free_endpoint(),
            settings={"sim": {"duration_s": 60.0}},
        ) as stack:
            assert stack.alive == set(SERVICES)
            pids = stack.pids
            assert set(pids) == {"router", *SERVICES}
            assert not stack.done.is_set()
            t_kill = time.monotonic()
            os.kill(pids["controller"], signal.SIGKILL)
            assert stack.done.wait(NOTICE_TIMEOUT), "the launcher did not notice the kill"
            print(f"launcher: noticed the kill in {1e3 * (time.monotonic() - t_kill):.1f} ms")
            failure = stack.failure
            assert failure is not None
            assert failure.name == "controller"
            assert failure.returncode == -signal.SIGKILL
            assert not failure.expected
    exits = raised.value.exits
    assert set(exits) == {"router", *SERVICES}
    # The others were stopped by the launcher, and each stopped cleanly on SIGTERM.
    assert {name: e.clean for name, e in exits.items() if name != "controller"} == {
        name: True for name in ["router", "sim", "sensor_io", "safety"]
    }
    assert {name: gone(pid) for name, pid in pids.items()} == dict.fromkeys(pids, True)

"""What the fault tests share: the robot states they watch, rest and motion, the stack's files.

The arm is watched on the robot states the robot side publishes over Zenoh (a session of the
test's own); times are the states' stamps (the sim's clock), so the bounds hold on a loaded
machine. A test builds its stack's settings with :func:`write_stack_files`: experiment 4's
scenario (the operator drags the tool on the inclined plane), a perfect calibration, one JSON
settings file per service for ``comanip up --settings``.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import zenoh
from comanip.services.experiments.runner import service_settings
from comanip.services.lab.scenario_io import default_scenario
from integration_support import perfect_calibration

from comanip.codec import decode
from comanip.messages import RobotState
from comanip.scenario_toml import save_scenario

RATE_HZ = 125.0
PERIOD = 1.0 / RATE_HZ
ACCEL_LIMIT = 2.0  # [rad/s²], the sim's speedJ limit (design.md)
REST_QD = 1e-2  # [rad/s]: at rest (the tool spring rings at up to 5e-3 as a stop ends)
MOVING_QD = 0.1  # [rad/s]: the operator's pull moves the arm at ~0.4 rad/s
REST_RUN = 5  # at rest: this many states in a row below REST_QD
SLACK_PERIODS = 6  # scheduling slack on a loaded 2-core machine: 48 ms
WAIT_S = 60.0  # longest wait for anything [s]

Row = tuple[float, float, float, int]
"""(receive time [s, monotonic], stamp [s, sim], max |q̇| [rad/s], seq)."""


class States:
    """Every robot state the test receives, with its receive time."""

    def __init__(self) -> None:
        self.lock = threading.Condition()
        self.rows: list[Row] = []

    def on_sample(self, sample: zenoh.Sample) -> None:
        state = decode(bytes(sample.payload), RobotState)
        row = (time.monotonic(), state.stamp, float(np.max(np.abs(state.qd))), state.seq)
        with self.lock:
            self.rows.append(row)
            self.lock.notify_all()

    def wait(self, predicate: Callable[[list[Row]], bool], timeout: float = WAIT_S) -> None:
        with self.lock:
            assert self.lock.wait_for(lambda: predicate(self.rows), timeout), "timed out"

    def since(self, t_monotonic: float) -> list[Row]:
        with self.lock:
            return [r for r in self.rows if r[0] >= t_monotonic]

    def last(self) -> Row:
        with self.lock:
            return self.rows[-1]


def at_rest(rows: list[Row]) -> Row | None:
    """The first state of the first REST_RUN states in a row below REST_QD, or None."""
    run = 0
    for i, row in enumerate(rows):
        run = run + 1 if row[2] < REST_QD else 0
        if run == REST_RUN:
            return rows[i - REST_RUN + 1]
    return None


def moving(rows: list[Row]) -> bool:
    """The last 5 states move faster than MOVING_QD."""
    return len(rows) > 5 and min(r[2] for r in rows[-5:]) > MOVING_QD


def reset_until_moving(states: States, reset: Callable[[], object], tries: int = 6) -> None:
    """Reset, and wait for the operator's pull to move the arm; again if it did not.

    A stack that has just come up on a loaded machine may latch an input loss at its first
    ticks (an input that had begun to flow, late): a person would reset it, so the test does.
    """
    for _ in range(tries):
        reset()
        t_reset = time.monotonic()
        with states.lock:
            if states.lock.wait_for(
                lambda t=t_reset: moving([r for r in states.rows if r[0] > t]), WAIT_S / tries
            ):
                return
    raise AssertionError("the arm did not move after resets")


def rest_bound(qd_at_fault: float) -> float:
    """3 periods + the deceleration at the 2 rad/s² limit + the arm's speedJ lag + slack [s]."""
    arm = default_scenario("multi").arm
    lag = arm.speedj_delay_s + arm.speedj_time_constant_s
    return 3 * PERIOD + qd_at_fault / ACCEL_LIMIT + lag + SLACK_PERIODS * PERIOD


def write_stack_files(folder: Path) -> dict[str, Path]:
    """The scenario, parameter and per-service settings files of a realtime stack at 125 Hz.

    Returns:
        ``scenario`` and each service's settings file, by name.
    """
    folder.mkdir(parents=True, exist_ok=True)
    scenario = default_scenario("multi").model_copy(
        update={"duration_s": 600.0, "robot_rate_hz": RATE_HZ}
    )
    files = {"scenario": folder / "scenario.toml"}
    save_scenario(scenario, files["scenario"])
    params = folder / "params.json"
    params.write_text(json.dumps(perfect_calibration(scenario)))
    settings = service_settings(scenario, params)
    settings["sim"] = {"duration_s": 600.0}
    for name, values in settings.items():
        files[name] = folder / f"{name}.settings.json"
        files[name].write_text(json.dumps(values))
    return files

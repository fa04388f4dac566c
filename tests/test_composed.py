"""The composed deployment (issue 13): sensor_io, safety and the controller inside the sim's
process, one loop, every key still published for observers.

* In lockstep it is the same run as the process deployment: experiment 2's scenario, shortened
  to the approach, the touch and the push, through both deployments with one parameter file,
  writes byte-identical signals (and so equal metrics).
* In realtime, seen from another Zenoh session through the router: every key of a tick
  arrives, each command answers a state that was published, all four services are alive and
  armed in their fault statuses, the loop's own timing file is written at exit, and a hosted
  service cannot be restarted alone.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import pytest
import zenoh
from comanip.services.experiments.runner import (
    SERVICES,
    free_endpoint,
    nominal_params,
    run_scenario,
    service_settings,
)
from comanip.services.lab.scenario_io import default_scenario
from comanip.services.runtime import Launcher, client_config
from comanip.services.sim.control import SimRun
from integration_support import perfect_calibration

from comanip.codec import decode, encode
from comanip.errors import ParameterError
from comanip.keys import Keys, Sensor
from comanip.messages import FaultStatus, JointVelocityCommand, RobotState
from comanip.scenario_toml import save_scenario

DURATION_S = 3.5  # as tests/test_lockstep_determinism.py: approach, touch, push


def test_composed_lockstep_run_is_the_process_deployments_run(tmp_path: Path) -> None:
    scenario = default_scenario("contact").model_copy(update={"duration_s": DURATION_S})
    params = tmp_path / "params.json"
    params.write_text(json.dumps(perfect_calibration(scenario)), encoding="utf-8")
    signals = {}
    for deployment in ("processes", "composed"):
        result = run_scenario(
            scenario,
            tmp_path / deployment,
            timeout_s=90.0,
            params_file=params,
            deployment=deployment,  # type: ignore[arg-type]
        )
        assert result.ticks == round(DURATION_S * scenario.robot_rate_hz)
        signals[deployment] = result.recording.save(tmp_path / f"signals_{deployment}").read_bytes()
    assert len(signals["processes"]) > 10_000  # hundreds of ticks of tens of columns
    assert signals["composed"] == signals["processes"]


def test_composed_realtime_publishes_every_key_and_reports_four_services(tmp_path: Path) -> None:
    scenario = default_scenario("multi").model_copy(update={"robot_rate_hz": 125.0})
    keys = Keys()
    scenario_path = save_scenario(scenario, tmp_path / "scenario.toml")
    params_file = tmp_path / "params.json"
    params_file.write_text(json.dumps(nominal_params(scenario.tool)), encoding="utf-8")
    settings = service_settings(scenario, params_file)
    settings["sim"].update({"autostart": False})
    endpoint = free_endpoint()
    seen: dict[str, int] = {}
    states: set[float] = set()
    answered: list[float] = []
    statuses: dict[str, FaultStatus] = {}
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        with lock:
            seen[key] = seen.get(key, 0) + 1
            payload = sample.payload.to_bytes()
            if key == keys.robot_state:
                states.add(decode(payload, RobotState).stamp)
            elif key == keys.joint_velocity_cmd:
                answered.append(decode(payload, JointVelocityCommand).state_stamp)
            elif key.startswith(f"{keys.prefix}/fault/"):
                status = decode(payload, FaultStatus)
                statuses[status.service] = status

    stack = Launcher(
        list(SERVICES),
        workdir=tmp_path,
        mode="realtime",
        robot_rate_hz=scenario.robot_rate_hz,
        scenario_path=scenario_path,
        settings=settings,
        listen=endpoint,
        composed=True,
    )
    with stack, zenoh.open(client_config(endpoint)) as session:
        assert set(stack.pids) == {"router", "sim"}  # one process for the four services
        assert stack.alive == frozenset(SERVICES)
        with pytest.raises(ParameterError, match="inside the sim's process"):
            stack.restart("controller")
        subscriber = session.declare_subscriber(f"{keys.prefix}/**", on_sample)
        time.sleep(1.0)  # the subscription reaches the router and the composed process
        session.put(keys.sim_run, encode(SimRun(stamp=0.0, seq=0, duration_s=4.0)))
        time.sleep(4.5)
        subscriber.undeclare()  # type: ignore[no-untyped-call]
    tick_keys = [
        keys.robot_state,
        keys.sim_truth,
        keys.safety_command,
        keys.joint_velocity_cmd,
        *(keys.ft_raw(s) for s in Sensor),
        *(keys.ft_wrench(s) for s in Sensor),
    ]
    missing = [key for key in tick_keys if seen.get(key, 0) < 100]
    assert not missing, f"keys with fewer than 100 messages in 4 s at 125 Hz: {missing} {seen}"
    # Each command answers a tick's state (realtime publishers drop under congestion, so this
    # subscriber may miss a few of either): on the tick grid, and most of them seen both ways.
    period = 1.0 / scenario.robot_rate_hz
    assert all(abs(s / period - round(s / period)) < 1e-6 for s in answered)
    assert len(set(answered) & states) > 0.8 * len(states)
    assert set(statuses) == set(SERVICES)
    assert all(statuses[name].armed for name in ("sensor_io", "safety", "controller"))
    assert not any(status.faults for status in statuses.values())
    timing = json.loads((tmp_path / "composed_timing.json").read_text())
    assert timing["ticks"] > 100 and 0 <= timing["deadline_misses"] <= timing["ticks"]


def test_composed_needs_the_sim_and_the_three_services(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="composed: the stack must be exactly"):
        Launcher(["sim", "controller"], workdir=tmp_path, composed=True)
    with pytest.raises(ParameterError, match="ur_bridge composed is not built"):
        Launcher(
            ["ur_bridge", "sensor_io", "safety", "controller"], workdir=tmp_path, composed=True
        )

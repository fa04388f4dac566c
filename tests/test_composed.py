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

import numpy as np
import pytest
import zenoh
from comanip.services.composed.__main__ import run as composed_run
from comanip.services.experiments.runner import (
    SERVICES,
    nominal_params,
    run_scenario,
    service_settings,
)
from comanip.services.experiments.stacks import free_endpoint
from comanip.services.lab.scenario_io import default_scenario
from comanip.services.runtime import Launcher, client_config, make_config
from comanip.services.sensor_io.core import load_params
from comanip.services.sim.control import SimRun
from comanip.services.ur_bridge.__main__ import UrBridgeSettings
from comanip.services.ur_bridge.fake import FakeRobot
from integration_support import TEST_SESSION, peer_mesh, perfect_calibration, stack_settings

from comanip.codec import decode, encode
from comanip.compensation import gravity_wrench
from comanip.errors import ParameterError
from comanip.keys import Keys, Sensor
from comanip.messages import FaultStatus, JointVelocityCommand, RawWrench, RobotState
from comanip.model import RobotModel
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


def test_composed_needs_the_robot_side_and_the_three_services(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="composed: the stack must be sim or ur_bridge"):
        Launcher(["sim", "controller"], workdir=tmp_path, composed=True)
    with pytest.raises(ParameterError, match="composed: the stack must be sim or ur_bridge"):
        Launcher([*SERVICES, "ur_bridge"], workdir=tmp_path, composed=True)
    real = ["ur_bridge", "sensor_io", "safety", "controller"]
    stack = Launcher(real, workdir=tmp_path, composed=True)
    with pytest.raises(ParameterError, match="inside the ur_bridge's process"):
        stack.restart("safety")


def test_composed_ur_bridge_sends_each_period_the_command_answering_its_own_state(
    tmp_path: Path,
) -> None:
    """ur_bridge with the FakeRobot hosting the three services: the period's state goes
    through them before the period decides, so every command sent answers the state read in
    the same period (the process deployment's answers a state at least one period old). The
    sensors are a test double on the raw keys: at each robot state, both sensors' readings at
    that pose (the parameter file's gravity and offsets, no contact)."""
    scenario = default_scenario("guiding")
    rate_hz = 125.0
    keys = Keys("composedbridge")
    mesh = peer_mesh(["composed", TEST_SESSION])
    own = stack_settings(
        scenario, tmp_path, mode="realtime", robot=keys.robot,
        zenoh_settings={name: mesh["composed"] for name in SERVICES},
    )  # fmt: skip
    bridge = UrBridgeSettings(
        robot=keys.robot, mode="realtime", zenoh=mesh["composed"], backend="fake",
        robot_rate_hz=rate_hz,
    )  # fmt: skip
    params = load_params(json.loads((tmp_path / "sensor_params.json").read_text()))
    robot_model = RobotModel.from_urdf(scenario.tool)
    fake = FakeRobot(rate_hz)
    stop = threading.Event()
    errors: list[BaseException] = []
    sent: list[JointVelocityCommand] = []
    lock = threading.Lock()

    def run() -> None:
        try:
            composed_run(
                bridge, own["sensor_io"], own["safety"], own["controller"], stop,  # type: ignore[arg-type]
                priority=0, lock_memory=False, robot=fake,
            )  # fmt: skip
        except BaseException as exc:
            errors.append(exc)

    with zenoh.open(make_config(mesh[TEST_SESSION])) as session:
        raw_pubs = {s: session.declare_publisher(keys.ft_raw(s)) for s in Sensor}
        seq = dict.fromkeys(Sensor, 0)

        def on_state(sample: zenoh.Sample) -> None:
            state = decode(sample.payload.to_bytes(), RobotState)
            kin = robot_model.forward(np.asarray(state.q))
            for sensor, T in ((Sensor.HANDLE, kin.T_world_S1), (Sensor.TOOL, kin.T_world_S2)):
                wrench = gravity_wrench(T[:3, :3], params[sensor])
                raw = RawWrench(
                    stamp=state.stamp, seq=seq[sensor], sensor=sensor.value,
                    wrench=tuple(float(x) for x in wrench),
                )  # fmt: skip
                seq[sensor] += 1
                raw_pubs[sensor].put(encode(raw))

        def on_sent(sample: zenoh.Sample) -> None:
            with lock:
                sent.append(decode(sample.payload.to_bytes(), JointVelocityCommand))

        subscribers = [
            session.declare_subscriber(keys.robot_state, on_state),
            session.declare_subscriber(keys.joint_velocity_sent, on_sent),
        ]
        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and len(sent) < 200 and not errors:
            time.sleep(0.1)
        stop.set()
        thread.join(15.0)
        for subscriber in subscribers:
            subscriber.undeclare()  # type: ignore[no-untyped-call]
    assert not errors, errors
    assert not thread.is_alive()
    assert len(sent) >= 200, f"{len(sent)} commands sent in 30 s"
    # Each command sent answers the state of its own period: stamped alike.
    same_period = [c for c in sent if c.stamp == c.state_stamp]
    assert len(same_period) >= 0.95 * len(sent), (len(same_period), len(sent))
    qd = np.array([c.qd for c in sent])
    assert np.all(np.isfinite(qd)) and float(np.max(np.abs(qd))) <= 1.0 + 1e-9
    speedj = [call for call in fake.calls() if call.name == "speedJ"]
    assert len(speedj) >= 0.8 * len(sent), (len(speedj), len(sent))  # moving, not held

"""``comanip calibrate`` through real processes: the command as a subprocess, the router and the
sim as the launcher starts them (lockstep for ``--sim``, realtime for ``--connect``).

What the tests show: the lockstep calibration recovers the sim's tool (G within 1 %, r within
1 mm) and the handle's offsets (within 3 standard errors) in a file sensor_io loads; a pose set
turning about one axis only is refused as not identifiable; unsafe poses are refused before any
command is published; a running controller is refused; and the same driver calibrates a
realtime sim over --connect.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import zenoh
from comanip.services.experiments.stacks import free_endpoint
from comanip.services.lab.scenario_io import default_scenario
from comanip.services.runtime import Launcher, ZenohSettings, make_config
from comanip.services.sensor_io.core import load_params
from comanip.services.sensor_io.params import read_params_file
from comanip.services.sim.sensors import true_handle_params, true_tool_params

from comanip.codec import decode
from comanip.keys import Keys, Sensor
from comanip.messages import JointVelocityCommand, RobotState
from comanip.scenario import Scenario, true_tool
from comanip.scenario_toml import save_scenario
from comanip.ur5 import Q_HOME

#: Longest wall time of one calibrate process [s]: 5 poses take ~10 s on an idle 2-core machine;
#: generous, as the machine is shared with other test runs (no timing is asserted).
RUN_TIMEOUT = 120.0

#: Faster moves for the realtime and refused runs (the defaults' 0.3 rad/s is for the real arm).
FAST_CONFIG = """
[motion]
max_joint_speed = 1.0
max_joint_accel = 2.0
min_move_s = 1.0
dwell_s = 0.6
settle_s = 0.3
"""


def calibrate(*args: str | Path) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(
        [sys.executable, "-m", "comanip.cli", "calibrate", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=RUN_TIMEOUT,
    )
    print(result.stdout, result.stderr, sep="\n")
    return result


@pytest.fixture
def scenario_file(tmp_path: Path) -> tuple[Scenario, Path]:
    scenario = default_scenario("compensation")
    return scenario, save_scenario(scenario, tmp_path / "scenario.toml")


@pytest.fixture
def fast_config(tmp_path: Path) -> Path:
    path = tmp_path / "fast.toml"
    path.write_text(FAST_CONFIG, encoding="utf-8")
    return path


def write_poses(path: Path, poses: list[np.ndarray]) -> Path:
    path.write_text(json.dumps({"q": [list(map(float, q)) for q in poses]}), encoding="utf-8")
    return path


def check_against_truth(scenario: Scenario, out: Path, g_rel: float, r_m: float) -> None:
    """The file loads in sensor_io and holds the sim's truth at the readings' mean time."""
    params = load_params(read_params_file(out))  # sensor_io's own loader
    report = json.loads(out.with_name(out.stem + ".report.json").read_text(encoding="utf-8"))
    sensors = report["sensors"]
    world_tool = true_tool(scenario.tool, scenario.rig)  # the rig, not its description
    tool_truth = true_tool_params(world_tool, scenario.tool_sensor, sensors["tool"]["mean_stamp_s"])
    tool = params[Sensor.TOOL]
    g_error = abs(tool.G - tool_truth.G) / tool_truth.G
    r_error = float(np.linalg.norm(tool.r - tool_truth.r))
    print(f"tool: G error {100 * g_error:.3f} %, r error {1e3 * r_error:.3f} mm")
    assert g_error < g_rel
    assert r_error < r_m
    assert tool.spring_compliance == pytest.approx(1.0 / scenario.tool.k_s)
    handle_truth = true_handle_params(
        world_tool, scenario.handle_sensor, sensors["handle"]["mean_stamp_s"]
    )
    handle = params[Sensor.HANDLE]
    # The full fit (the default): the handle's true load, 10 % off its description, is found.
    # The handle sensor is noisier (σ 0.05 N) and its gain and cross-talk errors are not in the
    # model f = f0 + f_g, so its load is held to 2 %, 2 mm.
    h_error = abs(handle.G - handle_truth.G) / handle_truth.G
    print(f"handle: G error {100 * h_error:.3f} %")
    assert h_error < 2 * g_rel
    assert float(np.linalg.norm(handle.r - handle_truth.r)) < 2 * r_m
    for name in ("tool", "handle"):
        assert max(sensors[name]["residual_over_sigma"]) < 1.5


def test_lockstep_calibration_recovers_the_sims_tool_and_handle_offsets(
    tmp_path: Path, scenario_file: tuple[Scenario, Path]
) -> None:
    scenario, path = scenario_file
    out = tmp_path / "cal" / "params.json"
    result = calibrate("--scenario", path, "--out", out, "--poses", "5", "--sim")
    assert result.returncode == 0, result.stderr
    assert "residual RMS" in result.stdout
    # Not a terminal: the progress is plain lines, the last at the plan's end.
    assert "\r" not in result.stdout and "\x1b" not in result.stdout
    plan = [line for line in result.stdout.splitlines() if line.startswith("comanip calibrate ")]
    assert plan and plan[-1].startswith("comanip calibrate calibration: "), plan
    assert "s of the pose plan (100 %)" in plan[-1], plan
    check_against_truth(scenario, out, g_rel=0.01, r_m=1e-3)
    before = out.read_bytes()
    again = calibrate("--scenario", path, "--out", out)  # no --force: refused before moving
    assert again.returncode == 2
    assert "--force" in again.stderr
    assert out.read_bytes() == before
    assert [p.name for p in out.parent.iterdir()] == sorted(["params.json", "params.report.json"])


def test_rotations_about_the_vertical_axis_only_are_refused_and_nothing_written(
    tmp_path: Path, scenario_file: tuple[Scenario, Path], fast_config: Path
) -> None:
    _, path = scenario_file
    # Wrist 3 turns the tool about its own axis, which points straight down: gravity stays
    # the same in sensor II's frame, so G cannot be told from f0.
    spins = [Q_HOME + np.array([0, 0, 0, 0, 0, a]) for a in (0.6, 1.2, 0.3)]
    poses = write_poses(tmp_path / "spin.json", spins)
    out = tmp_path / "params.json"
    result = calibrate(
        "--scenario", path, "--out", out, "--poses-file", poses, "--config", fast_config
    )
    assert result.returncode == 1
    assert "fit refused, nothing written" in result.stderr
    assert "tool sensor: cannot separate the weight G from the force offset f0" in result.stderr
    assert not out.exists()
    assert list(tmp_path.glob("*.tmp")) == []


def unsafe_poses(tmp_path: Path) -> Path:
    below_floor = Q_HOME + np.array([0, 0.7, 0, 0, 0, 0])  # shoulder down: tool under z = 0
    beyond_limit = Q_HOME.copy()
    beyond_limit[2] = 3.2  # elbow past π
    return write_poses(tmp_path / "unsafe.json", [Q_HOME + 0.1, below_floor, beyond_limit])


def test_unsafe_poses_are_refused_before_anything_starts(
    tmp_path: Path, scenario_file: tuple[Scenario, Path]
) -> None:
    _, path = scenario_file
    workdir = tmp_path / "work"
    out = tmp_path / "params.json"
    result = calibrate(
        "--scenario", path, "--out", out, "--poses-file", unsafe_poses(tmp_path),
        "--workdir", workdir,
    )  # fmt: skip
    assert result.returncode == 1
    assert "refused before any motion" in result.stderr
    assert "pose 2: below the floor z = 0.05 m" in result.stderr
    assert "pose 3: joint 3 at +3.200 rad is outside its limits" in result.stderr
    assert "pose 1:" not in result.stderr
    assert not workdir.exists()  # no sim was started
    assert not out.exists()


class _Watch:
    """The realtime sim's states and every joint velocity command, from the test's session."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.lock = threading.Lock()
        self.q: list[np.ndarray] = []
        self.commands: list[JointVelocityCommand] = []
        self.first_state = threading.Event()
        self.subscribers = [
            session.declare_subscriber(keys.robot_state, self.on_state),
            session.declare_subscriber(keys.joint_velocity_cmd, self.on_command),
            # The sim starts once its raw keys have a subscriber.
            *(session.declare_subscriber(keys.ft_raw(s), lambda sample: None) for s in Sensor),
        ]

    def on_state(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.q.append(np.asarray(decode(sample.payload.to_bytes(), RobotState).q))
        self.first_state.set()

    def on_command(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.commands.append(decode(sample.payload.to_bytes(), JointVelocityCommand))


def test_connect_refuses_unsafe_poses_and_a_running_controller_then_calibrates_in_realtime(
    tmp_path: Path, scenario_file: tuple[Scenario, Path], fast_config: Path
) -> None:
    scenario, path = scenario_file
    keys, endpoint = Keys(), free_endpoint()
    out = tmp_path / "params.json"
    settings = {"sim": {"wait_for": [], "publish_truth": False}}
    with Launcher(
        ["sim"], workdir=tmp_path / "stack", mode="realtime", scenario_path=path,
        settings=settings, listen=endpoint,
    ) as stack:  # fmt: skip
        conf = make_config(ZenohSettings(mode="client", connect=(endpoint,)))
        with zenoh.open(conf) as session:
            watch = _Watch(session, keys)
            assert watch.first_state.wait(30.0), "the realtime sim published no state"
            refused = calibrate(
                "--connect", endpoint, "--scenario", path, "--out", out,
                "--poses-file", unsafe_poses(tmp_path),
            )  # fmt: skip
            assert refused.returncode == 1
            assert "pose 2: below the floor" in refused.stderr
            with watch.lock:
                assert watch.commands == []  # not one command: the arm never moved
                q_seen = np.array(watch.q)
            assert len(q_seen) > 10
            assert float(np.max(np.abs(q_seen - q_seen[0]))) < 1e-6  # the arm is where it was

            token = session.liveliness().declare_token(keys.alive("controller"))
            busy = calibrate("--connect", endpoint, "--scenario", path, "--out", out)
            token.undeclare()  # type: ignore[no-untyped-call]
            assert busy.returncode == 1
            assert "the controller is running" in busy.stderr
            assert watch.commands == []
            assert not out.exists()

            ok = calibrate(
                "--connect", endpoint, "--scenario", path, "--out", out, "--poses", "4",
                "--max-tilt", "30", "--config", fast_config,
            )  # fmt: skip
            assert ok.returncode == 0, ok.stderr
            with watch.lock:
                qd = np.array([c.qd for c in watch.commands])
            assert len(qd) > 100
            assert np.max(np.abs(qd)) <= 1.0 + 1e-9  # the config's speed limit, kept
            assert not stack.done.is_set()
    check_against_truth(scenario, out, g_rel=0.01, r_m=1e-3)
    assert math.isfinite(json.loads(out.read_text())["tool"]["G"])

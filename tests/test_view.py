"""comanip view: a recording made by the recorder, shown with rerun into an .rrd file, read back
with rerun's own loader: the arm's joint transforms and the force entities are there. Without
rerun-sdk (the optional ``view`` extra) the command says which command installs it."""

from __future__ import annotations

import builtins
import json
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from comanip.services.recorder.mcap_writer import McapRecorder
from record_support import KEYS, state, wrench
from rrd_support import SavedRecording

from comanip.cli import main
from comanip.codec import encode
from comanip.keys import Sensor
from comanip.messages import JointVelocityCommand
from comanip.model import RobotModel
from comanip.tool import ToolDescription


def test_without_rerun_view_names_the_install_command(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    real_import = builtins.__import__

    def no_rerun(name: str, *args: Any, **kwargs: Any) -> Any:
        if name == "rerun" or name.startswith("rerun."):
            raise ImportError("no rerun here")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_rerun)
    assert main(["view", "--save", "x.rrd"]) == 2
    assert "pip install -e '.[view]'" in capsys.readouterr().err


def test_view_saves_the_arm_and_the_forces_of_a_recording(tmp_path: Path) -> None:
    pytest.importorskip("rerun", reason="rerun-sdk is the optional view extra")
    recording = tmp_path / "run.mcap"
    with McapRecorder(recording) as rec:
        for i in range(100):  # 0.8 s of states at 125 Hz, tool wrenches at 200 Hz
            rec.put(KEYS.robot_state, encode(state(i)))
            rec.put(KEYS.ft_wrench(Sensor.TOOL), encode(wrench(i)))
    out = tmp_path / "run.rrd"
    assert main(["view", str(recording), "--save", str(out), "--rate", "25"]) == 0
    loaded = SavedRecording(out)
    entities = loaded.entities
    for i in range(1, 7):
        assert f"/world/arm/joint_{i}" in entities
    for entity in ("/world/arm/links", "/world/force/estimated", "/world/normal/estimated"):
        assert entity in entities
    assert "/plots/f_c" in entities
    # Decimated to 25 a second of stamps: 0.8 s of states gives 20, not 100.
    rows = len(loaded.values("/world/arm/joint_1", "Transform3D:translation"))
    assert 18 <= rows <= 22, rows
    # The first state's joint 2 is where the services' model puts it (the UR5's shoulder).
    robot = RobotModel.from_urdf(ToolDescription.default())
    pin.forwardKinematics(robot.model, robot.data, np.asarray(state(0).q))
    first = loaded.values("/world/arm/joint_2", "Transform3D:translation")[0][0]
    np.testing.assert_allclose(first, robot.data.oMi[2].translation, atol=1e-6)


def test_live_view_of_a_stack_saves_what_crossed_zenoh(tmp_path: Path) -> None:
    pytest.importorskip("rerun", reason="rerun-sdk is the optional view extra")
    import msgpack
    import zenoh
    from comanip.services.runtime import make_config
    from record_support import Publisher
    from runtime_support import endpoint, free_tcp_port, listening_peer

    port = free_tcp_port()
    out = tmp_path / "live.rrd"
    region = {"type": "sphere", "centre": [0.5, 0.1, 0.2], "r_out": 0.1}
    safety = msgpack.packb({"robot": "ur5", "safety": {"region": region}})

    def answer(query: zenoh.Query) -> None:  # the safety service's config queryable
        query.reply(KEYS.config("safety"), safety)

    with zenoh.open(make_config(listening_peer(port))) as source, Publisher(source, 0.005):
        queryable = source.declare_queryable(KEYS.config("safety"), answer)
        options = ["--connect", endpoint(port), "--duration", "1.5"]
        assert main(["view", "--save", str(out), *options]) == 0
        queryable.undeclare()
    entities = SavedRecording(out).entities
    assert {"/world/arm/joint_6", "/world/force/estimated", "/world/region"} <= entities


def _run_folder(folder: Path) -> None:
    """The files a run leaves beside its run.mcap: the safety and controller settings (as the
    launcher writes them, only what differs from the defaults) and the scenario."""
    from comanip.scenario import Scenario
    from comanip.scenario_surface import Surface
    from comanip.scenario_toml import save_scenario

    folder.mkdir()
    region = {"type": "annulus", "centre": [0.49, 0.11, 0.2], "r_in": 0.03, "r_out": 0.09}
    safety = {"safety": {"region": region, "theta_r_deg": 10.0}}
    (folder / "safety.json").write_text(json.dumps(safety))
    (folder / "controller.json").write_text(json.dumps({"control": {"setpoint_N": 8.0}}))
    save_scenario(Scenario(surface=Surface(type="plane", angle_deg=10.0)), folder / "scenario.toml")


def test_view_draws_the_setup_and_the_loop_timing_of_a_run(tmp_path: Path) -> None:
    pytest.importorskip("rerun", reason="rerun-sdk is the optional view extra")
    folder = tmp_path / "run"
    _run_folder(folder)
    start = 1_000_000_000
    with McapRecorder(folder / "run.mcap") as rec:
        for i in range(100):  # a state every 8 ms; its command heard 3 ms after it
            received = start + i * 8_000_000
            rec.put(KEYS.robot_state, encode(state(i)), received)
            rec.put(KEYS.ft_wrench(Sensor.TOOL), encode(wrench(i)), received + 1_000_000)
            command = JointVelocityCommand(
                stamp=state(i).stamp, seq=i, qd=[0.0] * 6, state_stamp=state(i).stamp, state_seq=i
            )
            rec.put(KEYS.joint_velocity_cmd, encode(command), received + 3_000_000)
    out = tmp_path / "run.rrd"
    assert main(["view", str(folder / "run.mcap"), "--save", str(out), "--rate", "25"]) == 0
    loaded = SavedRecording(out)
    entities = loaded.entities
    for entity in ("/world/region", "/world/surface/0", "/world/cone", "/plots/f_d"):
        assert entity in entities
    assert {"/plots/timing/latency_ms", "/plots/timing/state_spacing_ms"} <= entities

    def values(entity: str) -> np.ndarray:
        return np.array([cell[0] for cell in loaded.values(entity, "Scalars:scalars")])

    np.testing.assert_allclose(values("/plots/f_d"), 8.0)
    latency = values("/plots/timing/latency_ms")
    assert len(latency) >= 18
    np.testing.assert_allclose(latency, 3.0, atol=1e-3)
    np.testing.assert_allclose(values("/plots/timing/state_spacing_ms"), 8.0, atol=1e-3)


def test_the_annulus_outline_lies_on_its_two_cylinders() -> None:
    from comanip.services.viewer.geometry import region_outline

    from comanip.scenario import Region

    centre = np.array([0.4, 0.1, 0.2])
    region = Region(type="annulus", centre=tuple(centre), r_in=0.03, r_out=0.09)
    points = np.concatenate(region_outline(region))
    rho = np.hypot(points[:, 0] - centre[0], points[:, 1] - centre[1])
    on_a_cylinder = np.isclose(rho, 0.03) | np.isclose(rho, 0.09)
    assert on_a_cylinder.all()
    box = Region(type="box", centre=(0.0, 0.0, 0.0), half_extents=(0.1, 0.2, 0.3))
    edges = region_outline(box)
    assert len(edges) == 12
    lengths = sorted(float(np.linalg.norm(b - a)) for a, b in edges)
    np.testing.assert_allclose(lengths, [0.2] * 4 + [0.4] * 4 + [0.6] * 4)


def test_the_cone_opens_at_theta_r_about_the_normal() -> None:
    from comanip.services.viewer.geometry import cone_outline

    apex, normal = np.array([0.5, 0.1, 0.2]), np.array([0.0, 0.6, 0.8])
    theta_r = np.radians(12.0)
    rim, *generators = cone_outline(apex, normal, theta_r)
    assert len(generators) == 4
    for strip in [rim, *(g[1:] for g in generators)]:
        d = strip - apex
        angle = np.arccos(d @ normal / np.linalg.norm(d, axis=1))
        np.testing.assert_allclose(angle, theta_r, atol=1e-9)
    (line,) = cone_outline(apex, normal, 0.0)
    np.testing.assert_allclose(np.cross(line[1] - line[0], normal), 0.0, atol=1e-12)


def test_loop_timing_keeps_the_largest_of_a_window() -> None:
    from comanip.services.viewer.timing import LoopTiming

    timing = LoopTiming()
    timing.on_state(0.008, 10.000)
    timing.on_state(0.008, 10.004)  # the same state resent: its first receive time counts
    timing.on_state(0.016, 10.010)
    assert timing.on_command(0.008, 10.003) == pytest.approx(0.003)
    assert timing.on_command(0.016, 10.012) == pytest.approx(0.002)
    assert timing.on_command(0.024, 10.020) is None  # no such state heard
    assert timing.take() == pytest.approx((0.003, 0.010))
    assert timing.take() == (None, None)


def test_the_stacks_own_settings_come_first_and_a_scenario_fills_the_rest(tmp_path: Path) -> None:
    import math

    from comanip.services.viewer.setup import setup_of_run_folder, setup_of_scenario

    from comanip.scenario import Region, Scenario, Task

    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "controller.json").write_text(json.dumps({"control": {"setpoint_N": 9.0}}))
    region = Region(type="sphere", centre=(0.5, 0.1, 0.2), r_out=0.1)
    task = Task(force_setpoint=7.0, theta_r_deg=5.0, region=region)
    scenario = Scenario(task=task)
    own = setup_of_run_folder(folder)
    assert own.setpoint_N == 9.0 and own.region is None and own.theta_r is None
    assert not own.is_empty()
    setup = own.over(setup_of_scenario(scenario, "the scenario"))
    assert setup.setpoint_N == 9.0  # the controller's, not the scenario's 7 N
    assert setup.region == region
    assert setup.theta_r == pytest.approx(math.radians(5.0))
    assert setup.surface == scenario.surface
    assert "not found" not in setup.describe()
    assert setup_of_run_folder(tmp_path).is_empty()


def test_view_refuses_a_scenario_it_cannot_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("rerun", reason="rerun-sdk is the optional view extra")
    missing = tmp_path / "nowhere.toml"
    assert main(["view", "--save", str(tmp_path / "x.rrd"), "--scenario", str(missing)]) == 1
    assert f"cannot read the scenario {missing}" in capsys.readouterr().err

"""comanip view: a recording made by the recorder, shown with rerun into an .rrd file, read back
with rerun's own loader: the arm's joint transforms and the force entities are there. Without
rerun-sdk (the optional ``view`` extra) the command says which command installs it."""

from __future__ import annotations

import builtins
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
    import zenoh
    from comanip.services.runtime import make_config
    from record_support import Publisher
    from runtime_support import endpoint, free_tcp_port, listening_peer

    port = free_tcp_port()
    out = tmp_path / "live.rrd"
    with zenoh.open(make_config(listening_peer(port))) as source, Publisher(source, 0.005):
        options = ["--connect", endpoint(port), "--duration", "1.5"]
        assert main(["view", "--save", str(out), *options]) == 0
    entities = SavedRecording(out).entities
    assert {"/world/arm/joint_6", "/world/force/estimated"} <= entities

"""sensor_io's ``main()`` with both sensors on Net F/T sources, over real UDP and real Zenoh.

Two fake boxes (``rdt_peer``) on 127.0.0.1 stream constant counts at 1 kHz; sensor_io runs in a
thread as a Zenoh peer of the test's session (loopback, multicast off), averages the records in
blocks of 5 (1 kHz box, 200 Hz sensor rate), compensates them with the parameter file and
answers the robot states the test publishes. The test checks the compensated wrenches against
:func:`comanip.compensation.compensate` of the boxes' readings, and the readings republished
on the raw keys. Waits are on received messages with timeouts.
"""

from __future__ import annotations

import json
import struct
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import zenoh
from comanip.services.runtime import make_config, wait_for_alive
from comanip.services.sensor_io.__main__ import SensorIOSettings
from comanip.services.sensor_io.config import SensorIOConfig
from comanip.services.sensor_io.netft import NetFTSettings
from comanip.services.sensor_io.sources import SourceSelection
from integration_support import TEST_SESSION, Recorder, ServiceThread, peer_mesh, stop_and_join
from rdt_peer import RdtPeer, record

from comanip.codec import encode
from comanip.compensation import compensate
from comanip.keys import Keys, Sensor
from comanip.message_fields import RobotMode, SafetyMode
from comanip.messages import CompensatedWrench, RawWrench, RobotState
from comanip.model import RobotModel
from comanip.tool import ToolDescription
from comanip.tool_params import ToolParams
from comanip.ur5 import Q_HOME

START_TIMEOUT = 20.0
"""Longest wait for sensor_io to be alive [s] (it builds its robot model: about 2 s)."""

ANSWER_TIMEOUT = 10.0
"""Longest wait for both sensors' answers to the published states [s]."""

TOLERANCE = 1e-9
"""Compensated wrench against the test's own computation [N, N·m]: the filter starts at rest on
its first sample and the input is constant, so only float rounding separates them."""

TOOL = ToolParams(
    G=3.9,
    r=np.array([0.0, 0.001, 0.07]),
    f0=np.array([0.8, -0.5, 1.2]),
    tau0=np.array([0.02, -0.01, 0.01]),
)
HANDLE = ToolParams.offsets_only(np.array([-0.6, 0.4, -0.9]), np.array([0.0, 0.02, 0.0]))

BOXES = {
    # sensor: (counts per N, counts per N·m, counts Fx..Tz)
    Sensor.TOOL: (
        1_000_000.0,
        1_000_000.0,
        [1_200_000, -3_400_000, 5_600_000, 50_000, -20_000, 10_000],
    ),
    Sensor.HANDLE: (500_000.0, 2_000_000.0, [1_000_000, -500_000, 250_000, 8_000, 4_000, -2_000]),
}

Q = Q_HOME + np.array([0.3, -0.2, 0.25, 0.1, -0.4, 0.2])


def state(k: int) -> RobotState:
    return RobotState(
        stamp=0.01 * k,
        seq=k,
        q=tuple(Q),
        qd=(0.0,) * 6,
        robot_mode=RobotMode.RUNNING,
        safety_mode=SafetyMode.NORMAL,
        period=0.008,
    )


def raw_of(sensor: Sensor) -> np.ndarray:
    cpf, cpt, counts = BOXES[sensor]
    return np.array([c / cpf for c in counts[:3]] + [c / cpt for c in counts[3:]])


def test_main_with_netft_sources_publishes_compensated_wrenches_of_the_udp_readings(
    tmp_path: Path,
) -> None:
    keys = Keys("netft_main")
    params_file = tmp_path / "params.json"
    params_file.write_text(json.dumps({"tool": TOOL.to_dict(), "handle": HANDLE.to_dict()}))
    mesh = peer_mesh(["sensor_io", TEST_SESSION])
    with ExitStack() as boxes:
        # Each box answers a start request with a stream of one record repeated, numbered on.
        peers = {
            sensor: boxes.enter_context(
                RdtPeer(lambda n, c=counts: [record(1, c)], repeat_last=True)
            )
            for sensor, (_, _, counts) in BOXES.items()
        }
        sources = {
            sensor.value: NetFTSettings(
                host="127.0.0.1",
                port=peers[sensor].port,
                counts_per_force=BOXES[sensor][0],
                counts_per_torque=BOXES[sensor][1],
                rate_hz=1000.0,
            )
            for sensor in Sensor
        }
        settings = SensorIOSettings(
            robot=keys.robot,
            zenoh=mesh["sensor_io"],
            sensors=SensorIOConfig(sensor_rate_hz=200.0),
            sources=SourceSelection(**sources),
            params_file=params_file,
        )
        service = ServiceThread("sensor_io", settings)
        recorder = Recorder()
        with zenoh.open(make_config(mesh[TEST_SESSION])) as session:
            for sensor in Sensor:
                recorder.subscribe(session, keys.ft_wrench(sensor), CompensatedWrench)
                recorder.subscribe(session, keys.ft_raw(sensor), RawWrench)
            service.start()
            assert wait_for_alive(session, keys, {"sensor_io"}, START_TIMEOUT) == {"sensor_io"}
            states = session.declare_publisher(keys.robot_state)
            published: set[float] = set()

            def answered(rec: Recorder) -> bool:
                return all(
                    any(m.msg.state_stamp in published for m in rec.received[keys.ft_wrench(s)])
                    and rec.received[keys.ft_raw(s)]
                    for s in Sensor
                )

            for k in range(int(ANSWER_TIMEOUT / 0.01)):
                msg = state(k)
                states.put(encode(msg))
                published.add(msg.stamp)
                if recorder.wait_for(answered, 0.01):
                    break
            states.undeclare()
            wrenches = {s: recorder.messages(keys.ft_wrench(s)) for s in Sensor}
            raws = {s: recorder.messages(keys.ft_raw(s)) for s in Sensor}
            recorder.close()
            assert stop_and_join([service], timeout=10.0) == []
        assert service.error is None
        for peer in peers.values():  # main() stopped each stream on its way out
            assert peer.wait_until(lambda got: got[-1] == rdt_request(0x0000), 5.0)

    kin = RobotModel.from_urdf(ToolDescription.default()).forward(Q)
    rotations = {Sensor.HANDLE: kin.T_world_S1[:3, :3], Sensor.TOOL: kin.T_world_S2[:3, :3]}
    for sensor, params in ((Sensor.TOOL, TOOL), (Sensor.HANDLE, HANDLE)):
        assert wrenches[sensor], f"no compensated wrench of {sensor}"
        last = wrenches[sensor][-1].msg
        R = rotations[sensor]
        expected = compensate(raw_of(sensor), R, params)
        np.testing.assert_allclose(last.array("wrench_sensor"), expected, rtol=0, atol=TOLERANCE)
        world = np.concatenate([R @ expected[:3], R @ expected[3:]])
        np.testing.assert_allclose(last.array("wrench_world"), world, rtol=0, atol=TOLERANCE)
        assert not last.saturated
        # The box's readings, republished: the mean of 5 equal records is that record, exactly.
        assert raws[sensor], f"no raw reading of {sensor} republished"
        assert all(m.msg.wrench == tuple(raw_of(sensor)) for m in raws[sensor])
        assert all(m.msg.sensor == sensor for m in raws[sensor])
        assert peers[sensor].received[0] == rdt_request(0x0002)


def rdt_request(command: int) -> bytes:
    return struct.pack(">HHI", 0x1234, command, 0)

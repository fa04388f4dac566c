"""An experiment's run.mcap: written beside signals.csv by the runner's own subscriber, it holds
every key of the lockstep run; sensor_io re-run offline on its raw wrenches and robot states
reproduces the compensated wrenches sensor_io published."""

from __future__ import annotations

import numpy as np
import pytest
from comanip.services.experiments.runner import RUN_MCAP, RunResult, run_scenario
from comanip.services.lab.json_files import write_json
from comanip.services.lab.scenario_io import default_scenario
from comanip.services.recorder.mcap_reader import Recording, read_recording
from comanip.services.recorder.offline import rerun_sensor_io, sensor_io_from_run
from integration_support import perfect_calibration
from mcap.reader import make_reader

from comanip.codec import decode
from comanip.keys import Keys, Sensor, Service
from comanip.messages import CompensatedWrench, RobotState

KEYS = Keys()


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[RunResult, Recording]:
    """A 4 s lockstep contact run through the five processes, with a perfect calibration's
    parameters (no calibration run: a few seconds, not a minute). Long enough in wall time for
    every service's fault status, published twice a second, to fall inside the recording: the
    runner subscribes once the stack is up, and a 1.5 s run of the compiled sim could end
    within half a second of that (seen under load)."""
    workdir = tmp_path_factory.mktemp("run")
    scenario = default_scenario("contact").model_copy(update={"duration_s": 4.0})
    params = workdir / "params.json"
    write_json(params, perfect_calibration(scenario))
    result = run_scenario(scenario, workdir, timeout_s=120.0, params_file=params)
    return result, read_recording(workdir / RUN_MCAP)


def test_the_run_is_recorded_key_by_key(run: tuple[RunResult, Recording]) -> None:
    result, recording = run
    with (result.workdir / RUN_MCAP).open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics is not None
    topics = {c.topic for c in summary.channels.values()}
    expected = {
        KEYS.robot_state,
        *(KEYS.ft_raw(s) for s in Sensor),
        *(KEYS.ft_wrench(s) for s in Sensor),
        KEYS.safety_command,
        KEYS.joint_velocity_cmd,
        KEYS.sim_truth,
        KEYS.sim_status,
        *(KEYS.fault(s) for s in (Service.SIM, Service.SENSOR_IO, Service.CONTROLLER)),
    }
    assert expected <= topics, expected - topics
    assert len(topics) == len(summary.channels)  # one channel a key
    # The states in the file are the run's ticks, the same as signals.csv's.
    # (The sim sends a state again, same stamp and a new seq, when its tick goes unanswered,
    # as the first one may at start-up; the runner keeps one state a stamp.)
    recorded = [m for m in recording.messages if m.key == KEYS.robot_state]
    states = [decode(m.payload, RobotState) for m in recorded]
    assert [s.seq for s in states] == list(range(len(states)))
    by_stamp = {s.stamp: s for s in states}
    rec = result.recording
    ticks = [by_stamp[t] for t in rec.column("t")]
    # Every state the sim waited an answer for is a row; its last ("done" follows) is not.
    assert len(ticks) == result.ticks == len(states) - 1
    np.testing.assert_array_equal([s.q for s in ticks], rec.column("q"))
    np.testing.assert_array_equal([s.qd for s in ticks], rec.column("qd"))
    counts = summary.statistics.channel_message_counts
    by_topic = {c.topic: counts.get(i, 0) for i, c in summary.channels.items()}
    assert by_topic[KEYS.joint_velocity_cmd] >= result.ticks  # one command a tick
    assert by_topic[KEYS.sim_truth] == result.ticks + 1


def test_sensor_io_rerun_on_the_recording_reproduces_its_wrenches(
    run: tuple[RunResult, Recording],
) -> None:
    result, recording = run
    config, params = sensor_io_from_run(result.workdir)
    rerun = rerun_sensor_io(recording.messages, config, params)
    for sensor in Sensor:
        published = [
            decode(m.payload, CompensatedWrench)
            for m in recording.messages
            if m.key == KEYS.ft_wrench(sensor)
        ]
        again = [w for w in rerun if w.sensor == sensor]
        # The answer to the state after the last tick may come after the recorder stopped.
        assert len(published) > 100 and len(again) - len(published) in (0, 1)
        assert again[: len(published)] == published  # every field, bit for bit
    # Another filter cut-off gives other wrenches from the same readings.
    slower = config.model_copy(update={"filter_cutoff_hz": 1.0})
    tool = [w for w in rerun_sensor_io(recording.messages, slower, params) if w.sensor == "tool"]
    published_tool = [w for w in rerun if w.sensor == "tool"]
    assert tool[-1].wrench_world != published_tool[-1].wrench_world

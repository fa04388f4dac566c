"""comanip record: messages that crossed a real Zenoh session, written to MCAP, read back with
mcap's own reader and compared field by field; the command's clean stop (SIGTERM) and what a
SIGKILL loses."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import msgpack
import pytest
import zenoh
from comanip.services.recorder.catalogue import model_for_key, schema_bytes
from comanip.services.recorder.mcap_reader import RecordingError, read_recording
from comanip.services.recorder.mcap_writer import DEFAULT_FLUSH_INTERVAL_S, McapRecorder
from comanip.services.runtime import make_config
from comanip.services.sim.control import SimRun, SimStatus
from comanip.services.sim.truth import SimTruth
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import NonSeekingReader, make_reader
from record_support import FOREIGN_KEY, KEYS, MAKERS, Publisher
from runtime_support import client_of, endpoint, free_tcp_port, listening_peer

from comanip.cli import main
from comanip.codec import decode
from comanip.keys import Sensor, Service
from comanip.messages import (
    CompensatedWrench,
    FaultStatus,
    JointVelocityCommand,
    RawWrench,
    RobotState,
    SafetyCommand,
)

#: Most messages at the start of a run that may go unrecorded while the subscription reaches
#: the publisher (Zenoh drops what is published before it knows of a subscriber).
STARTUP_LOSS = 30


def test_every_key_of_the_interface_table_has_its_message_class() -> None:
    table = {
        KEYS.robot_state: RobotState,
        KEYS.ft_raw(Sensor.HANDLE): RawWrench,
        KEYS.ft_raw(Sensor.TOOL): RawWrench,
        KEYS.ft_wrench(Sensor.HANDLE): CompensatedWrench,
        KEYS.ft_wrench(Sensor.TOOL): CompensatedWrench,
        KEYS.safety_command: SafetyCommand,
        KEYS.joint_velocity_cmd: JointVelocityCommand,
        KEYS.joint_velocity_sent: JointVelocityCommand,
        KEYS.sim_truth: SimTruth,
        KEYS.sim_run: SimRun,
        KEYS.sim_status: SimStatus,
        **{KEYS.fault(s): FaultStatus for s in Service},
    }
    assert {key: model_for_key(key) for key in table} == table
    assert model_for_key("comanip/arm2/robot/state") is RobotState
    for unknown in (FOREIGN_KEY, "comanip/ur5/ft/wrist/raw", "other/ur5/robot/state", "comanip"):
        assert model_for_key(unknown) is None


def _wait_until_quiet(rec: McapRecorder, quiet_s: float = 0.2, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    last, since = rec.counts(), time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.02)
        now = rec.counts()
        if now != last:
            last, since = now, time.monotonic()
        elif time.monotonic() - since > quiet_s:
            return


def _messages(stream: BinaryIO, complete: bool) -> Iterator[tuple[Any, Any, Any]]:
    """A complete file through the plain (seeking) reader; a cut one through the stream reader
    up to where it ends (the seeking reader needs the footer it lacks)."""
    if complete:
        yield from make_reader(stream).iter_messages(log_time_order=False)
        return
    with pytest.raises(McapError):
        make_reader(stream).get_summary()  # no footer at the end
    stream.seek(0)
    try:
        yield from NonSeekingReader(stream).iter_messages(log_time_order=False)
    except EndOfFile:
        return


def _check_file_against_publisher(
    path: Path, rounds: int, complete: bool = True, startup_loss: int = STARTUP_LOSS
) -> dict[str, int]:
    """Every message of the file is the one the publisher sent with that seq, none is missing
    between a key's first recorded one and its last; returns the first index of each key."""
    per_key: dict[str, list[tuple[int, int, bytes]]] = {}
    log_times: list[int] = []
    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary() if complete else None
        if complete:
            assert summary is not None
        stream.seek(0)
        for schema, channel, message in _messages(stream, complete):
            model = model_for_key(channel.topic)
            assert channel.message_encoding == "msgpack"
            if model is None:
                assert schema is None
            else:
                assert schema is not None and schema.encoding == "jsonschema"
                assert schema.name == f"comanip.{model.__name__}"
                assert json.loads(schema.data) == model.model_json_schema()
            per_key.setdefault(channel.topic, []).append(
                (message.publish_time, message.sequence, message.data)
            )
            log_times.append(message.log_time)
    assert log_times == sorted(log_times), "log times go back"
    assert set(per_key) == {*MAKERS, FOREIGN_KEY}
    firsts = {}
    for key, rows in per_key.items():
        if key == FOREIGN_KEY:
            firsts[key] = int(rows[0][2].split()[1])
            indices = range(firsts[key], firsts[key] + len(rows))
            assert [r[2] for r in rows] == [f"note {i}".encode() for i in indices]
            continue
        first = rows[0][1]
        firsts[key] = first
        assert first < startup_loss
        for offset, (publish_time, sequence, data) in enumerate(rows):
            expected = MAKERS[key](first + offset)
            got = decode(data, type(expected))
            assert got == expected  # every field, as sent
            assert sequence == expected.seq
            assert publish_time == round(expected.stamp * 1e9)
        if complete:
            assert first + len(rows) == rounds, key
        else:
            assert first + len(rows) <= rounds, key
    if complete and summary is not None:
        assert summary.statistics is not None
        assert summary.statistics.message_count == sum(len(r) for r in per_key.values())
    return {k: len(v) for k, v in per_key.items()}


def test_a_recording_holds_every_message_as_sent_with_schema_and_stamps(tmp_path: Path) -> None:
    port = free_tcp_port()
    path = tmp_path / "run.mcap"
    with (
        zenoh.open(make_config(listening_peer(port))) as source,
        zenoh.open(make_config(client_of(port))) as listener,
    ):
        t_before = time.time_ns()
        with McapRecorder(path, {"robot": "ur5"}) as rec:
            rec.subscribe(listener, [f"{KEYS.prefix}/**", KEYS.robot_state])  # overlapping
            with Publisher(source, period_s=0.004) as publisher:
                time.sleep(0.6)
            _wait_until_quiet(rec)
        t_after = time.time_ns()
    counts = _check_file_against_publisher(path, publisher.rounds)
    assert min(counts.values()) > 50
    recording = read_recording(path)
    assert recording.metadata["comanip"] == {"robot": "ur5"}
    assert t_before <= recording.messages[0].log_time <= recording.messages[-1].log_time <= t_after
    assert recording.schemas[KEYS.robot_state] == "comanip.RobotState"
    assert schema_bytes(RobotState) == schema_bytes(RobotState)


def _start_record(out: Path, port: int) -> subprocess.Popen[str]:
    options = ["--connect", endpoint(port), "--keys", f"{KEYS.prefix}/**", "comanip/nobody/**"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "comanip.cli", "record", "--out", str(out), *options],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()  # printed once subscribed
    assert "recording" in line, line + proc.stderr.read() if proc.stderr else ""
    return proc


def test_record_command_stops_cleanly_on_sigterm(tmp_path: Path) -> None:
    port = free_tcp_port()
    out = tmp_path / "term.mcap"
    with zenoh.open(make_config(listening_peer(port))) as source:
        proc = _start_record(out, port)
        try:
            with Publisher(source, period_s=0.005) as publisher:
                time.sleep(1.0)
            time.sleep(0.3)  # the last round reaches the recorder
            proc.send_signal(signal.SIGTERM)
            stdout, stderr = proc.communicate(timeout=20)
        finally:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert "'comanip/nobody/**' matched no key" in stderr
    # The command's subscription reaches the publisher a moment after it says "recording":
    # what matters is that nothing is missing from its first message on.
    counts = _check_file_against_publisher(out, publisher.rounds, startup_loss=publisher.rounds)
    assert f"{counts[KEYS.robot_state]}  {KEYS.robot_state}" in stdout


def test_a_killed_recorder_leaves_all_but_its_last_flush_interval(tmp_path: Path) -> None:
    """SIGKILL: no summary, no footer. The plain reader cannot seek it, ours refuses it with the
    offset; salvaged, it holds every message up to the last flush before the kill (what is lost:
    at most DEFAULT_FLUSH_INTERVAL_S of messages, and the summary)."""
    port = free_tcp_port()
    out = tmp_path / "killed.mcap"
    with zenoh.open(make_config(listening_peer(port))) as source:
        proc = _start_record(out, port)
        try:
            with Publisher(source, period_s=0.005) as publisher:
                time.sleep(1.5)
                proc.kill()
                killed_at = time.monotonic()
                proc.wait(10)
        finally:
            proc.kill()
    with pytest.raises(RecordingError, match=r"at byte \d+: .*truncated") as refused:
        read_recording(out)
    assert refused.value.offset > 8
    salvaged = read_recording(out, salvage=True)
    assert not salvaged.complete
    counts = _check_file_against_publisher(
        out, publisher.rounds, complete=False, startup_loss=publisher.rounds
    )
    # Rounds sent more than a flush interval (+ 0.2 s for delivery and scheduling) before the
    # kill are all in the file.
    settled = sum(t < killed_at - DEFAULT_FLUSH_INTERVAL_S - 0.2 for t in publisher.sent_at)
    states = [m for m in salvaged.messages if m.key == KEYS.robot_state]
    last_seq = msgpack.unpackb(states[-1].payload)["seq"]
    assert last_seq + 1 >= settled, (last_seq, settled, counts)


def test_record_of_a_stack_that_is_not_there_names_the_router(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "none.mcap"
    where = endpoint(free_tcp_port())  # nobody listens there
    assert main(["record", "--out", str(out), "--connect", where]) == 1
    assert f"cannot join the router at {where}" in capsys.readouterr().err
    assert not out.exists()

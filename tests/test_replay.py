"""comanip replay: a recording republished over a real Zenoh session, its counts, payloads and
timing checked against the recorded log times; bad files and patterns refused, nothing sent."""

from __future__ import annotations

import random
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import zenoh
from comanip.services.recorder.mcap_reader import read_recording
from comanip.services.recorder.mcap_writer import McapRecorder
from comanip.services.recorder.replay import replay
from comanip.services.runtime import make_config
from record_support import KEYS, raw, state
from runtime_support import client_of, endpoint, free_tcp_port, listening_peer

from comanip.cli import main
from comanip.codec import encode
from comanip.keys import Sensor

RAW_KEY = KEYS.ft_raw(Sensor.TOOL)

#: Timing bounds of a replayed message against its schedule. The replay sleeps to within 1 ms
#: of each due time and polls; alone, it is late by 0.1 ms (p50) and 1-2 ms (p99). On this
#: shared 2-core machine (load 5-12 from other runs, measured) the scheduler adds 3-20 ms now
#: and then, to the replay and to the listener in this same process, so: p50 within 2 ms, p99
#: within 40 ms (five robot periods). The issue's bar is the median spacing within 10 % of the
#: recorded one, checked at speed 1; at speed 2 (2.5 ms between raw wrenches, less than those
#: hiccups) late messages bunch, so there the whole span is checked (within 5 %).
P50_ERROR_S = 0.002
P99_ERROR_S = 0.040


def write_recording(path: Path, seconds: float = 1.0) -> None:
    """States at 125 Hz and raw wrenches at 200 Hz with ±1 ms of jitter in their receive times,
    as a recorder would have written them (receive times given, not taken)."""
    rng = random.Random(7)
    t0 = time.monotonic_ns()
    rows = [(KEYS.robot_state, encode(state(i)), 8e-3 * i) for i in range(int(seconds * 125))]
    rows += [(RAW_KEY, encode(raw(i)), 5e-3 * i) for i in range(int(seconds * 200))]
    with McapRecorder(path) as rec:
        for key, payload, t in sorted(rows, key=lambda row: row[2]):
            jitter = rng.uniform(-1e-3, 1e-3) if t > 0 else 0.0
            rec.put(key, payload, t0 + round((t + jitter) * 1e9) + 2_000_000)


class Listener:
    """A client session's subscriber of every key, with each sample's arrival time."""

    def __init__(self, session: zenoh.Session) -> None:
        self.got: dict[str, list[tuple[float, bytes]]] = defaultdict(list)
        self.lock = threading.Lock()
        self.ready = threading.Event()
        self.sub = session.declare_subscriber(f"{KEYS.prefix}/**", self.on_sample)

    def on_sample(self, sample: zenoh.Sample) -> None:
        t = time.monotonic()
        key = str(sample.key_expr)
        if key.endswith("/probe"):
            self.ready.set()
            return
        with self.lock:
            self.got[key].append((t, sample.payload.to_bytes()))

    def wait_ready(self, session: zenoh.Session) -> None:
        """Publish probes from ``session`` until one arrives: the subscription is in place."""
        for _ in range(100):
            session.put(f"{KEYS.prefix}/probe", b"")
            if self.ready.wait(0.05):
                return
        raise AssertionError("the listener never heard a probe")


@pytest.mark.parametrize("speed", [1.0, 2.0])
def test_replay_keeps_counts_payloads_and_spacing(tmp_path: Path, speed: float) -> None:
    path = tmp_path / "run.mcap"
    write_recording(path)
    recording = read_recording(path)
    port = free_tcp_port()
    with (
        zenoh.open(make_config(listening_peer(port))) as source,
        zenoh.open(make_config(client_of(port))) as sink,
    ):
        listener = Listener(sink)
        listener.wait_ready(source)
        stats = replay(source, recording.messages, speed=speed)
        time.sleep(0.2)  # the last messages reach the listener
    first_arrival = min(rows[0][0] for rows in listener.got.values())
    t0_log = recording.messages[0].log_time
    errors = []
    for key in (KEYS.robot_state, RAW_KEY):
        recorded = [m for m in recording.messages if m.key == key]
        arrived = listener.got[key]
        assert stats.sent[key] == len(recorded) == len(arrived)
        assert [p for _, p in arrived] == [m.payload for m in recorded]
        log_s = np.array([m.log_time - t0_log for m in recorded]) * 1e-9 / speed
        arrival_s = np.array([t for t, _ in arrived]) - first_arrival
        errors.extend(arrival_s - log_s)
        if speed == 1.0:
            recorded_gap = np.median(np.diff(log_s))
            assert np.median(np.diff(arrival_s)) == pytest.approx(recorded_gap, rel=0.10), key
        span = arrival_s[-1] - arrival_s[0]
        assert span == pytest.approx(log_s[-1] - log_s[0], rel=0.05), key
    # Arrival against schedule, the first message's transport delay taken out.
    errors_abs = np.abs(np.array(errors) - np.median(errors))
    p50, p99 = np.percentile(errors_abs, [50, 99])
    print(f"speed {speed}: |error| p50 {p50 * 1e3:.2f} ms, p99 {p99 * 1e3:.2f} ms")
    assert p50 < P50_ERROR_S and p99 < P99_ERROR_S
    assert np.percentile(stats.lateness_s, 99) < P99_ERROR_S


def _replay_cli(*args: str | Path) -> tuple[int, dict[str, list[tuple[float, bytes]]]]:
    """``comanip replay ARGS --connect`` a listening peer; what its listener heard."""
    port = free_tcp_port()
    with (
        zenoh.open(make_config(listening_peer(port))) as hub,
        zenoh.open(make_config(client_of(port))) as other,
    ):
        listener = Listener(hub)
        listener.wait_ready(other)
        code = main(["replay", *map(str, args), "--connect", endpoint(port)])
        time.sleep(0.2)
    return code, dict(listener.got)


def test_replay_command_publishes_only_the_selected_keys(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "run.mcap"
    write_recording(path, seconds=0.3)
    code, got = _replay_cli(path, "--keys", "comanip/*/robot/**", "--speed", "3")
    assert code == 0
    assert set(got) == {KEYS.robot_state}
    assert len(got[KEYS.robot_state]) == int(0.3 * 125)
    assert "p99" in capsys.readouterr().out


def test_a_pattern_that_matches_nothing_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "run.mcap"
    write_recording(path, seconds=0.1)
    code, got = _replay_cli(path, "--keys", KEYS.robot_state, "comanip/ur5/nothing/**")
    assert code == 1 and not got
    err = capsys.readouterr().err
    assert "'comanip/ur5/nothing/**' matched no key" in err and RAW_KEY in err


def test_truncated_and_corrupted_files_are_refused_with_the_offset(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = tmp_path / "good.mcap"
    write_recording(good, seconds=0.5)
    data = good.read_bytes()
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(data[: len(data) // 2])
    corrupted = tmp_path / "corrupted.mcap"
    broken = bytearray(data)
    middle = len(data) // 3  # inside the first chunk's compressed data
    broken[middle : middle + 16] = bytes(16)
    corrupted.write_bytes(bytes(broken))
    not_mcap = tmp_path / "notes.mcap"
    not_mcap.write_text("hello")
    for path, reason in (
        (truncated, f"at byte {len(data) // 2}: the file ends"),
        (corrupted, "at byte "),
        (not_mcap, "at byte 0: not an MCAP file"),
        (tmp_path / "missing.mcap", "at byte 0: No such file"),
    ):
        code, got = _replay_cli(path)
        err = capsys.readouterr().err
        assert code == 1 and not got, path
        assert "refused, nothing published" in err and reason in err, err
    code, got = _replay_cli(truncated, "--salvage", "--speed", "4")
    assert code == 0 and got
    assert "salvaged, reading stopped at byte" in capsys.readouterr().err

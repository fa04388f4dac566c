"""Bad input on every key never reaches a command and never crashes a service.

A realtime stack (the four services' ``main()`` in threads, Zenoh peers on loopback; or the
composed deployment in one thread) runs the guiding scenario: the simulated hand drags the
arm. Meanwhile a hostile peer floods every key the services read, each key alone at more than
10× the robot rate, then all keys at once:

* payloads that must be dropped: NaN and ±inf in vectors, wrong shapes, wrong types, unknown
  fields, a wrong schema version, random bytes, truncated msgpack, oversized payloads;
* valid-looking but extreme messages on the inputs of the control law (wrenches of 1e9 N, a
  safety command with a huge reference velocity), which decode and must still end in commands
  within the joint speed limit.

Checked: every joint-velocity command the controller sends is finite with |q̇ᵢ| ≤ q̇_max; every
robot state the sim sends is finite; every service is still alive and none raised. (Valid
*commands* from a stranger are the secure profile's job, tests/test_security.py.)
"""

from __future__ import annotations

import math
import random
import time
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import pytest
import zenoh
from comanip.services.controller.core import ControllerConfig
from comanip.services.lab.scenario_io import default_scenario
from comanip.services.runtime import AliveWatcher, make_config
from comanip.services.sim.control import SimRun
from integration_support import (
    SERVICES,
    TEST_SESSION,
    Recorder,
    peer_mesh,
    running_services,
    stack_settings,
)

from comanip.codec import MAX_PAYLOAD_BYTES, encode
from comanip.keys import Keys, Sensor
from comanip.messages import JointVelocityCommand, RobotState

QD_MAX = ControllerConfig().qd_max
FLOOD_S = 2.0  # [s] of flooding
START_TIMEOUT = 20.0
NAN, INF = math.nan, math.inf


def _state(**change: Any) -> dict[str, Any]:
    base: dict[str, Any] = {
        "schema_version": 1,
        "stamp": 1.0,
        "seq": 10**9,
        "q": [0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
        "qd": [0.0] * 6,
        "robot_mode": 7,
        "safety_mode": 1,
        "period": 0.008,
    }
    return {**base, **change}


def _wrench(sensor: str, **change: Any) -> dict[str, Any]:
    base: dict[str, Any] = {
        "schema_version": 1,
        "stamp": 1.0,
        "seq": 10**9,
        "sensor": sensor,
        "wrench_sensor": [0.0, 0.0, -6.0, 0.0, 0.0, 0.0],
        "wrench_world": [0.0, 0.0, 6.0, 0.0, 0.0, 0.0],
        "wrench_world_rate": [0.0] * 6,
        "in_contact": sensor == "tool",
        "normal": [0.0, 0.0, 1.0] if sensor == "tool" else None,
        "saturated": False,
        "state_stamp": 1.0,
    }
    return {**base, **change}


def _garbage(rng: random.Random) -> list[bytes]:
    """Payloads no decoder may accept, whatever the key."""
    return [
        bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 64))),
        msgpack.packb(_state())[:-3],  # truncated
        b"\x00" * (MAX_PAYLOAD_BYTES + 1),  # oversized
        msgpack.packb([1.0, 2.0, 3.0]),  # not a map
        msgpack.packb({"schema_version": 99}),
    ]


def _hostile(keys: Keys, rng: random.Random) -> dict[str, list[bytes]]:
    """Per key, the payloads of one round of the flood."""
    pack = msgpack.packb
    state_bad = [
        pack(_state(q=[NAN] * 6)),
        pack(_state(qd=[INF, 0, 0, 0, 0, 0])),
        pack(_state(q=[0.0] * 5)),
        pack(_state(period=-1.0)),
        pack(_state(robot_mode="running")),
        pack(_state(extra=1)),
    ]
    payloads: dict[str, list[bytes]] = {keys.robot_state: state_bad}
    for sensor in Sensor:
        raw_bad = [
            pack({**_state(), "sensor": sensor.value, "wrench": [NAN] * 6}),
            pack({"schema_version": 1, "stamp": 1.0, "seq": 1, "sensor": sensor.value,
                  "wrench": [-INF] * 6, "saturated": False}),
        ]  # fmt: skip
        payloads[keys.ft_raw(sensor)] = raw_bad
        payloads[keys.ft_wrench(sensor)] = [
            pack(_wrench(sensor.value, wrench_world=[NAN] * 6)),
            pack(_wrench(sensor.value, normal=[0.0, 0.0, 5.0])),
            pack(_wrench(sensor.value, wrench_world=[1e9, -1e9, 1e9, 1e9, 1e9, -1e9])),
            pack(_wrench(sensor.value, wrench_world_rate=[1e12] * 6)),
        ]
    payloads[keys.safety_command] = [
        pack({"schema_version": 1, "stamp": 1.0, "seq": 10**9, "W": [2.0] * 6,
              "ydot_r": [0.0] * 6, "faults": [], "state_stamp": 1.0}),
        pack({"schema_version": 1, "stamp": 1.0, "seq": 10**9, "W": [0.0] * 6,
              "ydot_r": [1e6] * 6, "faults": [], "state_stamp": 1.0}),
    ]  # fmt: skip
    payloads[keys.joint_velocity_cmd] = [
        pack({"schema_version": 1, "stamp": 1.0, "seq": 1, "qd": [NAN] * 6, "state_stamp": 0.0,
              "state_seq": 0}),
        pack({"schema_version": 1, "stamp": 1.0, "seq": 1, "qd": [1.0] * 7, "state_stamp": 0.0,
              "state_seq": 0}),
    ]  # fmt: skip
    for key in payloads:
        payloads[key] = payloads[key] + _garbage(rng)
    return payloads


@pytest.mark.parametrize("deployment", ["processes", "composed"])
def test_a_flood_of_bad_payloads_on_every_key_never_reaches_a_command(
    tmp_path: Path, deployment: str
) -> None:
    keys = Keys("hostile")
    scenario = default_scenario("guiding")
    period = 1.0 / scenario.robot_rate_hz
    run_s = 30.0
    mesh = peer_mesh([*SERVICES, TEST_SESSION])
    settings = stack_settings(
        scenario, tmp_path, mode="realtime", robot=keys.robot, zenoh_settings=mesh,
        overrides={"sim": {"duration_s": run_s}},
    )  # fmt: skip
    rng = random.Random(20170449)
    payloads = _hostile(keys, rng)
    sent = 0
    rates: dict[str, float] = {}
    with zenoh.open(make_config(mesh[TEST_SESSION])) as session:
        rec = Recorder()
        rec.subscribe(session, keys.robot_state, RobotState)
        rec.subscribe(session, keys.joint_velocity_cmd, JointVelocityCommand)
        publishers = {key: session.declare_publisher(key) for key in payloads}
        with (
            AliveWatcher(session, keys) as watcher,
            running_services(settings, deployment) as threads,
        ):
            assert watcher.wait_alive(SERVICES, START_TIMEOUT) == set(SERVICES)
            session.put(keys.sim_run, encode(SimRun(stamp=0.0, seq=0, duration_s=run_s)))
            assert rec.wait_for(lambda r: len(r.received[keys.robot_state]) > 250, 20.0)
            # Key by key, as fast as this process can put (asserted: at least 10x the robot
            # rate on each), then all keys at once for as long again.
            for key, options in payloads.items():
                n, t0 = 0, time.monotonic()
                while time.monotonic() - t0 < FLOOD_S / len(payloads):
                    publishers[key].put(options[n % len(options)])
                    n += 1
                rates[key] = n / (time.monotonic() - t0)
                sent += n
            end = time.monotonic() + FLOOD_S
            k = 0
            while time.monotonic() < end:
                for key, options in payloads.items():
                    publishers[key].put(options[k % len(options)])
                    sent += 1
                k += 1
            # The stack still runs: more states arrive after the flood.
            n_after = len(rec.received[keys.robot_state])
            assert rec.wait_for(lambda r: len(r.received[keys.robot_state]) > n_after + 50, 10.0)
            alive_now = watcher.alive
            crashed = {n: repr(t.error) for n, t in threads.items() if t.error or not t.is_alive()}
        rec.close()
        for publisher in publishers.values():
            publisher.undeclare()  # type: ignore[no-untyped-call]
    per_key_hz = min(rates.values())
    assert per_key_hz >= 10.0 / period, f"the flood reached only {rates} per key"
    assert not crashed, crashed
    assert alive_now >= set(SERVICES), alive_now
    commands = rec.messages(keys.joint_velocity_cmd)
    states = rec.messages(keys.robot_state)
    assert commands and states
    qd = np.array([c.msg.qd for c in commands])
    assert np.all(np.isfinite(qd))
    assert float(np.max(np.abs(qd))) <= QD_MAX + 1e-9, float(np.max(np.abs(qd)))
    assert np.all(np.isfinite(np.array([s.msg.q for s in states])))
    print(
        f"\nflood: {sent} hostile payloads on {len(payloads)} keys (at least {per_key_hz:.0f}/s "
        f"on each key alone, then all at once); {len(commands)} commands, "
        f"max |qd| {float(np.max(np.abs(qd))):.3f} rad/s (limit {QD_MAX})"
    )

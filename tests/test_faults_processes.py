"""Faults latch: SIGKILL and SIGSTOP of each service during sliding contact in realtime.

One realtime stack (router + four services as OS processes, 125 Hz) runs experiment 4's scenario:
the operator drags the tool back and forth on the inclined plane. For each service in turn, the
test kills it (SIGKILL) or freezes it (SIGSTOP), and checks on the robot states the sim publishes:

* the arm comes to rest (every |q̇| < ``REST_QD``) within 3 robot periods plus the deceleration
  from its speed at the fault at the 2 rad/s² acceleration limit, plus ``SLACK_PERIODS`` for
  this shared 2-core machine (the figure of every trial is printed);
* it stays at rest after the service is back (restarted, or SIGCONT after ``STOPPED_S``), for
  ``HOLD_S``, while the operator still pulls on the handle (an input lost for more than
  0.1 s latches a fault; a shorter gap only holds);
* a reset (``comanip reset``'s query) puts it back in motion.

The sim itself is the arm: frozen with SIGSTOP it stops in simulated time; killed, it is
restarted and must not move until the reset. Waits are on the states' stamps and on liveliness.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import pytest
import zenoh
from comanip.services.commands import reset as reset_command
from comanip.services.experiments.runner import service_settings
from comanip.services.experiments.stacks import free_endpoint
from comanip.services.lab.scenario_io import default_scenario
from comanip.services.runtime import AliveWatcher, Launcher, ZenohSettings, make_config
from fault_support import (
    RATE_HZ,
    REST_QD,
    WAIT_S,
    States,
    moving,
    reset_until_moving,
    rest_bound,
)
from fault_support import at_rest as _at_rest
from integration_support import perfect_calibration

from comanip.codec import decode
from comanip.keys import Keys
from comanip.messages import FaultStatus
from comanip.scenario_toml import save_scenario

SERVICES = ["sim", "sensor_io", "safety", "controller"]
HOLD_S = 1.0  # how long the arm must stay at rest once the service is back [s]
STOPPED_S = 0.4  # how long a SIGSTOPped service stays stopped: > the 0.1 s loss latch [s]


def _reset(endpoint: str, robot: str) -> int:
    import argparse

    args = argparse.Namespace(connect=endpoint, robot=robot, zenoh_config=None, timeout=2.0)
    return reset_command.run(args)


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    workdir = tmp_path_factory.mktemp("faults")
    scenario = default_scenario("multi").model_copy(
        update={"duration_s": 600.0, "robot_rate_hz": RATE_HZ}
    )
    scenario_file = workdir / "scenario.toml"
    save_scenario(scenario, scenario_file)
    endpoint = free_endpoint()
    params = workdir / "params.json"
    params.write_text(json.dumps(perfect_calibration(scenario)))
    settings = service_settings(scenario, params)
    settings["sim"] = {"duration_s": 600.0}
    robot = "faults"
    with Launcher(
        SERVICES,
        workdir=workdir / "stack",
        mode="realtime",
        robot=robot,
        robot_rate_hz=RATE_HZ,
        scenario_path=scenario_file,
        settings=settings,
        router="python",
        listen=endpoint,
        keep_going=True,
    ) as launcher:
        conf = make_config(ZenohSettings(mode="client", connect=(endpoint,)))
        with zenoh.open(conf) as session:
            states = States()
            keys = Keys(robot)
            subscriber = session.declare_subscriber(keys.robot_state, states.on_sample)
            yield launcher, states, endpoint, robot, session, keys
            subscriber.undeclare()


def _wait_alive(session: zenoh.Session, keys: Keys, service: str) -> None:
    with AliveWatcher(session, keys) as watcher:
        assert watcher.wait_alive({service}, WAIT_S) == {service}


def _latched(session: zenoh.Session, keys: Keys) -> dict[str, tuple[str, ...]]:
    seen: dict[str, tuple[str, ...]] = {}
    done = threading.Event()

    def on_sample(sample: zenoh.Sample) -> None:
        status = decode(bytes(sample.payload), FaultStatus)
        seen[status.service] = status.faults
        if len(seen) == len(SERVICES):
            done.set()

    subs = [session.declare_subscriber(keys.fault(s), on_sample) for s in SERVICES]
    done.wait(3.0)
    for sub in subs:
        sub.undeclare()  # type: ignore[no-untyped-call]
    return seen


#: Trials of each case: 1 in the suite; ``COMANIP_FAULT_TRIALS=20`` for issue 15's judgement
#: (docs/faults.md quotes that run's figures).
TRIALS = int(os.environ.get("COMANIP_FAULT_TRIALS", "1"))
CASES = [(s, sig, k) for k in range(TRIALS) for s in SERVICES for sig in ("SIGKILL", "SIGSTOP")]


@pytest.mark.parametrize(
    ("service", "how", "trial"), CASES, ids=[f"{s}-{h}-{k}" for s, h, k in CASES]
)
def test_a_lost_service_brings_the_arm_to_rest_until_a_reset(  # type: ignore[no-untyped-def]
    stack, service: str, how: str, trial: int
) -> None:
    launcher, states, endpoint, robot, session, keys = stack
    # In motion first: after the previous case's reset, the operator drags the tool again.
    # A loaded machine may latch an input gap again right after the reset: reset until moving.
    reset_until_moving(states, lambda: _reset(endpoint, robot))
    pid = launcher.pids[service]
    with states.lock:
        t_receive_before, stamp_before, qd_at_fault, _ = states.rows[-1]
    t_fault = time.monotonic()
    # The fault lands this long after that state was received: realtime, the sim's clock is
    # the wall's, so the kill is at about stamp_before + this (at most a period or so).
    since_state = t_fault - t_receive_before
    os.kill(pid, getattr(signal, how))
    # The arm itself takes a command late and through a lag (the world's speedJ, docs/sim.md).
    bound = rest_bound(qd_at_fault)
    if service == "sim" and how == "SIGKILL":
        # No arm to watch while it is gone: it must come back at rest and stay so.
        launcher.restart("sim")
        t_back = time.monotonic()
        _wait_alive(session, keys, "sim")
        states.wait(lambda rows: bool(rows) and rows[-1][0] > t_back + HOLD_S)
        after = [r for r in states.since(t_back) if r[1] < stamp_before]  # the new sim's states
        assert after, "the restarted sim published no state"
        assert max(r[2] for r in after) < REST_QD, "the restarted sim moved before a reset"
        print(f"\n{service} {how}: restarted, at rest for {HOLD_S} s")
    else:
        if service == "sim":
            time.sleep(STOPPED_S)  # frozen: the arm stops in simulated time once it runs again
            os.kill(pid, signal.SIGCONT)
        states.wait(lambda rows: _at_rest([r for r in rows if r[0] > t_fault]) is not None)
        first_rest = _at_rest(states.since(t_fault))
        assert first_rest is not None
        took = first_rest[1] - stamp_before
        print(
            f"\n{service} {how} trial {trial}: at rest {1e3 * took:.1f} ms (sim time) after "
            "the last state "
            f"before the fault; bound {1e3 * bound:.1f} ms (|qd| was {qd_at_fault:.3f} rad/s); "
            f"the fault {1e3 * since_state:.1f} ms after that state was received"
        )
        assert took <= bound, (took, bound)
        # Back: restarted after a kill, continued after a stop.
        if how == "SIGKILL":
            launcher.restart(service)
            _wait_alive(session, keys, service)
        elif service != "sim":
            # Stopped long enough to be a lost service, not a hiccup (input_loss_fault_s).
            time.sleep(max(0.0, t_fault + STOPPED_S - time.monotonic()))
            os.kill(pid, signal.SIGCONT)
        t_back = time.monotonic()
        states.wait(lambda rows: bool(rows) and rows[-1][0] > t_back + HOLD_S)
        held = states.since(t_back)
        moved = [(round(r[1], 3), round(r[2], 4)) for r in held if r[2] >= REST_QD]
        assert not moved, (
            f"the arm moved again before a reset (stamp, max |qd|): {moved[:8]}; "
            f"latched: {_latched(session, keys)}"
        )
    latched = _latched(session, keys)
    assert any(latched.values()), f"no fault latched: {latched}"
    # The reset clears what has cleared, and the operator's pull moves the arm again.
    assert _reset(endpoint, robot) == 0, _latched(session, keys)
    t_reset = time.monotonic()
    states.wait(lambda rows: moving([r for r in rows if r[0] > t_reset]))

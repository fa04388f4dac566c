"""The four services' ``main()`` over real Zenoh sessions, in threads of this process.

sim, sensor_io, safety and controller each run in a thread as a Zenoh peer on loopback
(multicast off, every peer linked to every other one, see ``integration_support``), with the
test's own peer session recording what they publish. Waits are on events set by subscriber
callbacks, each with a timeout; nothing sleeps.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import zenoh
from comanip.services.controller.core import ControllerConfig
from comanip.services.experiments.runner import APPROACH_SPEED
from comanip.services.lab.scenario_io import default_scenario
from comanip.services.runtime import AliveWatcher, make_config
from comanip.services.sim.control import SimRun, SimStatus
from comanip.services.sim.core import DEFAULT_ACCEL_LIMIT
from comanip.services.sim.truth import SimTruth
from integration_support import (
    SERVICES,
    TEST_SESSION,
    Received,
    Recorder,
    peer_mesh,
    query_config,
    running_services,
    stack_settings,
    stop_and_join,
)

from comanip.codec import encode
from comanip.keys import Keys
from comanip.messages import JointVelocityCommand, RobotState, SafetyCommand
from comanip.scenario import Rig

QD_MAX = ControllerConfig().qd_max
"""The controller's joint speed limit [rad/s] (1 rad/s)."""

START_TIMEOUT = 20.0
"""Longest wait for the four services to be alive [s] (each builds its models: about 2 s)."""

JOIN_TIMEOUT = 5.0
"""Longest wait for every ``main()`` to return once its stop event is set [s]."""

REST_QD = 1e-3
"""A joint speed below this is at rest [rad/s]."""

"""Most lockstep ticks held at start-up, before sensor_io and safety have answered once
(0.2 s at 125 Hz; 2 to 6 on an idle machine)."""

HOLD_MARGIN_S = 0.05
"""Scheduling margin on the hold deadline of 3 robot periods, on a loaded 2-core machine [s]."""

REST_MARGIN_S = 0.1
"""Margin on the time to brake to rest [s]."""

CREEP_QD = 1e-2
"""Largest joint speed of an arm held still by its servos while the hand pulls [rad/s]."""


def first_zero_command(
    commands: list[Received[JointVelocityCommand]], after: float
) -> Received[JointVelocityCommand] | None:
    """The first all-zero command received after time ``after`` [s], or None."""
    return next((c for c in commands if c.t > after and not any(c.msg.qd)), None)


def first_at_rest(states: list[Received[RobotState]], after: float) -> Received[RobotState] | None:
    """The first state received after ``after`` [s] with every |qd| below REST_QD, or None."""
    return next(
        (m for m in states if m.t > after and float(np.max(np.abs(m.msg.qd))) < REST_QD), None
    )


def test_lockstep_answers_every_tick_and_shuts_down_cleanly(tmp_path: Path) -> None:
    keys = Keys("inproc_lockstep")
    duration = 1.6
    contact = default_scenario("contact")
    # A setpoint that is not the controller's default, so that the config query can tell.
    setpoint = 8.5
    task = contact.task.model_copy(update={"force_setpoint": setpoint})
    # A rig built to its drawings: the approach then travels exactly along the model's axis
    # (in the default world the tool sensor sits 0.7° off it, and so does the tool).
    scenario = contact.model_copy(update={"duration_s": duration, "task": task, "rig": Rig()})
    period = 1.0 / scenario.robot_rate_hz
    ticks = round(duration / period)
    mesh = peer_mesh([*SERVICES, TEST_SESSION])
    settings = stack_settings(
        scenario, tmp_path, mode="lockstep", robot=keys.robot, zenoh_settings=mesh
    )

    with zenoh.open(make_config(mesh[TEST_SESSION])) as session:
        rec = Recorder()
        rec.subscribe(session, keys.robot_state, RobotState)
        rec.subscribe(session, keys.joint_velocity_cmd, JointVelocityCommand)
        rec.subscribe(session, keys.sim_status, SimStatus)
        rec.subscribe(session, keys.sim_truth, SimTruth)
        with AliveWatcher(session, keys) as watcher, running_services(settings) as threads:
            alive = watcher.wait_alive(SERVICES, START_TIMEOUT)
            assert alive == set(SERVICES), {n: t.error for n, t in threads.items()}

            # Each service answers the settings it runs with on config/<service>.
            configs = {name: query_config(session, keys, name, timeout=2.0) for name in SERVICES}
            assert configs["controller"]["control"]["setpoint_N"] == setpoint
            assert configs["controller"]["mode"] == "lockstep"
            assert configs["sim"]["autostart"] is False
            assert configs["sim"]["duration_s"] == duration
            assert configs["sensor_io"]["params_file"] == str(tmp_path / "sensor_params.json")
            assert configs["safety"]["safety"]["region"]["type"] == scenario.task.region.type
            assert {c["robot"] for c in configs.values()} == {keys.robot}
            assert {c["zenoh"]["mode"] for c in configs.values()} == {"peer"}

            session.put(keys.sim_run, encode(SimRun(stamp=0.0, seq=0, duration_s=duration)))

            def finished(r: Recorder) -> bool:
                return any(m.msg.state in ("done", "failed") for m in r.received[keys.sim_status])

            assert rec.wait_for(finished, timeout=15.0), "the sim did not finish its run"
            status = rec.messages(keys.sim_status)[-1].msg
            assert status.state == "done", status.detail
            assert status.ticks == ticks

            # The controller answers the last state too, though the sim no longer waits for it.
            def last_answered(r: Recorder) -> bool:
                commands = r.received[keys.joint_velocity_cmd]
                # Matched by stamp: a resent state (start-up) shifts the message seqs by one.
                return len({m.msg.state_stamp for m in commands}) == ticks + 1

            assert rec.wait_for(last_answered, timeout=2.0)
            assert watcher.alive == set(SERVICES)  # all four still hold their token

            leftover = stop_and_join(threads.values(), JOIN_TIMEOUT)
            assert leftover == [], f"main() did not return: {leftover}"
            assert not any(t.is_alive() for t in threads.values())
            assert {n: t.error for n, t in threads.items() if t.error} == {}
            # Closing a node removes its token: none is left once the mains returned.
            assert watcher.wait_gone(SERVICES, timeout=2.0) == set()
        rec.close()

    received = [m.msg for m in rec.messages(keys.robot_state)]
    commands = [m.msg for m in rec.messages(keys.joint_velocity_cmd)]
    # Message seqs run without a gap; a state the sim sent again (no answer within
    # lockstep_resend_s, as while subscriptions propagate at start-up) repeats its stamp.
    assert [s.seq for s in received] == list(range(len(received)))
    states = list({s.stamp: s for s in received}.values())
    assert len(states) == ticks + 1  # ticks 0..N, none lost
    assert len(received) - len(states) <= 2, "more than start-up resends"
    # Every tick got exactly one command, which names its state; commands numbered without gap.
    assert [c.state_stamp for c in commands] == [s.stamp for s in states]
    assert [c.seq for c in commands] == list(range(ticks + 1))
    qd = np.array([c.qd for c in commands])
    assert np.all(np.isfinite(qd))
    assert np.max(np.abs(qd)) <= QD_MAX
    # The controller computed every tick rather than held still. In lockstep it waits for the
    # tick's inputs (a hold would release the sim ahead of sensor_io and safety), and sensor_io
    # answers tick 0 with the samples that came before the first state.
    held = np.all(qd == 0.0, axis=1)
    holds = int(np.argmin(held))  # the length of the leading run of holds
    assert not np.any(held[holds:]), np.flatnonzero(held[holds:]) + holds
    assert holds == 0  # lockstep: the controller waits for each tick's inputs, never holds
    # The sim executed the commands: the tool tip moved along the tool axis (toward the
    # surface, still 25 mm away) at the approach speed, for the ticks that were not holds.
    truth = {m.msg.stamp: m.msg for m in rec.messages(keys.sim_truth)}
    first, last = truth[states[0].stamp], truth[states[-1].stamp]
    axis = np.asarray(first.axis)
    travel = np.asarray(last.tip) - np.asarray(first.tip)
    along = float(travel @ axis)
    assert along == pytest.approx(APPROACH_SPEED * (duration - holds * period), rel=0.03)
    assert np.linalg.norm(travel - along * axis) < 1e-4
    assert not any(t.in_contact for t in truth.values())
    assert rec.bad == {}
    print(f"lockstep: {ticks} ticks, {holds} holds, tip travel {1e3 * along:.2f} mm")


def test_realtime_controller_holds_still_when_safety_stops(tmp_path: Path) -> None:
    keys = Keys("inproc_realtime")
    scenario = default_scenario("guiding")  # free space; the hand drags the tool from t = 1 s
    period = 1.0 / scenario.robot_rate_hz
    assert scenario.robot_rate_hz == 125.0
    moving_qd = 0.03  # [rad/s]: some joint this fast means the hand is dragging the arm
    run_s = 10.0  # longer than the test: it is stopped once the arm is at rest
    mesh = peer_mesh([*SERVICES, TEST_SESSION])
    settings = stack_settings(
        scenario,
        tmp_path,
        mode="realtime",
        robot=keys.robot,
        zenoh_settings=mesh,
        overrides={"sim": {"duration_s": run_s}},
    )

    with zenoh.open(make_config(mesh[TEST_SESSION])) as session:
        rec = Recorder()
        rec.subscribe(session, keys.robot_state, RobotState)
        rec.subscribe(session, keys.joint_velocity_cmd, JointVelocityCommand)
        rec.subscribe(session, keys.safety_command, SafetyCommand)
        with AliveWatcher(session, keys) as watcher, running_services(settings) as threads:
            alive = watcher.wait_alive(SERVICES, START_TIMEOUT)
            assert alive == set(SERVICES), {n: t.error for n, t in threads.items()}
            session.put(keys.sim_run, encode(SimRun(stamp=0.0, seq=0, duration_s=run_s)))

            def moving(r: Recorder) -> bool:
                states = r.received[keys.robot_state]
                return bool(states) and float(np.max(np.abs(states[-1].msg.qd))) > moving_qd

            assert rec.wait_for(moving, timeout=8.0), "the hand did not move the arm"
            # Cut the controller's safety input: the safety service shuts down.
            threads["safety"].stop.set()
            threads["safety"].thread.join(JOIN_TIMEOUT)
            assert not threads["safety"].is_alive()
            assert threads["safety"].error is None
            assert watcher.wait_gone(["safety"], timeout=2.0) == set()

            def at_rest(r: Recorder) -> bool:
                t_last = r.received[keys.safety_command][-1].t
                hold = first_zero_command(r.received[keys.joint_velocity_cmd], t_last)
                return hold is not None and (
                    first_at_rest(r.received[keys.robot_state], hold.t + period) is not None
                )

            assert rec.wait_for(at_rest, timeout=5.0), "the arm did not come to rest"
            leftover = stop_and_join(threads.values(), JOIN_TIMEOUT)
            assert leftover == [], f"main() did not return: {leftover}"
            assert {n: t.error for n, t in threads.items() if t.error} == {}
        rec.close()

    t_last_safety = rec.messages(keys.safety_command)[-1].t
    commands = rec.messages(keys.joint_velocity_cmd)
    states = rec.messages(keys.robot_state)
    after = [c for c in commands if c.t > t_last_safety]
    assert after, "the controller must keep answering the states after safety stopped"
    # From the first zero command on, every command is exactly zero (the safety_stale hold),
    # and the hold starts within the staleness deadline of 3 robot periods.
    zero = [bool(np.all(np.asarray(c.msg.qd) == 0.0)) for c in after]
    assert any(zero), "the controller never held still"
    first_zero = zero.index(True)
    assert all(zero[first_zero:]), "a non-zero command after the hold started"
    t_hold = after[first_zero].t
    assert t_hold - t_last_safety <= 3.0 * period + HOLD_MARGIN_S, t_hold - t_last_safety
    # The fastest the arm went before braking (the measured joint speeds of the states up to
    # the hold; the last safety command still moved it, one state later).
    qd_before = max(float(np.max(np.abs(m.msg.qd))) for m in states if m.t <= t_hold + period)
    assert qd_before > moving_qd
    # The arm stops: the sim brakes at the speedJ limit once its command is zero (the
    # controller's hold, or its own 3-period command timeout, whichever comes first), so the
    # measured |qd| is below 1e-3 rad/s within 3 periods of the last safety command plus the
    # time to brake the fastest joint at 2 rad/s², plus the margin. (Counted from a state a
    # period after the hold, computed with the zero command: on a loaded machine the realtime
    # loop stutters and the arm may dip to rest and move on before.)
    brake_s = qd_before / DEFAULT_ACCEL_LIMIT
    rest = first_at_rest(states, t_hold + period)
    assert rest is not None
    to_rest = rest.t - t_last_safety
    assert to_rest <= 3.0 * period + brake_s + REST_MARGIN_S, (to_rest, brake_s)
    # And it does not move again: the servo holds the arm against the hand still pulling the
    # handle (the compliant servo lets it creep at well under the guiding speeds).
    creep = max(float(np.max(np.abs(m.msg.qd))) for m in states if m.t >= rest.t)
    assert creep < CREEP_QD, creep
    assert rec.bad == {}
    print(
        f"realtime: hold {1e3 * (t_hold - t_last_safety):.1f} ms after the last safety command;"
        f" from |qd| {qd_before:.4f} rad/s to rest in {1e3 * to_rest:.1f} ms"
        f" (braking: {1e3 * brake_s:.1f} ms)"
    )
